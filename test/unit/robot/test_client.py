"""dualgrasp.robot.client Gripper, RobotEnable and Limb against a fake robot (no ROS master).

The fake IO plays the robot synchronously: a command published on the gripper's command topic
changes its EndEffectorState at once and echoes the command's sequence, as the real robot does
"when the command is handled"; enable/reset/stop change the AssemblyState like the real one
(reset refused while the e-stop button is pressed, a reset leaves the robot disabled).
"""
import json

import pytest

pytest.importorskip("baxter_core_msgs.msg", reason="workspace not built/sourced: run via `make test`")

from baxter_core_msgs.msg import AssemblyState, EndEffectorCommand, EndEffectorState  # noqa: E402

from dualgrasp.errors import (EstopEngaged, NotEnabled, RobotFault, SoftwareVersionMismatch,  # noqa: E402
                              WaitTimeout)
import numpy as np  # noqa: E402
import rospy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from dualgrasp.robot import client  # noqa: E402
from dualgrasp.robot.client import Gripper, Limb, RobotEnable  # noqa: E402
from dualgrasp.robot.end_effector import GripperParameters, load_gripper_config  # noqa: E402
from dualgrasp.robot.spec import (ENABLE_TOPIC, GRIPPER_DEAD_ZONE_PCT, RESET_TOPIC, ROBOT_STATE_TOPIC,  # noqa: E402
                                  SOFTWARE_VERSION_PARAM, STOP_TOPIC, gripper_namespace)

T, F = EndEffectorState.STATE_TRUE, EndEffectorState.STATE_FALSE


class FakePublisher:
    def __init__(self, io, name):
        self.io, self.name, self.resolved_name = io, name, "/" + name

    def publish(self, msg):
        self.io.sent.append((self.name, msg))
        self.io.robot.on_message(self.name, msg)

    def get_num_connections(self):
        return 1


class FakeIO:
    """RosIO stand-in: routes publishes to ``robot`` and lets it call the subscribers back."""

    def __init__(self, robot, params=None):
        self.robot, self.params, self.sent, self.callbacks = robot, dict(params or {}), [], {}
        robot.io = self

    def publisher(self, name, msg_type, **kwargs):
        return FakePublisher(self, name)

    def subscriber(self, name, msg_type, callback, **kwargs):
        self.callbacks.setdefault(name, []).append(callback)
        self.robot.on_subscribe(name)
        return object()

    def get_param(self, name, default=None):
        return self.params.get(name, default)

    def deliver(self, name, msg):
        for cb in self.callbacks.get(name, []):
            cb(msg)

    def commands(self, topic):
        return [m for n, m in self.sent if n == topic]


class FakeGripperRobot:
    """One electric gripper. ``reset_clears``: a reset clears the error; ``echo``: handled
    commands come back in command_sequence; ``calibrate_error``: calibration ends in an error."""

    def __init__(self, side="left", calibrated=False, error=False, reset_clears=True, echo=True,
                 calibrate_error=False):
        self.ns = gripper_namespace(side)
        self.state = EndEffectorState(id=65538, calibrated=T if calibrated else F, ready=T if calibrated else F,
                                      moving=F, error=T if error else F, position=100.0 if calibrated else 0.0)
        self.reset_clears, self.echo, self.calibrate_error = reset_clears, echo, calibrate_error
        self.handled = []
        self.configured = None

    def on_subscribe(self, name):
        if name == self.ns + "state":
            self.io.deliver(name, self.state)

    def on_message(self, name, cmd):
        assert name == self.ns + "command"
        st = self.state
        self.handled.append(cmd.command)
        if cmd.command == EndEffectorCommand.CMD_RESET and self.reset_clears:
            st.error = F
        elif cmd.command == EndEffectorCommand.CMD_CLEAR_CALIBRATION:
            st.calibrated, st.ready = F, F
        elif cmd.command == EndEffectorCommand.CMD_CALIBRATE:
            if self.calibrate_error:
                st.error = T
            else:
                st.calibrated, st.ready, st.position = T, T, 100.0
        elif cmd.command == EndEffectorCommand.CMD_CONFIGURE:
            self.configured = json.loads(cmd.args)
        elif cmd.command == EndEffectorCommand.CMD_GO:
            st.position = float(json.loads(cmd.args)["position"])
        if self.echo:
            st.command_sequence, st.command_sender = cmd.sequence, cmd.sender
        self.io.deliver(self.ns + "state", st)


