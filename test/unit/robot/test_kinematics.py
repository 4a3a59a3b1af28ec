"""dualgrasp.robot.kinematics: FK against the facts file, Jacobian, IK round trips, validation."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dualgrasp.robot.kinematics import NEUTRAL_Q, RobotModel, load_urdf, pose_errors
from dualgrasp.transforms import invert_transform

# The facts file gives positions to 1e-5 m and quaternions to 1e-6: 1e-4 m and 0.01 deg are
# well inside the 1 mm / 0.1 deg and still catch any wrong offset or axis.
POS_TOL_M = 1e-4
ROT_TOL_RAD = math.radians(0.01)
# Our gripper variant: extended narrow fingers, endpoint 0.1327 m past gripper_base (URDF header).
ENDPOINT_OFFSET_M = 0.1327


@pytest.fixture(scope="module")
def model():
    return load_urdf()


def _angle_to_quat(T, quat_xyzw):
    """Rotation angle [rad] between T's rotation and a quaternion (x, y, z, w), sign-independent."""
    return (Rotation.from_quat(quat_xyzw).inv() * Rotation.from_matrix(T[:3, :3])).magnitude()


def _random_q(model, side, rng):
    lower, upper, _ = model.joint_limits(side)
    return rng.uniform(lower, upper)


# ------------------------------------------------------------------ FK against the facts file

def test_fk_zero_angles_left_hand_and_facts_gripper(model):
    T_hand = model.fk("left", np.zeros(7), tip="hand")
    np.testing.assert_allclose(T_hand[:3, 3], [0.79746, 0.99246, 0.32098], atol=POS_TOL_M)
    assert _angle_to_quat(T_hand, [-0.270599, 0.653281, 0.270599, 0.653281]) < ROT_TOL_RAD
    # The facts' "left_gripper" (baxter.urdf: 0.025 past hand) is our left_gripper_base.
    T_gb = model.fk("left", np.zeros(7), tip="gripper_base")
    np.testing.assert_allclose(T_gb[:3, 3], [0.81514, 1.01014, 0.32098], atol=POS_TOL_M)


def test_fk_zero_angles_gripper_is_extended_finger_tip(model):
    T_hand = model.fk("left", np.zeros(7), tip="hand")
    T_grip = model.fk("left", np.zeros(7))
    want = np.array([0.81514, 1.01014, 0.32098]) + ENDPOINT_OFFSET_M * T_hand[:3, 2]
    np.testing.assert_allclose(T_grip[:3, 3], want, atol=POS_TOL_M)
    np.testing.assert_allclose(T_grip[:3, :3], T_hand[:3, :3], atol=1e-12)


def test_fk_neutral_left_gripper_and_camera(model):
    T_gb = model.fk("left", NEUTRAL_Q, tip="gripper_base")
    np.testing.assert_allclose(T_gb[:3, 3], [0.63588, 0.83089, 0.19450], atol=POS_TOL_M)
    assert _angle_to_quat(T_gb, [-0.382097, 0.922462, 0.021189, 0.051155]) < ROT_TOL_RAD
    T_grip = model.fk("left", NEUTRAL_Q)
    np.testing.assert_allclose(T_grip[:3, 3], T_gb[:3, 3] + ENDPOINT_OFFSET_M * T_gb[:3, 2], atol=1e-9)
    T_cam = model.fk("left", NEUTRAL_Q, tip="hand_camera")
    np.testing.assert_allclose(T_cam[:3, 3], [0.59976, 0.81174, 0.19986], atol=POS_TOL_M)
    # Optical frame: z along hand +z (out of the hand), x/y = hand rotated -90 deg about z.
    T_hand = model.fk("left", NEUTRAL_Q, tip="hand")
    np.testing.assert_allclose(T_cam[:3, 2], T_hand[:3, 2], atol=1e-8)
    np.testing.assert_allclose(T_cam[:3, 0], -T_hand[:3, 1], atol=1e-8)


@pytest.mark.parametrize("q", [np.zeros(7), NEUTRAL_Q])
@pytest.mark.parametrize("tip", ["hand", "gripper_base", "gripper"])
def test_fk_right_arm_is_left_mirrored_at_symmetric_poses(model, q, tip):
    p_left = model.fk("left", q, tip=tip)[:3, 3]
    p_right = model.fk("right", q, tip=tip)[:3, 3]
    np.testing.assert_allclose(p_right, p_left * [1, -1, 1], atol=1e-9)


