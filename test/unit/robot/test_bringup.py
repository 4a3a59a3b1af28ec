"""dualgrasp.robot.bringup (a controller's start on a Baxter) and dualgrasp.robot.urdf_fragments.

Ground truth: the shipped urdf/baxter.urdf puts <side>_gripper at the extended narrow fingertips,
0.1577 m past <side>_hand; a real robot without a gripper fragment 0.025 m (sdk_facts.md section 5).
"""
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualgrasp.errors import NotEnabled, Shutdown, ToolFrameMismatch
from dualgrasp.robot.bringup import (WAITING_FOR_ENABLE, WAITING_FOR_PREFLIGHT, RobotBringup,
                                     describe_mount_corrections, planning_model,
                                     require_tool_frames_on_model, require_tool_frames_on_tf)
from dualgrasp.robot.end_effector import load_gripper_config
from dualgrasp.robot.kinematics import DEFAULT_URDF_PATH, NEUTRAL_Q, RobotModel
from dualgrasp.robot.state import EstopButton, EstopSource, RobotStatus
from dualgrasp.robot.tool_frame import gripper_fragment
from dualgrasp.robot.urdf_fragments import (attach_gripper, bare_gripper_urdf, check_fragment, gripper_subtree_names,
                                            without_gripper)

SIDES = ("left", "right")
FINGERTIP_M = 0.1577
BARE_M = 0.025
BARE_FIXTURE = Path(__file__).resolve().parents[2] / "data" / "urdf" / "baxter_bare_gripper.urdf"


@pytest.fixture(scope="module")
def shipped_xml():
    return Path(DEFAULT_URDF_PATH).read_text()


@pytest.fixture(scope="module")
def bare_xml(shipped_xml):
    return bare_gripper_urdf(shipped_xml)


def gripper(offset=0.0):
    return load_gripper_config({"tool": {"tool_offset": {s: offset for s in SIDES}}})


# ------------------------------------------------------------------ urdf_fragments
@pytest.mark.parametrize("side", SIDES)
def test_bare_urdf_puts_the_gripper_25_mm_past_the_hand(bare_xml, shipped_xml, side):
    bare, shipped = RobotModel.from_xml(bare_xml), RobotModel.from_xml(shipped_xml)
    fixture = RobotModel.from_xml(BARE_FIXTURE.read_text())
    for q in (NEUTRAL_Q, NEUTRAL_Q + 0.2):
        tip_bare, tip_shipped = bare.fk(side, q), shipped.fk(side, q)
        # the gripper moved back along the hand's z by 0.1577 - 0.025 m, orientation unchanged
        np.testing.assert_allclose(tip_bare[:3, :3], tip_shipped[:3, :3], atol=1e-12)
        back = tip_shipped[:3, 3] - tip_bare[:3, 3]
        np.testing.assert_allclose(back, tip_shipped[:3, 2] * (FINGERTIP_M - BARE_M), atol=1e-9)
        np.testing.assert_allclose(tip_bare, fixture.fk(side, q), atol=1e-9)  # = the captured robot's


def test_without_gripper_drops_only_the_gripper_subtrees(shipped_xml):
    joints, links = gripper_subtree_names(shipped_xml, "left")
    assert "left_gripper_base" in joints and "left_gripper" in links
    stripped = without_gripper(shipped_xml)
    for side in SIDES:
        j, lk = gripper_subtree_names(shipped_xml, side)
        assert all(f'name="{name}"' not in stripped for name in j + lk)
    assert 'name="left_hand"' in stripped and 'name="right_hand_camera"' in stripped


@pytest.mark.parametrize("side", SIDES)
def test_attaching_the_shipped_fragment_restores_the_fingertips(bare_xml, shipped_xml, side):
    fragment = gripper_fragment(shipped_xml, side)
    assert check_fragment(f"{side}_hand", f"{side}_gripper_base", fragment) == side
    restored = RobotModel.from_xml(attach_gripper(bare_xml, side, fragment))
    np.testing.assert_allclose(restored.fk(side, NEUTRAL_Q), RobotModel.from_xml(shipped_xml).fk(side, NEUTRAL_Q),
                               atol=1e-12)


def test_a_fragment_for_the_wrong_hand_or_joint_is_refused(shipped_xml):
    fragment = gripper_fragment(shipped_xml, "left")
    with pytest.raises(ValueError, match="gripper fragment's root joint"):
        check_fragment("left_hand", "left_endpoint", fragment)
    with pytest.raises(ValueError, match="only the hands"):
        check_fragment("torso", "left_gripper_base", fragment)


# ------------------------------------------------------------------ planning model and the tool-frame check
def test_bare_description_is_refused_without_and_accepted_with_the_tool_offset(bare_xml):
    with pytest.raises(ToolFrameMismatch, match="tool_offset.left: 0.1327"):
        require_tool_frames_on_model(planning_model(bare_xml, gripper(0.0)), gripper(0.0), "/robot_description")
    checks = require_tool_frames_on_model(planning_model(bare_xml, gripper(0.1327)), gripper(0.1327),
                                          "/robot_description")
    assert [c.side for c in checks] == list(SIDES)
    assert all(abs(c.axial - FINGERTIP_M) < 1e-6 for c in checks)


