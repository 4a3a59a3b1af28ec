"""The main controller's parameters (dualgrasp.ros.main_controller, no master): the shipped
grasp.yaml as launch loads it is accepted, the ~sync_mode / ~ik overrides apply, and a typo
(``plan: {aproach_height: 0.1}``) makes the node refuse to start with exit code 2 naming the key,
both through main() and through scripts/main_controller_node."""
import logging
import pathlib
import runpy

import pytest
import rospy

from dualgrasp.config import shipped_config
from dualgrasp.errors import ConfigError
from dualgrasp.ros import main_controller as mc
from dualgrasp.ros import nodes

SCRIPT = pathlib.Path(__file__).resolve().parents[3] / "scripts" / "main_controller_node"
SOURCE = "/main_controller private parameters (~)"
TYPO = {"plan": {"aproach_height": 0.1}}


def test_the_shipped_file_as_launch_loads_it():
    params = mc.MainControllerParams.from_params(shipped_config("grasp.yaml"), SOURCE)
    assert params.plan.approach_height == shipped_config("grasp.yaml")["plan"]["approach_height"]
    assert params.settings.ik == "local" and params.sequence_start is None
    assert params.selection_reset_service == "dualgrasp/reset_selection"  # not in the yaml: the code's default
    assert params.gripper.tool.offset("left") == 0.0 and params.gripper.configure.holding_force == 30.0


def test_overrides_and_node_keys():
    p = mc.MainControllerParams.from_params({"controller": {"sync_mode": "stamp"}, "sync_mode": "delay",
                                             "ik": "service", "sequence_start": 5, "selection_reset_service": ""},
                                            SOURCE)
    assert p.settings.sync_mode == "delay" and p.settings.ik == "service"
    assert p.sequence_start == 5 and p.selection_reset_service == ""
    assert not p.wait_for_preflight  # not in the yaml: the code's default (dualgrasp.launch sets it)
    assert mc.MainControllerParams.from_params({"wait_for_preflight": True}, SOURCE).wait_for_preflight
    with pytest.raises(ConfigError, match="wait_for_preflight must be true or false") as err:
        mc.MainControllerParams.from_params({"wait_for_preflight": "yes"}, SOURCE)
    assert err.value.key == "wait_for_preflight"


def test_verification_parameters():
    shipped = shipped_config("grasp.yaml")["verify"]
    p = mc.MainControllerParams.from_params(shipped_config("grasp.yaml"), SOURCE)
    assert p.verification.enabled is shipped["enabled"] is False
    assert p.verify_service == "dualgrasp/verify_markers"  # not in the yaml: the code's default
    on = mc.MainControllerParams.from_params({"verify": {"enabled": True}}, SOURCE)
    assert on.verification.enabled and on.verification.max_correction == shipped["max_correction"]
    with pytest.raises(ConfigError) as err:
        mc.MainControllerParams.from_params({"verify": {"enable": True}}, SOURCE)
    assert err.value.key == "verify.enable"


@pytest.mark.parametrize("params, key", [(TYPO, "plan.aproach_height"), ({"controler": {}}, "controler"),
                                         ({"controller": {"ikk": "local"}}, "controller.ikk")])
def test_unknown_keys_are_refused(params, key):
    with pytest.raises(ConfigError) as err:
        mc.MainControllerParams.from_params(params, SOURCE)
    assert err.value.source == SOURCE and err.value.key == key
    assert f"unknown key '{key}'" in str(err.value)


def test_main_exits_2_on_a_typo_before_touching_the_robot(caplog):
    started = []
    with caplog.at_level(logging.CRITICAL):
        code = mc.main(params=TYPO, source=SOURCE, init_node=started.append,
                       spin=lambda: pytest.fail("must not spin"))
    assert code == nodes.EXIT_CONFIG_ERROR == 2 and started == ["main_controller"]
    assert "plan.aproach_height" in caplog.text and SOURCE in caplog.text


def test_the_script_maps_the_config_error_to_exit_code_2(monkeypatch, caplog):
    monkeypatch.setattr(rospy, "init_node", lambda *a, **k: None)
    monkeypatch.setattr(nodes, "private_params", lambda: dict(TYPO))
    with caplog.at_level(logging.CRITICAL), pytest.raises(SystemExit) as exit_:
        runpy.run_path(str(SCRIPT), run_name="__main__")
    assert exit_.value.code == 2
    assert "unknown key 'plan.aproach_height'" in caplog.text


def test_grasp_request_and_result_msg():
    from dualgrasp.control.outcomes import Failure
    from dualgrasp.control.sequencer import GraspResult
    from dualgrasp.msg import GraspObjectGoal

    goal = GraspObjectGoal(target_index=2)
    assert mc.grasp_request(goal).target_index == 2 and mc.grasp_request(goal).place_offset is None
    goal.use_place_offset, goal.place_offset.y = True, 0.05
    assert mc.grasp_request(goal).place_offset.tolist() == [0.0, 0.05, 0.0]
    result = GraspResult(False, "plan refused: x", Failure.PLAN_REFUSED, ["open"], [0.2], [float("nan")], 0.0)
    msg = mc.grasp_result_msg(result)
    assert (msg.success, msg.reason, list(msg.phase_names), list(msg.phase_durations)) == \
        (False, "plan refused: x", ["open"], [0.2])


# ------------------------------------------------------------------------------------ goals
import threading  # noqa: E402

from actionlib_msgs.msg import GoalStatus  # noqa: E402

from dualgrasp.control.outcomes import Failure  # noqa: E402
from dualgrasp.control.safety import ControllerStatus  # noqa: E402
from dualgrasp.control.sequencer import GraspResult  # noqa: E402
from dualgrasp.msg import GraspObjectGoal  # noqa: E402