def _gripper(**kwargs):
    robot = FakeGripperRobot(**kwargs)
    io = FakeIO(robot)
    return Gripper("left", timeout=1.0, io=io), robot, io


# ------------------------------------------------------------------------------ Gripper
def test_calibrate_then_configure_from_config():
    gripper, robot, _ = _gripper()
    params = load_gripper_config().configure
    gripper.calibrate(timeout=1.0, parameters=params)
    assert robot.handled == ["calibrate", "configure"]
    assert robot.configured == {"velocity": 50.0, "moving_force": 40.0, "holding_force": 30.0, "dead_zone": 5.0}
    assert gripper.calibrated() and gripper.parameters() == params


def test_calibrate_resets_an_error_first():
    gripper, robot, _ = _gripper(error=True)
    gripper.calibrate(timeout=1.0)
    assert robot.handled == ["reset", "calibrate"]
    assert not gripper.error() and gripper.calibrated()


def test_calibrated_gripper_is_kept_unless_clear_is_asked():
    gripper, robot, _ = _gripper(calibrated=True)
    gripper.calibrate(timeout=1.0, parameters=load_gripper_config().configure)
    assert robot.handled == ["configure"]
    gripper.calibrate(timeout=1.0, clear=True)
    assert robot.handled == ["configure", "clear_calibration", "calibrate"]
    assert gripper.calibrated()


def test_error_that_does_not_reset_is_a_robot_fault():
    gripper, robot, _ = _gripper(error=True, reset_clears=False)
    with pytest.raises(RobotFault, match="reset refused"):
        gripper.calibrate(timeout=1.0, reset_timeout=0.2)
    assert "calibrate" not in robot.handled


def test_error_during_calibration_is_a_robot_fault():
    gripper, _, _ = _gripper(calibrate_error=True)
    with pytest.raises(RobotFault, match="while calibrating"):
        gripper.calibrate(timeout=1.0)


def test_configure_sends_json_args_and_sets_the_local_dead_zone():
    gripper, robot, io = _gripper(calibrated=True)
    assert gripper.dead_zone() == GRIPPER_DEAD_ZONE_PCT
    params = GripperParameters(velocity=80, moving_force=20, holding_force=55, dead_zone=2)
    assert gripper.configure(params) is True
    (cmd,) = io.commands(robot.ns + "command")
    assert cmd.command == "configure" and cmd.id == 65538
    assert json.loads(cmd.args) == {"velocity": 80.0, "moving_force": 20.0, "holding_force": 55.0, "dead_zone": 2.0}
    assert gripper.dead_zone() == 2.0
    # The motion wait now uses the configured dead zone: 3 % off is not done with 2 %.
    robot.state.position = 47.0
    robot.state.command_sequence = gripper._sequence
    with pytest.raises(WaitTimeout):
        gripper.wait_for_motion(50.0, timeout=0.1)
    robot.state.position = 48.5
    gripper.wait_for_motion(50.0, timeout=0.5)


def test_configure_without_echo_returns_false():
    gripper, _, _ = _gripper(calibrated=True, echo=False)
    assert gripper.configure(load_gripper_config().configure, timeout=0.1) is False


def test_configure_refuses_a_plain_dict():
    gripper, _, _ = _gripper(calibrated=True)
    with pytest.raises(ValueError):
        gripper.configure({"velocity": 50})