def test_no_description_plans_on_the_package_urdf():
    model = planning_model("", gripper(0.0))
    assert all(abs(c.axial - FINGERTIP_M) < 1e-6
               for c in require_tool_frames_on_model(model, gripper(0.0), "urdf/baxter.urdf"))


def _correction(xyz, rotvec):
    Z = np.eye(4)
    Z[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    Z[:3, 3] = xyz
    return Z


def test_mount_corrections_are_applied_after_the_tool_offsets(bare_xml):
    Z = _correction([0.003, -0.002, 0.004], np.radians([0.1, -0.2, 0.15]))
    tooled = planning_model(bare_xml, gripper(0.1327))
    corrected = planning_model(bare_xml, gripper(0.1327), {"right": Z})
    for tip in ("gripper", "hand", "hand_camera"):
        np.testing.assert_allclose(corrected.fk("right", NEUTRAL_Q, tip), Z @ tooled.fk("right", NEUTRAL_Q, tip),
                                   atol=1e-9)
        np.testing.assert_allclose(corrected.fk("left", NEUTRAL_Q, tip), tooled.fk("left", NEUTRAL_Q, tip),
                                   atol=1e-12)
    assert corrected.tool_offset("right") == 0.1327
    # A correction moves hand and gripper alike: the tool-frame check sees the same fingertips.
    checks = require_tool_frames_on_model(corrected, gripper(0.1327), "/robot_description")
    assert all(abs(c.axial - FINGERTIP_M) < 1e-6 for c in checks)
    np.testing.assert_array_equal(planning_model(bare_xml, gripper(0.1327), {}).fk("right", NEUTRAL_Q),
                                  tooled.fk("right", NEUTRAL_Q))


D_LEFT = np.radians([0.3, -0.2, 0.1, 0.4, -0.3, 0.2, 0.5])  # the left arm's joint zero offsets [rad]


def test_joint_offsets_are_applied_with_the_tool_offsets_and_the_mount_corrections(bare_xml):
    """The planner's left arm at q is the tooled URDF's at q + d (hand, gripper, hand camera);
    the right arm keeps its mount correction; the fingertip check is unchanged."""
    Z = _correction([0.003, -0.002, 0.004], np.radians([0.1, -0.2, 0.15]))
    tooled = planning_model(bare_xml, gripper(0.1327), {"right": Z})
    model = planning_model(bare_xml, gripper(0.1327), {"right": Z}, joint_offsets={"left": D_LEFT})
    q = NEUTRAL_Q + np.array([0.1, -0.1, 0.05, 0.1, 0.0, -0.1, 0.2])
    for tip in ("gripper", "hand", "hand_camera"):
        np.testing.assert_allclose(model.fk("left", q, tip), tooled.fk("left", q + D_LEFT, tip), atol=1e-12)
        np.testing.assert_allclose(model.fk("right", q, tip), tooled.fk("right", q, tip), atol=1e-12)
    np.testing.assert_array_equal(model.joint_offsets("left"), D_LEFT)
    np.testing.assert_array_equal(model.mount_correction("right"), Z)
    assert model.tool_offset("left") == 0.1327
    checks = require_tool_frames_on_model(model, gripper(0.1327), "/robot_description")
    assert all(abs(c.axial - FINGERTIP_M) < 1e-6 for c in checks)
    np.testing.assert_array_equal(planning_model(bare_xml, gripper(0.1327), joint_offsets={}).joint_offsets("left"),
                                  np.zeros(7))
    with pytest.raises(ValueError):
        planning_model("", gripper(0.0), joint_offsets={"left": np.zeros(6)})


def test_a_bad_mount_correction_is_refused():
    with pytest.raises(ValueError):
        planning_model("", gripper(0.0), {"right": np.diag([1.0, 1.0, 2.0, 1.0])})
    with pytest.raises(ValueError, match="side"):
        planning_model("", gripper(0.0), {"centre": np.eye(4)})


def test_mount_corrections_are_described_in_mm_and_deg():
    Z = _correction([0.001, -0.002, 0.002], [0.0, 0.0, np.radians(0.25)])
    assert describe_mount_corrections({"right": Z}) == "right 3.0 mm (1.0, -2.0, 2.0), 0.25 deg"
    assert describe_mount_corrections({}) == "none"


def _along_z(d):
    T = np.eye(4)
    T[2, 3] = d
    return T


def test_tf_check_adds_the_configured_offset():
    bare_tf = lambda hand, grip: _along_z(BARE_M)  # noqa: E731 (the robot's tf without a fragment)
    with pytest.raises(ToolFrameMismatch, match="132.7 mm short of the fingertips"):
        require_tool_frames_on_tf(bare_tf, gripper(0.0))
    checks = require_tool_frames_on_tf(bare_tf, gripper(0.1327))
    assert all(c.passed and c.source == "tf" for c in checks)


# ------------------------------------------------------------------ waiting for the robot and the preflight
class FakeLog:
    def __init__(self):
        self.lines = []

    def info(self, fmt, *args):
        self.lines.append(("info", fmt % args if args else fmt))

    def warning(self, fmt, *args):
        self.lines.append(("warning", fmt % args if args else fmt))


class FakeTime:
    def __init__(self):
        self.t = 0.0

    def sleep(self, dt):
        self.t += dt

    def clock(self):
        return self.t


def status(enabled, stopped=False):
    return RobotStatus(ready=enabled, enabled=enabled, stopped=stopped, error=False,
                       estop_button=EstopButton.UNPRESSED, estop_source=EstopSource.NONE)


def bringup(statuses, shutdown_after=None):
    """A RobotBringup over a scripted state: statuses[i] at the i-th look (the last repeats)."""
    log, time_ = FakeLog(), FakeTime()
    looks = []

    def next_status():
        looks.append(time_.t)
        return statuses[min(len(looks) - 1, len(statuses) - 1)]

    def is_shutdown():
        return shutdown_after is not None and time_.t >= shutdown_after

    b = RobotBringup(next_status, log, is_shutdown, sleep=time_.sleep, clock=time_.clock, poll_s=0.5,
                     message_period_s=10.0)
    return b, log, time_


def test_wait_until_enabled_says_why_periodically_and_returns_when_enabled():
    states = [None] + [status(False)] * 60 + [status(True)]
    b, log, time_ = bringup(states)
    assert b.wait_until_enabled().enabled
    warnings = [text for kind, text in log.lines if kind == "warning"]
    # 61 disabled looks 0.5 s apart = 30.5 s: a message at 0, 10, 20, 30 s
    assert len(warnings) == 4
    assert "no robot/state yet" in warnings[0] and all(w.startswith(WAITING_FOR_ENABLE) for w in warnings)
    assert "disabled" in warnings[1]
    assert log.lines[-1] == ("info", "robot enabled")
    assert time_.t == pytest.approx(30.5)


def test_wait_until_enabled_stops_at_shutdown():
    b, _, _ = bringup([status(False)], shutdown_after=2.0)
    with pytest.raises(Shutdown):
        b.wait_until_enabled()


def test_wait_for_preflight_waits_through_no_result_and_a_failure():
    b, log, time_ = bringup([status(True)])
    verdicts = iter([None] * 25 + [False] * 25 + [True])
    b.wait_for_preflight(lambda: next(verdicts))
    warnings = [text for kind, text in log.lines if kind == "warning"]
    assert time_.t == pytest.approx(25.0)
    assert [w.startswith(WAITING_FOR_PREFLIGHT) for w in warnings] == [True, True, True]
    assert "no result yet" in warnings[0] and "it failed" in warnings[-1]
    assert log.lines[-1] == ("info", "preflight passed")


def test_wait_for_preflight_stops_at_shutdown():
    b, _, _ = bringup([status(True)], shutdown_after=1.0)
    with pytest.raises(Shutdown):
        b.wait_for_preflight(lambda: None)


class FakeGripper:
    def __init__(self, failures=()):
        self.failures = list(failures)
        self.calls = []

    def calibrate(self, timeout, clear, parameters):
        self.calls.append((timeout, clear, parameters))
        if self.failures:
            raise self.failures.pop(0)


def test_prepare_grippers_calibrates_and_configures_each_with_the_configured_values():
    b, log, _ = bringup([status(True)])
    left, right = FakeGripper(), FakeGripper()
    params = gripper().configure
    b.prepare_grippers({"left": left, "right": right}, params, timeout=5.0)
    assert left.calls == [(5.0, False, params)] and right.calls == [(5.0, False, params)]
    assert params.as_args() == {"velocity": 50.0, "moving_force": 40.0, "holding_force": 30.0, "dead_zone": 5.0}
    assert any("left gripper calibrated and configured (velocity 50" in t for _, t in log.lines)


def test_a_calibration_interrupted_by_a_disable_is_repeated_once_enabled_again():
    # looks: 1 enabled (before), 2 disabled (after the failure), 3 disabled, 4 enabled
    b, log, _ = bringup([status(True), status(False), status(False), status(True)])
    g = FakeGripper([NotEnabled("robot disabled")])
    b.prepare_grippers({"left": g}, gripper().configure, timeout=5.0)
    assert len(g.calls) == 2
    assert any("calibration was interrupted" in t for _, t in log.lines)


def test_a_calibration_failure_on_an_enabled_robot_is_raised():
    b, _, _ = bringup([status(True)])
    with pytest.raises(NotEnabled):
        b.prepare_grippers({"left": FakeGripper([NotEnabled("x")])}, gripper().configure, timeout=5.0)