class FakeHandle:
    """An actionlib ServerGoalHandle stand-in: records the status transitions."""

    def __init__(self, name):
        self.name = name
        self.states = []
        self.results = []
        self.done = threading.Event()

    def get_goal(self):
        return GraspObjectGoal(target_index=-1)

    def __eq__(self, other):
        return isinstance(other, FakeHandle) and other.name == self.name

    def __hash__(self):
        return hash(self.name)

    def _end(self, state, result, text=""):
        self.states.append(state)
        self.results.append((result, text))
        self.done.set()

    def set_accepted(self, text=""):
        self.states.append(GoalStatus.ACTIVE)

    def set_rejected(self, result=None, text=""):
        self._end(GoalStatus.REJECTED, result, text)

    def set_canceled(self, result=None, text=""):
        self._end(GoalStatus.PREEMPTED, result, text)

    def set_aborted(self, result=None, text=""):
        self._end(GoalStatus.ABORTED, result, text)

    def set_succeeded(self, result=None, text=""):
        self._end(GoalStatus.SUCCEEDED, result, text)

    def publish_feedback(self, feedback):
        pass


class FakeExecutor:
    def status(self):
        return ControllerStatus("lift", 12, True)


class FakeSequencer:
    """grasp() runs until cancelled (then PREEMPTED) or released (then succeeds)."""

    def __init__(self):
        self.executor = FakeExecutor()
        self.started = threading.Event()
        self.finish = threading.Event()
        self.cancelled = threading.Event()
        self.busy = False
        self.running = ""

    def grasp(self, request, feedback, preempt_requested):
        self.started.set()
        while not (self.finish.is_set() or self.cancelled.is_set()):
            self.finish.wait(0.01)
        if self.cancelled.is_set():
            return GraspResult(False, "cancelled during phase lift: arms stopped where they were", Failure.PREEMPTED)
        return GraspResult(True)

    def cancel(self):
        self.cancelled.set()


def _goals():
    seq = FakeSequencer()
    goals = mc.GraspGoals(seq, lambda goal_cb, cancel_cb: type("S", (), {"start": lambda self: None})())
    return seq, goals


def test_a_second_goal_is_rejected_while_one_runs():
    seq, goals = _goals()
    first, second = FakeHandle("a"), FakeHandle("b")
    goals._on_goal(first)
    assert seq.started.wait(5.0) and first.states == [GoalStatus.ACTIVE]
    goals._on_goal(second)
    assert second.states == [GoalStatus.REJECTED]
    result, text = second.results[0]
    assert result.failure == Failure.BUSY and not result.success
    assert text == result.reason == "goal rejected: a grasp goal is running (phase lift); cancel it first"
    seq.finish.set()
    assert first.done.wait(5.0) and first.states[-1] == GoalStatus.SUCCEEDED
    third = FakeHandle("c")
    seq.started.clear()
    seq.finish.clear()
    goals._on_goal(third)  # the first one ended: accepted
    assert seq.started.wait(5.0) and third.states == [GoalStatus.ACTIVE]
    seq.finish.set()
    assert third.done.wait(5.0)


def test_a_goal_is_rejected_while_a_service_moves_the_arms():
    seq, goals = _goals()
    seq.busy, seq.running = True, "release"
    handle = FakeHandle("a")
    goals._on_goal(handle)
    assert handle.states == [GoalStatus.REJECTED] and handle.results[0][1] == "goal rejected: busy with release"


def test_cancel_preempts_the_running_goal_only():
    seq, goals = _goals()
    handle = FakeHandle("a")
    goals._on_goal(handle)
    assert seq.started.wait(5.0)
    goals._on_cancel(FakeHandle("other"))  # not ours: ignored
    assert not seq.cancelled.is_set()
    goals._on_cancel(handle)
    assert handle.done.wait(5.0) and handle.states[-1] == GoalStatus.PREEMPTED
    result, text = handle.results[-1]
    assert result.failure == Failure.PREEMPTED and text.startswith("cancelled during phase lift")


def test_perception_parameters_as_controllers_launch_loads_them():
    """~perception is perception.yaml as the perception nodes get it (laid over the shipped file):
    the controllers plan with its camera calibration's joint offsets; a typo there is refused."""
    shipped = mc.MainControllerParams.from_params(shipped_config("grasp.yaml"), SOURCE).perception
    assert shipped.mode == shipped_config("perception.yaml")["mode"] and shipped.camera_calibration_file == ""
    given = dict(shipped_config("grasp.yaml"), perception=dict(shipped_config("perception.yaml"), mode="paper",
                                                               camera_calibration_file="/tmp/cal.yaml"))
    p = mc.MainControllerParams.from_params(given, SOURCE).perception
    assert p.mode == "paper" and p.camera_calibration_file == "/tmp/cal.yaml"
    with pytest.raises(ConfigError, match="camera_calibraton_file") as err:
        mc.MainControllerParams.from_params({"perception": {"camera_calibraton_file": ""}}, SOURCE)
    assert err.value.source == f"{SOURCE} (perception)"


def test_main_exits_2_on_an_unreadable_camera_calibration_before_touching_the_robot(tmp_path, caplog):
    missing = str(tmp_path / "missing.yaml")
    started = []
    with caplog.at_level(logging.CRITICAL):
        code = mc.main(params={"perception": {"mode": "improved", "camera_calibration_file": missing}}, source=SOURCE,
                       init_node=started.append, spin=lambda: pytest.fail("must not spin"))
    assert code == nodes.EXIT_CONFIG_ERROR == 2 and started == ["main_controller"]
    assert missing in caplog.text