def test_fk_right_neutral_gripper_facts_value(model):
    T_gb = model.fk("right", NEUTRAL_Q, tip="gripper_base")
    np.testing.assert_allclose(T_gb[:3, 3], [0.63588, -0.83089, 0.19450], atol=POS_TOL_M)


def test_right_camera_not_mirrored_same_offset_on_both_hands(model):
    for side in ("left", "right"):
        T = invert_transform(model.fk(side, NEUTRAL_Q, "hand")) @ model.fk(side, NEUTRAL_Q, "hand_camera")
        np.testing.assert_allclose(T[:3, 3], [0.03825, 0.012, 0.015355], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7))
def test_fk_mirror_symmetry_for_any_angles(model, u):
    # Reflecting the robot in the x-z plane negates s0, e0, w0, w2 and keeps s1, e1, w1.
    lower, upper, _ = model.joint_limits("left")
    q = np.clip(np.array(u) * 1.5, lower, upper)
    q_mirror = q * [-1, 1, -1, 1, -1, 1, -1]
    p_left = model.fk("left", q)[:3, 3]
    p_right = model.fk("right", q_mirror)[:3, 3]
    np.testing.assert_allclose(p_right, p_left * [1, -1, 1], atol=1e-6)  # 1e-6: mount yaw 0.7854 vs pi/4


# ------------------------------------------------------------------ frames of the tree

def test_frame_transform_matches_fk_and_relative_root(model):
    q = NEUTRAL_Q + 0.1
    jp = dict(zip(model.arm_joint_names("left"), q))
    T = model.frame_transform(jp, "left_hand_camera")
    np.testing.assert_allclose(T, model.fk("left", q, "hand_camera"), atol=1e-12)
    T_hand_cam = model.frame_transform(jp, "left_hand_camera", root="left_hand")
    np.testing.assert_allclose(T_hand_cam[:3, 3], [0.03825, 0.012, 0.015355], atol=1e-9)
    # A leading slash (real robot's camera frame_id) is accepted.
    np.testing.assert_allclose(model.frame_transform(jp, "/left_hand_camera"), T, atol=1e-12)


def test_frame_transform_head_camera_follows_head_pan(model):
    T0 = model.frame_transform({"head_pan": 0.0}, "head_camera")
    T1 = model.frame_transform({"head_pan": 0.5}, "head_camera")
    np.testing.assert_allclose(T0[:3, 3], [0.06 + 0.12839, 0.0, 0.686 + 0.06368], atol=1e-9)
    # Panning rotates about the torso z axis through (0.06, 0, .): the camera's offset turns by 0.5 rad.
    r0, r1 = T0[:2, 3] - [0.06, 0], T1[:2, 3] - [0.06, 0]
    assert math.isclose(math.atan2(r1[1], r1[0]) - math.atan2(r0[1], r0[0]), 0.5, abs_tol=1e-9)


def test_fingers_mimic_opening(model):
    jp = dict(zip(model.arm_joint_names("left"), NEUTRAL_Q))
    for opening in (0.0, 0.01, 0.020833):
        jp["l_gripper_l_finger_joint"] = opening
        T_l = model.frame_transform(jp, "l_gripper_l_finger", root="left_gripper_base")
        T_r = model.frame_transform(jp, "l_gripper_r_finger", root="left_gripper_base")
        # Mimic -1: the fingers move apart symmetrically along gripper_base y.
        assert math.isclose(T_l[1, 3], -T_r[1, 3], abs_tol=1e-12)
        assert math.isclose(T_l[1, 3] - T_r[1, 3], 0.003 + 2 * opening, abs_tol=1e-12)


def test_all_transforms_compose_to_frame_transform(model):
    jp = dict(zip(model.arm_joint_names("left"), NEUTRAL_Q))
    jp.update(dict(zip(model.arm_joint_names("right"), NEUTRAL_Q)))
    jp["head_pan"] = 0.2
    edges = {child: (parent, T, fixed) for parent, child, T, fixed in model.all_transforms(jp)}
    T, frame = np.eye(4), "left_hand_camera"
    while frame != "base":
        parent, T_pc, _ = edges[frame]
        T, frame = T_pc @ T, parent
    np.testing.assert_allclose(T, model.frame_transform(jp, "left_hand_camera"), atol=1e-12)
    assert edges["left_upper_shoulder"][2] is False and edges["left_hand"][2] is True
    # Finger joints absent from the dict are left out, as robot_state_publisher does.
    assert "l_gripper_l_finger" not in edges and "l_gripper_r_finger" not in edges
    assert len(edges) == len(model.joints) - 4


