"""dualgrasp.ros.bringup.PlanningModels without a master (named test_ros_bringup:
test/unit/robot/test_bringup.py holds the robot layer's): the mount corrections of an arm
alignment reach every model it makes, and are logged once."""
import numpy as np
import pytest

pytest.importorskip("baxter_core_msgs.msg", reason="workspace not built/sourced: run via `make test`")

from scipy.spatial.transform import Rotation  # noqa: E402

from dualgrasp.robot.end_effector import load_gripper_config  # noqa: E402
from dualgrasp.robot.kinematics import NEUTRAL_Q  # noqa: E402
from dualgrasp.ros import bringup  # noqa: E402


class FakeLog:
    def __init__(self):
        self.lines = []

    def info(self, fmt, *args):
        self.lines.append(("info", fmt % args))

    def warning(self, fmt, *args):
        self.lines.append(("warning", fmt % args))


@pytest.fixture
def no_description(monkeypatch):
    monkeypatch.setattr(bringup.rospy, "get_param", lambda name, default=None: "")


def _z():
    Z = np.eye(4)
    Z[:3, :3] = Rotation.from_rotvec(np.radians([0.0, 0.1, 0.2])).as_matrix()
    Z[:3, 3] = [0.002, -0.001, 0.003]
    return Z


def test_every_model_carries_the_mount_corrections_and_they_are_logged_once(no_description):
    log, Z = FakeLog(), _z()
    gripper = load_gripper_config()
    plain = bringup.PlanningModels(gripper, FakeLog()).new()
    models = bringup.PlanningModels(gripper, log, mount_corrections={"right": Z})
    for model in (models.new(), models.new()):
        np.testing.assert_allclose(model.fk("right", NEUTRAL_Q), Z @ plain.fk("right", NEUTRAL_Q), atol=1e-9)
        np.testing.assert_allclose(model.fk("left", NEUTRAL_Q), plain.fk("left", NEUTRAL_Q), atol=1e-12)
    applied = [text for level, text in log.lines if "mount corrections" in text]
    assert applied == ["arm alignment: planning with mount corrections right 3.7 mm (2.0, -1.0, 3.0), 0.22 deg"]
    # The robot's IK service is asked in its own (uncorrected) gripper frame: tool transforms only.
    for side in ("left", "right"):
        np.testing.assert_array_equal(models.tool_transforms(models.new())[side], plain.tool_transform(side))


def test_no_corrections_log_nothing_and_plan_on_the_urdf(no_description):
    log = FakeLog()
    model = bringup.PlanningModels(load_gripper_config(), log, mount_corrections={}).new()
    assert not any("mount corrections" in text for _, text in log.lines)
    np.testing.assert_array_equal(model.mount_correction("right"), np.eye(4))


def test_a_bad_correction_is_refused_at_construction(no_description):
    with pytest.raises(ValueError):
        bringup.PlanningModels(load_gripper_config(), FakeLog(), mount_corrections={"right": 2 * np.eye(4)})


# ------------------------------------------------------------------ the camera calibration's joint offsets
D_LEFT = np.radians([0.3, -0.2, 0.1, 0.4, -0.3, 0.2, 0.5])


def _calibration_file(tmp_path, name="cal.yaml", offsets=True):
    """calibrate_hand_camera's file: intrinsics, the camera on the hand and (``offsets``) the left
    arm's joint zero offsets d over all 7 joints (written out of SDK order, as a file may hold them)."""
    from dualgrasp.perception.camera import CameraModel
    from dualgrasp.perception.hand_eye import CameraMount, JointOffsets, write_camera_calibration
    from dualgrasp.robot.spec import arm_joint_names

    names = list(arm_joint_names("left"))
    order = [3, 0, 6, 1, 5, 2, 4]
    joints = JointOffsets("left", [names[i] for i in order], D_LEFT[order], np.full(7, 1e-4)) if offsets else None
    mount = CameraMount("left_hand", "left_hand_camera", np.eye(4), joint_offsets=joints)
    return write_camera_calibration(tmp_path / name, CameraModel.from_intrinsics(403.2, 404.0, 650.9, 405.5),
                                    camera_mount=mount)


