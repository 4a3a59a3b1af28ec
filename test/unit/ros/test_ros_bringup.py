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