# ------------------------------------------------------------------------------ RobotEnable
class FakeEnableRobot:
    """AssemblyState as the real robot changes it (sdk_facts.md section 2)."""

    def __init__(self, enabled=False, stopped=False, button=0, source=0, error=False, refuse_enable=False):
        self.state = AssemblyState(enabled=enabled, stopped=stopped, error=error, estop_button=button,
                                   estop_source=source, ready=enabled)
        self.refuse_enable = refuse_enable

    def on_subscribe(self, name):
        if name == ROBOT_STATE_TOPIC:
            self.io.deliver(name, self.state)

    def on_message(self, name, msg):
        st = self.state
        if name == ENABLE_TOPIC:
            if msg.data and not st.stopped and not self.refuse_enable:
                st.enabled = st.ready = True
            elif not msg.data:
                st.enabled = st.ready = False
        elif name == RESET_TOPIC and st.estop_button != AssemblyState.ESTOP_BUTTON_PRESSED:
            st.stopped = st.enabled = st.ready = st.error = False
            st.estop_button = st.estop_source = 0
        elif name == STOP_TOPIC:
            st.stopped, st.enabled, st.ready = True, False, False
            st.estop_button, st.estop_source = AssemblyState.ESTOP_BUTTON_UNKNOWN, AssemblyState.ESTOP_SOURCE_UNKNOWN
        self.io.deliver(ROBOT_STATE_TOPIC, st)


def _enable(params=None, **kwargs):
    robot = FakeEnableRobot(**kwargs)
    io = FakeIO(robot, params)
    return RobotEnable(timeout=1.0, io=io), robot, io


def test_enable_a_disabled_robot():
    enable, _, io = _enable()
    enable.enable(timeout=1.0)
    assert enable.is_enabled()
    assert io.commands(RESET_TOPIC) == []


def test_enable_after_a_software_stop_resets_first():
    enable, _, io = _enable(enabled=True)
    enable.stop(timeout=1.0)
    assert enable.status().estop_button == AssemblyState.ESTOP_BUTTON_UNKNOWN
    enable.enable(timeout=1.0)
    assert enable.is_enabled() and io.commands(RESET_TOPIC)


def test_enable_after_the_button_was_released_resets_first():
    enable, _, _ = _enable(stopped=True, button=AssemblyState.ESTOP_BUTTON_RELEASED, source=1)
    enable.enable(timeout=1.0)
    assert enable.is_enabled()


def test_pressed_button_refuses_at_once_with_a_clear_error():
    enable, _, io = _enable(stopped=True, button=AssemblyState.ESTOP_BUTTON_PRESSED, source=1)
    with pytest.raises(EstopEngaged, match="release the e-stop button"):
        enable.enable(timeout=5.0)
    with pytest.raises(EstopEngaged):
        enable.reset(timeout=5.0)
    assert io.commands(RESET_TOPIC) == [] and io.commands(ENABLE_TOPIC) == []
    assert isinstance(EstopEngaged("x"), NotEnabled)


def test_refused_enable_says_what_the_state_is():
    enable, _, _ = _enable(refuse_enable=True)
    with pytest.raises(NotEnabled, match="disabled.*tuck"):
        enable.enable(timeout=0.3)


def test_software_version_from_the_parameter():
    enable, _, _ = _enable(params={SOFTWARE_VERSION_PARAM: "1.2.0.57"})
    assert enable.software_version() == "1.2.0.57"
    assert str(enable.check_software_version()) == "1.2.0"
    old, _, _ = _enable(params={SOFTWARE_VERSION_PARAM: "1.1.1"})
    with pytest.raises(SoftwareVersionMismatch):
        old.check_software_version()
    missing, _, _ = _enable()
    assert missing.software_version() is None
    with pytest.raises(SoftwareVersionMismatch, match="not set"):
        missing.check_software_version()


# ----------------------------------------------------------------------------------------- Limb
class FakeArm:
    """The left arm behind rospy.Publisher / rospy.Subscriber stand-ins: its joint states come
    back at once; it reaches the commanded angles after ``moves_after`` commands. ``events``
    records each command published and each sleep of the waits, in order."""

    def __init__(self, moves_after=3):
        self.q = np.zeros(7)
        self.moves_after, self.events, self.callbacks = moves_after, [], {}

    def publisher(self, name, msg_type, **kwargs):
        arm = self

        class Pub:
            resolved_name = "/" + name.lstrip("/")

            def publish(self, msg):
                if name.endswith("joint_command"):
                    arm.events.append("command")
                    if arm.events.count("command") >= arm.moves_after:
                        arm.q = np.array(msg.command)
                        arm.state()

            def get_num_connections(self):
                return 1
        return Pub()

    def subscriber(self, name, msg_type, callback, *args, **kwargs):
        self.callbacks[name] = callback
        if msg_type is JointState:
            self.state()
        return object()

    def state(self):
        names = client.arm_joint_names("left")
        msg = JointState(name=names, position=self.q.tolist(), velocity=[0.0] * 7)
        for name, cb in self.callbacks.items():
            if name.endswith("joint_states"):
                cb(msg)