def _perception(**given):
    from dualgrasp.perception.settings import PerceptionSettings
    return PerceptionSettings.from_mapping(given, "test")


def test_the_camera_calibrations_joint_offsets_in_the_improved_mode_are_logged_once(tmp_path):
    path = _calibration_file(tmp_path)
    log = FakeLog()
    offsets = bringup.hand_camera_joint_offsets(_perception(mode="improved", camera_calibration_file=str(path)), log)
    assert set(offsets) == {"left"}
    np.testing.assert_allclose(offsets["left"], D_LEFT, atol=1e-15)  # back in SDK order s0 .. w2
    lines = [text for _, text in log.lines]
    assert len(lines) == 1 and str(path) in lines[0] and "left_s0 +0.300 deg (sd 0.006)" in lines[0]


def test_no_file_a_file_without_offsets_and_the_paper_mode_give_none(tmp_path):
    log = FakeLog()
    assert bringup.hand_camera_joint_offsets(_perception(), log) == {}  # the shipped perception.yaml: no file
    assert log.lines == []
    plain = _calibration_file(tmp_path, "plain.yaml", offsets=False)
    assert bringup.hand_camera_joint_offsets(_perception(camera_calibration_file=str(plain)), log) == {}
    assert "has no joint offsets" in log.lines[-1][1]
    path = _calibration_file(tmp_path)
    for mode in ("paper", "raw"):
        assert bringup.hand_camera_joint_offsets(_perception(mode=mode, camera_calibration_file=str(path)), log) == {}
        assert f"the {mode} mode plans on the URDF's joint zeros" in log.lines[-1][1]
    # the paper mode does not even read it: a missing file is no error there
    missing = str(tmp_path / "missing.yaml")
    assert bringup.hand_camera_joint_offsets(_perception(mode="paper", camera_calibration_file=missing), log) == {}


@pytest.mark.parametrize("change, match", [
    ({"offsets_rad": [0.1] * 6}, "offsets_rad"),
    ({"joints": ["left_s0", "left_q9"]}, "joints"),
    ({"side": "middle"}, "side"),
    ({"offset_rad": [0.0] * 7}, "offset_rad"),
])
def test_a_malformed_offsets_block_or_an_unreadable_file_is_a_config_error(tmp_path, change, match):
    import yaml

    from dualgrasp.errors import ConfigError

    path = _calibration_file(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["dualgrasp"]["joint_offsets"].update(change)
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=match) as err:
        bringup.hand_camera_joint_offsets(_perception(camera_calibration_file=str(path)), FakeLog())
    assert str(path) in str(err.value)
    with pytest.raises(ConfigError, match="cannot read"):
        bringup.hand_camera_joint_offsets(_perception(camera_calibration_file=str(tmp_path / "none.yaml")), FakeLog())


def test_every_model_carries_the_joint_offsets(no_description):
    gripper = load_gripper_config()
    plain = bringup.PlanningModels(gripper, FakeLog()).new()
    models = bringup.PlanningModels(gripper, FakeLog(), mount_corrections={"right": _z()},
                                    joint_offsets={"left": D_LEFT})
    for model in (models.new(), models.new()):
        np.testing.assert_allclose(model.fk("left", NEUTRAL_Q), plain.fk("left", NEUTRAL_Q + D_LEFT), atol=1e-12)
        np.testing.assert_allclose(model.mount_correction("right"), _z(), atol=1e-12)
    # the IK service's tool transforms do not change with the offsets (the hand's gripper is fixed)
    for side in ("left", "right"):
        np.testing.assert_array_equal(models.tool_transforms(models.new())[side], plain.tool_transform(side))
    with pytest.raises(ValueError):
        bringup.PlanningModels(gripper, FakeLog(), joint_offsets={"left": np.zeros(6)})