def test_from_xml_equals_file_model(model, tmp_path):
    from dualgrasp.robot.kinematics import DEFAULT_URDF_PATH
    m2 = RobotModel.from_xml(DEFAULT_URDF_PATH.read_text())
    np.testing.assert_allclose(m2.fk("right", NEUTRAL_Q), model.fk("right", NEUTRAL_Q), atol=0)
    path = tmp_path / "copy.urdf"
    path.write_text(DEFAULT_URDF_PATH.read_text())
    np.testing.assert_allclose(load_urdf(path).fk("left", NEUTRAL_Q), model.fk("left", NEUTRAL_Q), atol=0)


# ------------------------------------------------------------------ Jacobian

@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("tip", ["gripper", "hand_camera"])
def test_jacobian_matches_finite_differences(model, side, tip):
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(5):
        q = _random_q(model, side, rng)
        J = model.jacobian(side, q, tip)
        T0 = model.fk(side, q, tip)
        J_num = np.zeros((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = model.fk(side, q + dq, tip), model.fk(side, q - dq, tip)
            J_num[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            # Angular velocity in base: vee(dR/dq R^T).
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T0[:3, :3].T
            J_num[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
        # Central differences with h = 1e-6 on ~1 m lever arms: truncation ~1e-12, rounding ~1e-10.
        np.testing.assert_allclose(J, J_num, atol=1e-7)


def test_jacobian_of_proximal_frame_has_zero_distal_columns(model):
    J = model.jacobian("left", NEUTRAL_Q, "lower_elbow")
    assert np.all(J[:, 4:] == 0.0) and np.any(J[:, :4] != 0.0)


# ------------------------------------------------------------------ IK

@pytest.mark.parametrize("side", ["left", "right"])
def test_ik_round_trip_random_reachable_poses(model, side):
    rng = np.random.default_rng(2026 if side == "left" else 2027)
    n, solved = 60, 0
    for _ in range(n):
        T = model.fk(side, _random_q(model, side, rng))
        res = model.ik(side, T, NEUTRAL_Q)
        lower, upper, _ = model.joint_limits(side)
        if res.success:
            solved += 1
            # Never trust the flag: verify independently by FK and the limits.
            pos, rot = pose_errors(T, model.fk(side, res.q))
            assert pos <= 1e-4 and rot <= 1e-3
            assert np.all(res.q >= lower) and np.all(res.q <= upper)
            assert math.isclose(res.position_error, pos, abs_tol=1e-12)
        else:
            assert res.position_error > 1e-4 or res.orientation_error > 1e-3
    # The bench (1000 poses per arm) measures ~99.6 %; 58/60 leaves room for seeded bad luck.
    assert solved >= n - 2


def test_ik_from_nearby_seed_stays_on_branch(model):
    q_goal = NEUTRAL_Q + np.array([0.3, -0.2, 0.4, 0.3, -0.5, 0.2, 0.6])
    res = model.ik("left", model.fk("left", q_goal), q_goal + 0.02)
    assert res.success and res.iterations == 1
    assert res.branch_jump < 0.1 and not res.branch_changed
    np.testing.assert_allclose(res.q, q_goal, atol=0.05)  # 7-DoF: redundancy lets q drift slightly


def test_ik_branch_flag_when_solution_far_from_seed(model):
    q_goal = np.array([0.9, -0.3, -1.2, 1.6, 1.5, 0.8, -2.4])
    res = model.ik("left", model.fk("left", q_goal), NEUTRAL_Q)
    assert res.success
    assert res.branch_jump == pytest.approx(np.max(np.abs(res.q - NEUTRAL_Q)))
    assert res.branch_changed and res.branch_jump > 1.0
    # The flag follows the caller's threshold.
    res2 = model.ik("left", model.fk("left", q_goal), NEUTRAL_Q, branch_threshold=res.branch_jump + 0.1)
    assert not res2.branch_changed


def test_ik_unreachable_pose_two_metres_away_fails_honestly(model):
    T = model.fk("left", NEUTRAL_Q)
    T[:3, 3] += [2.0, 0.0, 0.0]
    res = model.ik("left", T, NEUTRAL_Q)
    assert not res.success
    assert res.position_error > 1.0
    assert "reach" in res.message


def test_ik_unreachable_orientation_fails_fast(model):
    # Tip 1.0 m from the shoulder (inside the arm's length) but pointing back at the shoulder:
    # the wrist would sit 1.0 + 0.27125 m away, beyond the 1.143 m the links allow.
    shoulder = model.fk("left", NEUTRAL_Q, "upper_shoulder")[:3, 3]
    d = np.array([1.0, 0.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0, -math.pi / 2, 0]).as_matrix()  # tool z = -x (towards shoulder)
    T[:3, 3] = shoulder + 1.0 * d
    res = model.ik("left", T, NEUTRAL_Q)
    assert not res.success and res.iterations == 0 and "reach" in res.message


def test_ik_infeasible_pose_within_arm_length_fails_after_restarts(model):
    # Wrist point behind the robot, 1.0 m from the left shoulder (inside the 1.143 m bound), yet
    # 0.49 m away from every wrist position of 60000 random configurations within limits.
    T = np.eye(4)
    T[:3, 3] = [-0.651, -0.401, -0.09 + 0.27125]
    res = model.ik("left", T, NEUTRAL_Q, max_restarts=10)
    assert not res.success and res.iterations == 11
    pos, rot = pose_errors(T, model.fk("left", res.q))
    assert pos > 0.1
    assert math.isclose(res.position_error, pos, abs_tol=1e-12)
    lower, upper, _ = model.joint_limits("left")
    assert np.all(res.q >= lower) and np.all(res.q <= upper)


def test_ik_timeout_bounds_the_restarts(model):
    T = np.eye(4)
    T[:3, 3] = [-0.651, -0.401, -0.09 + 0.27125]
    res = model.ik("left", T, NEUTRAL_Q, max_restarts=10000, timeout_s=0.02)
    assert not res.success and res.iterations < 10000


def test_ik_is_deterministic(model):
    rng = np.random.default_rng(3)
    T = model.fk("right", _random_q(model, "right", rng))
    a = model.ik("right", T, np.zeros(7))
    b = model.ik("right", T, np.zeros(7))
    np.testing.assert_array_equal(a.q, b.q)


def test_ik_other_tip(model):
    q_goal = NEUTRAL_Q + 0.2
    T = model.fk("left", q_goal, "hand_camera")
    res = model.ik("left", T, NEUTRAL_Q, tip="hand_camera")
    assert res.success
    pos, rot = pose_errors(T, model.fk("left", res.q, "hand_camera"))
    assert pos <= 1e-4 and rot <= 1e-3


# ------------------------------------------------------------------ validation

@pytest.mark.parametrize("bad_q", [np.zeros(6), np.zeros(8), [0, 0, 0, np.nan, 0, 0, 0], "abc", np.zeros((7, 1))])
def test_fk_rejects_bad_q(model, bad_q):
    with pytest.raises(ValueError):
        model.fk("left", bad_q)


def test_bad_side_frame_and_tip(model):
    with pytest.raises(ValueError, match="side"):
        model.fk("middle", NEUTRAL_Q)
    with pytest.raises(ValueError, match="unknown frame"):
        model.fk("left", NEUTRAL_Q, tip="nose")
    with pytest.raises(ValueError, match="not on the left arm"):
        model.fk("left", NEUTRAL_Q, tip="right_hand")
    with pytest.raises(ValueError, match="frame_transform"):
        model.fk("left", NEUTRAL_Q, tip="l_gripper_l_finger")
    with pytest.raises(ValueError):
        model.arm_joint_names("up")
    with pytest.raises(ValueError):
        model.joint_limits(None)
    with pytest.raises(ValueError, match="distal"):
        model.ik("left", model.fk("left", NEUTRAL_Q, "lower_elbow"), NEUTRAL_Q, tip="lower_elbow")


def test_ik_rejects_bad_inputs(model):
    T = model.fk("left", NEUTRAL_Q)
    bad_T = T.copy()
    bad_T[:3, :3] *= 2.0
    with pytest.raises(ValueError):
        model.ik("left", bad_T, NEUTRAL_Q)
    with pytest.raises(ValueError):
        model.ik("left", T[:3], NEUTRAL_Q)
    with pytest.raises(ValueError):
        model.ik("left", T, [np.inf] * 7)
    with pytest.raises(ValueError):
        model.ik("left", T, NEUTRAL_Q, pos_tol=0.0)
    with pytest.raises(ValueError):
        model.ik("left", T, NEUTRAL_Q, max_restarts=-1)
    with pytest.raises(ValueError):
        model.ik("left", T, NEUTRAL_Q, timeout_s=float("nan"))


def test_frame_transform_rejects_missing_or_bad_joints(model):
    with pytest.raises(ValueError, match="lacks"):
        model.frame_transform({"left_s0": 0.0}, "left_hand")
    with pytest.raises(ValueError):
        model.frame_transform({"head_pan": float("nan")}, "head")
    with pytest.raises(ValueError):
        model.frame_transform([("head_pan", 0.0)], "head")
    with pytest.raises(ValueError, match="unknown frame"):
        model.frame_transform({}, "nowhere")


@pytest.mark.parametrize("xml", ["", "<robot", "<robut name='x'/>",
                                 "<robot name='x'><link name='a'/><link name='b'/></robot>",
                                 "<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
                                 "<parent link='a'/><child link='b'/></joint><link name='b'/></robot>"])
def test_from_xml_rejects_bad_urdf(xml):
    with pytest.raises(ValueError):
        RobotModel.from_xml(xml)


def test_load_urdf_missing_file(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        load_urdf(tmp_path / "none.urdf")


def test_urdf_with_world_root_still_answers_in_base(model):
    # Gazebo-style descriptions add world -> base; fk/ik must stay in base.
    from dualgrasp.robot.kinematics import DEFAULT_URDF_PATH
    xml = DEFAULT_URDF_PATH.read_text().replace(
        '<link name="base"/>',
        '<link name="world"/><link name="base"/><joint name="world_base" type="fixed"><parent link="world"/>'
        '<child link="base"/><origin xyz="1 2 0.9" rpy="0 0 0.5"/></joint>')
    m2 = RobotModel.from_xml(xml)
    assert m2.root == "world" and m2.base_frame == "base"
    T = model.fk("left", NEUTRAL_Q)
    np.testing.assert_allclose(m2.fk("left", NEUTRAL_Q), T, atol=1e-12)
    res = m2.ik("left", T, NEUTRAL_Q + 0.1)
    assert res.success
    jp = dict(zip(model.arm_joint_names("left"), NEUTRAL_Q))
    np.testing.assert_allclose(m2.frame_transform(jp, "left_gripper"), T, atol=1e-9)


# ------------------------------------------------------------------ mount corrections (arm alignment)

def _rigid(xyz, rotvec):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = xyz
    return T


# Larger than a real arm alignment (a few mm, a few tenths of a degree) so that a wrong
# composition order or frame cannot hide below the tolerances.
Z_RIGHT = _rigid([0.012, -0.007, 0.019], [0.02, -0.035, 0.05])
Z_LEFT = _rigid([-0.004, 0.009, -0.003], [-0.01, 0.015, 0.03])


def _arm_frames(m, side):
    """Every frame below ``<side>_arm_mount`` (links, hand, gripper, camera, fingers) and the mount."""
    frames, todo = [], [f"{side}_arm_mount"]
    while todo:
        link = todo.pop()
        frames.append(link)
        todo += [j.child for j in m.joints if j.parent == link]
    return frames


def _all_joint_values(m, rng):
    return {name: rng.uniform(-0.8, 0.8) for name in m.movable_joint_names()}


def _tilted_torso_model():
    """The package URDF with base -> torso moved and turned, so the mount joint's parent is not
    at the identity in base (Baxter's own torso is)."""
    from dualgrasp.robot.kinematics import DEFAULT_URDF_PATH
    xml = DEFAULT_URDF_PATH.read_text()
    torso = ('<joint name="torso_t0" type="fixed">\n    <parent link="base"/>\n    <child link="torso"/>\n'
             '    <origin xyz="0 0 0" rpy="0 0 0"/>')
    assert xml.count(torso) == 1
    return RobotModel.from_xml(xml.replace(torso, torso.replace('xyz="0 0 0" rpy="0 0 0"',
                                                                'xyz="0.05 -0.03 0.2" rpy="0.1 -0.2 0.4"')))


@pytest.mark.parametrize("nominal_name", ["baxter", "tilted_torso"])
def test_mount_correction_moves_every_frame_of_that_arm_only(model, nominal_name):
    nominal = model if nominal_name == "baxter" else _tilted_torso_model()
    corrected = nominal.with_mount_correction({"right": Z_RIGHT})
    right_frames = set(_arm_frames(nominal, "right"))
    assert {"right_arm_mount", "right_hand", "right_gripper", "right_hand_camera", "r_gripper_l_finger"} <= right_frames
    rng = np.random.default_rng(16)
    for _ in range(3):
        jp = _all_joint_values(nominal, rng)
        for frame in nominal.frames:
            T0 = nominal.frame_transform(jp, frame)
            expected = Z_RIGHT @ T0 if frame in right_frames else T0
            np.testing.assert_allclose(corrected.frame_transform(jp, frame), expected, atol=1e-9, err_msg=frame)
        q = np.array([jp[n] for n in nominal.arm_joint_names("right")])
        for tip in ("gripper", "hand", "hand_camera", "wrist", "upper_shoulder"):
            np.testing.assert_allclose(corrected.fk("right", q, tip), Z_RIGHT @ nominal.fk("right", q, tip), atol=1e-9)
            np.testing.assert_allclose(corrected.fk("left", q, tip), nominal.fk("left", q, tip), atol=1e-12)
    assert corrected.frames == nominal.frames
    for side in ("left", "right"):
        for a, b in zip(corrected.joint_limits(side), nominal.joint_limits(side)):
            np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(corrected.mount_correction("right"), Z_RIGHT)
    np.testing.assert_array_equal(corrected.mount_correction("left"), np.eye(4))


def test_mount_correction_rotates_the_jacobian(model):
    corrected = model.with_mount_correction({"right": Z_RIGHT})
    R = np.kron(np.eye(2), Z_RIGHT[:3, :3])  # linear and angular rows both turn with Z
    q = NEUTRAL_Q + 0.3
    np.testing.assert_allclose(corrected.jacobian("right", q), R @ model.jacobian("right", q), atol=1e-9)


def test_mount_correction_and_tool_offsets_compose_in_either_order(model):
    offsets = {"left": 0.03, "right": -0.02}
    corrections = {"left": Z_LEFT, "right": Z_RIGHT}
    a = model.with_tool_offsets(offsets).with_mount_correction(corrections)
    b = model.with_mount_correction(corrections).with_tool_offsets(offsets)
    c = RobotModel(model.joints, model.frames, tool_offsets=offsets, mount_corrections=corrections)
    tooled = model.with_tool_offsets(offsets)
    rng = np.random.default_rng(17)
    for side, Z in corrections.items():
        q = _random_q(model, side, rng)
        expected = Z @ tooled.fk(side, q)
        for m in (a, b, c):
            np.testing.assert_allclose(m.fk(side, q), expected, atol=1e-9)
            assert m.tool_offset(side) == offsets[side]
            np.testing.assert_array_equal(m.tool_transform(side), tooled.tool_transform(side))
            np.testing.assert_array_equal(m.mount_correction(side), Z)


def test_mount_corrections_replace_this_models(model):
    once = model.with_mount_correction({"right": Z_RIGHT})
    twice = once.with_mount_correction({"right": Z_RIGHT})
    np.testing.assert_allclose(twice.fk("right", NEUTRAL_Q), Z_RIGHT @ model.fk("right", NEUTRAL_Q), atol=1e-9)
    undone = once.with_mount_correction({})
    np.testing.assert_allclose(undone.fk("right", NEUTRAL_Q), model.fk("right", NEUTRAL_Q), atol=1e-12)


def test_identity_mount_correction_is_the_same_model(model):
    same = model.with_mount_correction({"left": np.eye(4), "right": np.eye(4)})
    for a, b in zip(same.joints, model.joints):
        assert a.name == b.name
        np.testing.assert_array_equal(a.origin, b.origin)
    q = NEUTRAL_Q + 0.2
    for side in ("left", "right"):
        np.testing.assert_array_equal(same.fk(side, q), model.fk(side, q))


@pytest.mark.parametrize("side", ["left", "right"])
def test_ik_on_the_corrected_model_is_the_nominal_ik_of_the_uncorrected_target(model, side):
    Z = Z_RIGHT if side == "right" else Z_LEFT
    corrected = model.with_mount_correction({side: Z})
    rng = np.random.default_rng(18 if side == "left" else 19)
    compared = 0
    for _ in range(15):
        T = model.fk(side, _random_q(model, side, rng))
        nominal = model.ik(side, T, NEUTRAL_Q)
        moved = corrected.ik(side, Z @ T, NEUTRAL_Q)
        assert moved.success == nominal.success
        if not nominal.success:
            continue
        compared += 1
        # IK'(Z @ T) == IK(T): the same problem, only expressed in another base.
        np.testing.assert_allclose(moved.q, nominal.q, atol=1e-6)
        pos, rot = pose_errors(Z @ T, corrected.fk(side, moved.q))
        assert pos <= 1e-4 and rot <= 1e-3
    assert compared >= 13


def test_mount_correction_refuses_bad_input(model):
    sheared = np.eye(4)
    sheared[0, 1] = 0.1
    scaled = np.diag([1.01, 1.0, 1.0, 1.0])
    mirrored = np.diag([-1.0, 1.0, 1.0, 1.0])
    projective = np.eye(4)
    projective[3, 0] = 0.1
    nan = np.eye(4)
    nan[0, 3] = np.nan
    for bad in (sheared, scaled, mirrored, projective, nan, np.eye(3), "I"):
        with pytest.raises(ValueError):
            model.with_mount_correction({"right": bad})
    with pytest.raises(ValueError, match="side"):
        model.with_mount_correction({"middle": np.eye(4)})
    with pytest.raises(ValueError, match="mapping"):
        model.with_mount_correction([("right", np.eye(4))])
    with pytest.raises(ValueError, match="side"):
        model.mount_correction("up")


def test_mount_correction_needs_the_mount_joint():
    xml = ("<robot name='x'><link name='base'/><link name='right_arm'/>"
           "<joint name='j' type='fixed'><parent link='base'/><child link='right_arm'/></joint></robot>")
    m = RobotModel.from_xml(xml)
    with pytest.raises(ValueError, match="right_torso_arm_mount"):
        m.with_mount_correction({"right": Z_RIGHT})
    m.with_mount_correction({"right": np.eye(4)})  # nothing to move


# ------------------------------------------------------------------ joint offsets
D_LEFT = np.radians([0.3, -0.2, 0.1, 0.4, -0.3, 0.2, 0.5])


def test_joint_offsets_place_the_arm_where_the_urdf_has_it_at_q_plus_d(model):
    offset = model.with_tool_offsets({"left": 0.05}).with_joint_offsets({"left": D_LEFT})
    shifted = model.with_tool_offsets({"left": 0.05})
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = _random_q(model, "left", rng)
        for tip in ("gripper", "hand", "hand_camera", "lower_elbow"):
            np.testing.assert_allclose(offset.fk("left", q, tip=tip), shifted.fk("left", q + D_LEFT, tip=tip),
                                       atol=1e-12)
        np.testing.assert_allclose(offset.jacobian("left", q), shifted.jacobian("left", q + D_LEFT), atol=1e-12)
        joints = dict(zip(model.arm_joint_names("left"), q))
        moved = dict(zip(model.arm_joint_names("left"), q + D_LEFT))
        np.testing.assert_allclose(offset.frame_transform(joints, "left_hand_camera"),
                                   shifted.frame_transform(moved, "left_hand_camera"), atol=1e-12)
        np.testing.assert_array_equal(offset.fk("right", q * 0.5), shifted.fk("right", q * 0.5))
    # IK: the angles the robot must be given are the URDF's minus the offsets
    q = np.array([0.3, -0.5, -0.2, 1.2, 0.1, 0.9, 0.2])
    result = offset.ik("left", shifted.fk("left", q), q - D_LEFT)
    assert result.success
    np.testing.assert_allclose(result.q, q - D_LEFT, atol=1e-6)
    # kept through the other constructors, and the limits stay the robot's
    for derived in (offset.with_tool_offsets({"left": 0.05}), offset.with_mount_correction({"right": Z_RIGHT})):
        np.testing.assert_array_equal(derived.joint_offsets("left"), D_LEFT)
    np.testing.assert_array_equal(offset.joint_offsets("right"), np.zeros(7))
    for a, b in zip(offset.joint_limits("left"), model.joint_limits("left")):
        np.testing.assert_array_equal(a, b)


def test_joint_offsets_refuse_bad_input(model):
    for bad in (np.zeros(6), np.full(7, np.nan), "d"):
        with pytest.raises(ValueError):
            model.with_joint_offsets({"left": bad})
    with pytest.raises(ValueError, match="side"):
        model.with_joint_offsets({"middle": np.zeros(7)})
    with pytest.raises(ValueError, match="mapping"):
        model.with_joint_offsets([("left", np.zeros(7))])
