"""perception.hand_eye's joint zero offsets against ground truth: board views of an arm whose joint
zeros are off (the URDF at q + d), exact projections of a known camera plus 0.1 px noise; the
estimate, its gates, the calibration file and the camera placed from tf with the offsets."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualgrasp.errors import ConfigError
from dualgrasp.perception.camera import BAXTER_LEFT_HAND_1280x800, CameraModel
from dualgrasp.perception.hand_eye import (BoardView, CalibrationRefused, CameraMount, JointOffsets, Refusal,
                                           calibrate_hand_camera, load_board, load_camera_calibration,
                                           load_hand_eye_settings, pose_error, write_camera_calibration)
from dualgrasp.robot.joint_chain import chain_links, sample_from_model
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.robot.view_poses import generate_view_poses, load_view_settings
from dualgrasp.transforms import invert_transform, make_transform

TRUE = BAXTER_LEFT_HAND_1280x800
FREE = ("left_s1", "left_e0", "left_e1", "left_w0", "left_w1")
#: the true arm's zero offsets [rad] (SDK order): tenths of a degree, as an arm drifts between calibrations
D_TRUE = np.radians([0.15, 0.12, -0.2, 0.25, -0.18, 0.3, 0.1])
X_TRUE = make_transform(Rotation.from_euler("xyz", [0.004, -0.008, -1.5708 + 0.006]).as_matrix(),
                        [0.03925, 0.0112, 0.015955])
BOARD_IN_BASE = make_transform(Rotation.from_euler("z", 0.2).as_matrix(), [0.65, 0.12, -0.10])
#: left arm angles with the hand camera about 0.4 m above the board, looking down (the IK seed)
SEED_Q = np.array([-0.7441, -1.1298, -0.4112, 1.5767, 0.1869, 1.163, -0.4091])


@pytest.fixture(scope="module")
def model():
    return load_urdf()


@pytest.fixture(scope="module")
def views(model):
    """The shipped view poses (15, robot.view_poses: the nominal IK of camera poses turned about
    every axis around the board); the TRUE arm at those
    angles is the URDF's at q + D_TRUE, its camera X_TRUE on the hand; tf (what is recorded) is
    the URDF's at q, with the chain split at every joint."""
    true_arm = model.with_joint_offsets({"left": D_TRUE})
    links = chain_links(model, "left", model.arm_joint_names("left"))
    rng = np.random.default_rng(4)
    ids = np.array(load_board()[0].ids)
    board = load_board()[0]
    obj = np.vstack([board.tag_corners(i) for i in ids])
    out, solved = [], []
    target = np.array([BOARD_IN_BASE[0, 3], BOARD_IN_BASE[1, 3], BOARD_IN_BASE[2, 3]])
    for k, pose in enumerate(generate_view_poses(model, target, load_view_settings(), SEED_Q)):
        q = pose.q
        solved.append(q)
        T_cam_true = true_arm.fk("left", q, tip="hand") @ X_TRUE
        T_cam_board = invert_transform(T_cam_true) @ BOARD_IN_BASE
        uv = TRUE.project(obj @ T_cam_board[:3, :3].T + T_cam_board[:3, 3]) + rng.normal(0.0, 0.1, (len(obj), 2))
        inside = TRUE.in_image(uv, margin=5.0)
        keep = np.repeat([inside[4 * j:4 * j + 4].all() for j in range(len(ids))], 4)
        out.append(BoardView(uv[keep], obj[keep], np.repeat(ids, 4)[keep], model.fk("left", q, tip="hand"),
                             f"view{k:02d}", chain=sample_from_model(model, "left", q, links)))
    return out, solved


def _settings(**gates):
    s = load_hand_eye_settings(mapping={"estimation": {"joint_offsets": list(FREE)}, "gates": gates})
    assert s.joint_offsets == FREE
    return s


def _initial():
    return CameraModel.from_intrinsics(TRUE.fx * 1.01, TRUE.fy * 1.01, TRUE.cx + 2.0, TRUE.cy - 1.5, D=TRUE.D * 0.9)


def test_the_zeros_of_five_joints_are_recovered_with_the_camera(model, views):
    views, angles = views
    board = load_board()[0]
    plain = calibrate_hand_camera(views, board, _initial(), load_hand_eye_settings().with_gates_off())
    result = calibrate_hand_camera(views, board, _initial(), _settings())
    o = result.joint_offsets
    assert o.joints == FREE and result.method.endswith("+joint_offsets")
    d_free = D_TRUE[[1, 2, 3, 4, 5]]
    # 0.1 px noise, 15 views: within 0.01 deg, and the stated sd covers the error (5 sigma)
    assert np.max(np.abs(np.degrees(o.offsets_rad - d_free))) < 0.01
    assert np.all(np.abs(o.offsets_rad - d_free) <= 5 * o.sd_rad + 1e-6)
    np.testing.assert_allclose(o.arm_offsets(), np.r_[0.0, d_free, 0.0], atol=math.radians(0.01))
    assert result.joint_fit.rms_after_px < 0.15 < result.joint_fit.rms_before_px
    assert result.residual.point_rms_mm < plain.residual.point_rms_mm
    # The camera as perception places it (tf's links with the offsets, then the mount) against the
    # truth: s0 and w2 are not estimated. An s0 offset turns the whole arm about the shoulder's
    # axis, M, the same in every view (the board's pose in base takes it, and it cancels against
    # the arm's own gripper); a w2 offset turns the hand before the camera (the mount takes it).
    true_arm = model.with_joint_offsets({"left": D_TRUE})
    s0_only = model.with_joint_offsets({"left": np.r_[D_TRUE[0], np.zeros(6)]})
    worst = (0.0, 0.0)
    for v, q in zip(views, angles):
        M = s0_only.fk("left", q, tip="hand") @ invert_transform(model.fk("left", q, tip="hand"))
        placed = v.chain.restricted(FREE).pose(o.offsets_rad) @ result.T_hand_camera
        without = v.T_base_hand @ plain.T_hand_camera
        truth = invert_transform(M) @ true_arm.fk("left", q, tip="hand") @ X_TRUE
        dt, dr = pose_error(placed, truth)
        assert dt < 2e-4 and math.degrees(dr) < 0.02
        worst = max(worst, pose_error(without, truth))
    assert worst[0] > 1e-3                 # without the offsets the camera is off by millimetres