def test_move_to_positions_never_sends_two_commands_back_to_back(monkeypatch):
    # the command publisher keeps only the latest message (queue_size 1): of two commands published
    # back to back the first may be dropped unsent, and on the simulated workcell's lockstep clock a
    # counted command that never arrives holds the clock for 10 s (calibrate_hand_camera's moves)
    arm = FakeArm()
    monkeypatch.setattr(rospy, "Publisher", arm.publisher)
    monkeypatch.setattr(rospy, "Subscriber", arm.subscriber)
    monkeypatch.setitem(client._ON_ROBOT_CLOCK, "sleep", lambda s: arm.events.append("sleep"))
    limb = Limb("left")
    target = np.full(7, 0.1)
    np.testing.assert_allclose(limb.move_to_positions(target), target)
    assert arm.events[0] == "command" and arm.events.count("command") == 3, arm.events
    assert all(not (a == b == "command") for a, b in zip(arm.events, arm.events[1:])), arm.events


def test_an_abort_forgets_a_streams_point_but_keeps_a_hold(monkeypatch):
    """A stop's hold must stay kept when a second stop aborts again (the fault campaign: a resumed
    controller's second abort dropped the first one's hold; the arm sagged 0.2 s later)."""
    arm = FakeArm()
    monkeypatch.setattr(rospy, "Publisher", arm.publisher)
    monkeypatch.setattr(rospy, "Subscriber", arm.subscriber)
    monkeypatch.setattr(client, "Periodic", lambda *a, **k: object())  # no timer thread here
    limb = Limb("left")
    hold = np.full(7, 0.2)
    limb.command_positions(hold)
    limb.abort()
    np.testing.assert_allclose(limb.kept_command(), hold)
    limb._abort.clear()                                            # as stream_trajectory starts
    assert limb._command(np.full(7, 0.3), False, abortable=True)  # a stream's point
    np.testing.assert_allclose(limb.kept_command(), np.full(7, 0.3))
    limb.abort()
    assert limb.kept_command() is None
    assert not limb._command(np.full(7, 0.4), False, abortable=True)  # after abort(): never sent
    assert arm.events.count("command") == 2
    limb.command_positions(hold)
    limb.stop_keeping()
    assert limb.kept_command() is None


class FakeLockstep:
    """The lockstep client of a process on the simulated workcell's clock: records counts and the
    actor's acks into ``arm.events``; each ack's wait moves the fake ROS time one tick on."""

    enabled = True

    def __init__(self, arm):
        self.arm, self.now = arm, 1000.0
        self.counts = []

    def produced(self, topic, publisher=None, defer=False):
        self.counts.append(defer)

    def actor(self, name, wake=None, paired=False):
        lock = self

        class Actor:
            active = True

            def wait_until(self, t, should_stop=None, produce=None):
                lock.arm.events.append("tick")
                lock.now = t
                return t

            def __enter__(self):
                lock.arm.events.append(f"join {name}")
                return self

            def __exit__(self, *exc):
                lock.arm.events.append("leave")
                return False
        return Actor()


def test_move_to_positions_on_the_lockstep_clock_is_an_actor_one_command_per_tick(monkeypatch):
    arm = FakeArm()
    clock = FakeLockstep(arm)
    monkeypatch.setattr(rospy, "Publisher", arm.publisher)
    monkeypatch.setattr(rospy, "Subscriber", arm.subscriber)
    monkeypatch.setattr(rospy, "get_time", lambda: clock.now)
    monkeypatch.setattr(client, "clock_s", lambda: clock.now)
    monkeypatch.setattr(client, "lockstep", lambda: clock)
    limb = Limb("left")
    target = np.full(7, -0.2)
    np.testing.assert_allclose(limb.move_to_positions(target), target)
    # joined, then each command acked with the wait for the next tick (10 ms on), the count carried by that ack
    assert arm.events == ["join left_move"] + ["command", "tick"] * 3 + ["leave"], arm.events
    assert clock.counts == [True, True, True] and clock.now == pytest.approx(1000.03)