def test_implausible_or_loose_offsets_are_refused_and_chains_are_needed(views):
    views, _ = views
    board = load_board()[0]
    with pytest.raises(CalibrationRefused) as err:
        calibrate_hand_camera(views, board, _initial(), _settings(max_joint_offset_deg=0.1))
    assert err.value.reason is Refusal.JOINT_OFFSETS and "left_w0" in str(err.value)
    with pytest.raises(CalibrationRefused, match="poorly determined") as err:
        calibrate_hand_camera(views, board, _initial(), _settings(max_joint_offset_sd_deg=1e-6))
    with pytest.raises(ValueError, match="chain"):
        calibrate_hand_camera([BoardView(v.image_points, v.object_points, v.ids, v.T_base_hand, v.name)
                               for v in views], board, _initial(), _settings())
    for bad in (["left_s1", "right_e0"], ["left_x1"], ["left_s1", "left_s1"]):
        with pytest.raises(ConfigError, match="joint_offsets"):
            load_hand_eye_settings(mapping={"estimation": {"joint_offsets": bad}})


def test_the_file_carries_the_offsets_and_the_camera_is_placed_from_tf_with_them(model, tmp_path):
    offsets = JointOffsets("left", ("left_w0", "left_s1"), np.radians([0.25, 0.15]), np.radians([0.002, 0.001]))
    assert offsets.joints == ("left_s1", "left_w0")                      # chain order
    np.testing.assert_allclose(offsets.offsets_rad, np.radians([0.15, 0.25]))
    mount = CameraMount("left_hand", "left_hand_camera", X_TRUE, joint_offsets=offsets)
    path = write_camera_calibration(tmp_path / "cal.yaml", TRUE, camera_mount=mount)
    calibration = load_camera_calibration(path)
    back = calibration.camera_mount(str(path))
    assert back.joint_offsets.joints == offsets.joints
    np.testing.assert_allclose(back.joint_offsets.offsets_rad, offsets.offsets_rad)
    np.testing.assert_allclose(calibration.joint_offsets().arm_offsets(), np.radians([0, 0.15, 0, 0, 0.25, 0, 0]))
    # tf at one stamp: base -> each link, as robot_state_publisher has them (the URDF at q)
    q = np.array([-0.6, -1.0, -0.3, 1.5, 0.2, 1.1, -0.4])
    joints = dict(zip(model.arm_joint_names("left"), q))
    tf = {f: model.frame_transform(joints, f) for f in model.frames if f.startswith("left_")}
    links = back.chain_links(model)
    placed = back.camera_from_tf(tf.get, links)
    expected = model.with_joint_offsets({"left": offsets.arm_offsets()}).fk("left", q, tip="hand") @ X_TRUE
    np.testing.assert_allclose(placed, expected, atol=1e-12)
    assert back.camera_from_tf(lambda frame: None if frame == "left_upper_forearm" else tf[frame], links) is None
    with pytest.raises(ValueError, match="chain links"):
        back.camera_from_tf(tf.get)
    plain = CameraMount("left_hand", "left_hand_camera", X_TRUE)
    assert plain.chain_links(model) is None
    np.testing.assert_allclose(plain.camera_from_tf(tf.get), tf["left_hand"] @ X_TRUE)


@pytest.mark.parametrize("change, match", [
    ({"side": "middle"}, "side"), ({"joints": ["left_s1", "right_e0"]}, "joints"),
    ({"offsets_rad": [0.1]}, "offsets_rad"), ({"sd_rad": [float("nan"), 0.0]}, "sd_rad"), ({"extra": 1}, "extra")])
def test_a_malformed_offsets_block_is_refused(tmp_path, change, match):
    offsets = JointOffsets("left", ("left_s1", "left_w0"), np.radians([0.15, 0.25]), np.radians([0.001, 0.002]))
    data = dict(offsets.to_mapping(), **change)
    with pytest.raises(ConfigError, match=match):
        JointOffsets.from_mapping(data, "cal.yaml")


def test_offsets_without_the_camera_mount_are_refused(tmp_path):
    offsets = JointOffsets("left", ("left_s1",), np.radians([0.15]), np.radians([0.001]))
    path = write_camera_calibration(tmp_path / "cal.yaml", TRUE, camera_mount=CameraMount(
        "left_hand", "left_hand_camera", X_TRUE, joint_offsets=offsets))
    text = path.read_text()
    start = text.index("  camera_to_hand:")
    end = text.index("  joint_offsets:")
    (tmp_path / "bad.yaml").write_text(text[:start] + text[end:])
    with pytest.raises(ConfigError, match="without dualgrasp.camera_to_hand"):
        load_camera_calibration(tmp_path / "bad.yaml").joint_offsets("bad.yaml")
