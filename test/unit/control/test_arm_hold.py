"""ArmHold: a stopped arm is held where it stands, its rest error (the servo's sag) included.

Checked against the simulated true arm (ArmSim with the ``baxter`` profile's joint dynamics and
steady-state error at the pose): commanded its measured angles, the arm sags once more by that
error; commanded measured + the rest error noted at the phase's start, it stays, as long as the
command is kept (the robot drops it after its 0.2 s timeout and holds the measured angles: the
limb re-sends it, dualgrasp.robot.command_keeper)."""
import logging

import numpy as np
import pytest

from control_fakes import Q0_LEFT, Q0_RIGHT, FakeClock, FakeGripper, FakeLimb, FakeRecorder
from dualgrasp.control import dual_arm
from dualgrasp.control.dual_arm import AuxMotionServer, ArmHold, MotionRequest, PhaseExecutor, RestError, rest_error
from dualgrasp.control.plan import Phase
from dualgrasp.control.settings import ControllerSettings
from dualgrasp.errors import Aborted
from dualgrasp.robot.command_keeper import CommandKeeper
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.sim import mock_robot as mr
from dualgrasp.sim.errors import TrueRobot, load_profile

SETTINGS = ControllerSettings.from_dict({})
BOUND = SETTINGS.rest_offset_max  # 0.0105 rad in config/grasp.yaml
STILL = SETTINGS.release_still_speed  # 0.01 rad/s
LOG = logging.getLogger("test")
DT = 0.01


class SimLimb:
    """The control layer's limb over a simulated true arm (fresh joint states, commands at ``t``),
    keeping its last command as dualgrasp.robot.client.Limb does (``keep``)."""

    def __init__(self, arm: mr.ArmSim, keep: bool = True):
        self.arm, self.side, self.t = arm, arm.side, 0.0
        self.keeper = CommandKeeper() if keep else None

    def joint_positions(self):
        return self.arm.q

    def joint_velocities(self):
        return dict(zip(self.arm.names, self.arm.velocity.tolist()))

    def joint_state_age(self):
        return 0.0

    def joint_state_measured_age(self):
        return 0.0

    def command_positions(self, q):
        assert self.arm.command(self.arm.names, q, mr.POSITION_MODE, self.t)
        if self.keeper is not None:
            self.keeper.sent(q, False, self.t)

    def run(self, duration: float, command=None):
        """Step the arm for ``duration`` [s] at 100 Hz, re-sending ``command`` each step if given
        (a trajectory holding its last point), else the kept command when it is due."""
        for _ in range(int(round(duration / DT))):
            self.t = round(self.t + DT, 9)
            if command is not None:
                self.command_positions(command)
            elif self.keeper is not None and self.keeper.due(self.t) is not None:
                self.command_positions(self.keeper.command.positions)
            self.arm.step(self.t)


def _true_arm(side: str, q_command, keep: bool = True):
    """The ``baxter`` profile's true arm (seed 0), resting under ``q_command`` with the sag of
    that pose while gripping the bar; returns (limb, truth)."""
    model = load_urdf()
    truth = TrueRobot(model, load_profile("baxter", seed=0))
    lower, upper, velocity = model.joint_limits(side)
    arm = mr.ArmSim(side, lower, upper, velocity, q0=q_command, speed_ratio=0.3, command_timeout=0.2,
                    dynamics=truth.joint_dynamics())
    arm.set_steady_state_error(truth.steady_state_error(side, q_command, gripping=True))
    limb = SimLimb(arm, keep)
    arm.step(0.0)
    limb.run(3.0, command=q_command)  # the phase's last point, streamed until the arm rests
    return limb, truth


@pytest.mark.parametrize("side, q", [("left", Q0_LEFT), ("right", Q0_RIGHT)])
def test_a_hold_with_the_rest_error_leaves_the_true_gripper_where_it_stands(side, q):
    limb, truth = _true_arm(side, q)
    sag = q - limb.joint_positions()
    assert 0.5e-3 < np.max(np.abs(sag)) <= BOUND  # the arm rests its sag off its command
    before = truth.pose(side, limb.joint_positions())[:3, 3]

    hold = ArmHold(limb, BOUND, STILL, LOG)
    assert hold.note(q)
    np.testing.assert_allclose(hold.error, sag)
    hold()
    limb.run(2.0)  # the limb keeps the hold command (the robot would drop it after 0.2 s)
    kept = np.linalg.norm(truth.pose(side, limb.joint_positions())[:3, 3] - before)
    assert kept < 0.02e-3  # [m]

    naive = ArmHold(limb, 0.0, STILL, LOG)  # the measured angles alone, as before
    naive()
    limb.run(2.0)
    dropped = np.linalg.norm(truth.pose(side, limb.joint_positions())[:3, 3] - before)
    assert dropped > 0.5e-3  # the gripper sags once more (1.7 mm at these poses)


@pytest.mark.parametrize("side, q", [("left", Q0_LEFT), ("right", Q0_RIGHT)])
def test_a_hold_not_kept_times_out_and_the_true_arm_sags(side, q):
    """Why the limb keeps its last command: the robot drops a command after 0.2 s and holds the
    measured angles, so even the right hold sags the arm once the command is not re-sent."""
    limb, truth = _true_arm(side, q, keep=False)
    before = truth.pose(side, limb.joint_positions())[:3, 3]
    hold = ArmHold(limb, BOUND, STILL, LOG)
    assert hold.note(q)
    hold()
    limb.run(0.15)  # within the command timeout: held
    assert np.linalg.norm(truth.pose(side, limb.joint_positions())[:3, 3] - before) < 0.02e-3
    limb.run(2.0)   # timed out: the robot holds the measured angles, the joints rest below them
    dropped = np.linalg.norm(truth.pose(side, limb.joint_positions())[:3, 3] - before)
    assert dropped > 0.5e-3


def test_rest_error_is_taken_only_as_a_sag():
    limb = FakeLimb("left", q=Q0_LEFT - 0.002)
    np.testing.assert_allclose(rest_error(limb, Q0_LEFT, BOUND, STILL), np.full(7, 0.002))
    assert rest_error(limb, Q0_LEFT + 0.02, BOUND, STILL) is None  # 1.3 deg off: something holds it
    assert rest_error(limb, Q0_LEFT, 0.0, STILL) is None          # bound 0: never added
    limb.dq[3] = 0.05                                              # still catching up: a lag, not a sag
    assert rest_error(limb, Q0_LEFT, BOUND, STILL) is None


def test_a_rest_error_holds_near_where_it_was_noted_and_survives_a_note_on_the_move():
    limb = FakeLimb("left", q=Q0_LEFT - 0.002)
    rest = RestError(limb, BOUND, STILL)
    assert not np.any(rest.current())                        # nothing noted yet
    assert rest.note(Q0_LEFT)
    limb.dq[1], limb.q = 0.2, limb.q + 0.05                  # moving: this note keeps the one before
    assert not rest.note(Q0_LEFT + 0.052)
    np.testing.assert_allclose(rest.current(), np.full(7, 0.002))
    limb.q = limb.q + 0.2                                    # far from where it was noted: its sag differs
    assert not np.any(rest.current())


def test_a_moving_true_arm_is_held_at_its_measured_angles():
    """Noted while the arm still follows a command (its lag is not a sag): nothing is added."""
    limb, _ = _true_arm("left", Q0_LEFT)
    q_next = Q0_LEFT + np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    while np.max(np.abs(q_next - limb.joint_positions())) > 0.8 * BOUND:
        limb.run(DT, command=q_next)  # on its way, until it is within the bound of its command
    assert np.max(np.abs(limb.arm.velocity)) > 10 * STILL  # still braking onto it
    hold = ArmHold(limb, BOUND, STILL, LOG)
    assert not hold.note(q_next) and not np.any(hold.error)


def _m1(clock, positions, seq=1):
    return MotionRequest(sequence=seq, phase="place", sync_mode="stamp", joint_names=[f"right_{j}" for j in
                         ("s0", "s1", "e0", "e1", "w0", "w1", "w2")], times=[0.0, 0.4],
                         positions=np.array(positions), gripper_command="", start_time=clock.now() + 0.05)


def test_the_auxiliary_holds_its_stopped_arm_with_the_rest_error_of_the_phase_start():
    clock = FakeClock()
    error = np.array([0.0, 0.0016, -0.0002, 0.0007, 0.0, 0.0, 0.0])
    limb = FakeLimb("right", q=Q0_RIGHT - error, clock=clock)  # resting its sag below the last command
    limb.fail_stream = Aborted("right trajectory aborted", start=None)
    server = AuxMotionServer(limb, FakeGripper(), load_urdf().joint_limits("right"), SETTINGS, clock)
    reply = server.handle(_m1(clock, [Q0_RIGHT, Q0_RIGHT + 0.01]))
    assert not reply.success
    np.testing.assert_allclose(limb.commands[-1], Q0_RIGHT)  # measured + error: where it stands
    limb.q = Q0_RIGHT - error  # a true arm stays there (the fake went to the command)
    server.stop()  # a stop before the next phase: the same error
    np.testing.assert_allclose(limb.commands[-1], Q0_RIGHT)


def test_the_main_holds_its_stopped_left_arm_with_the_rest_error_of_the_phase_start():
    clock = FakeClock()
    error = np.array([0.0, 0.0013, 0.0001, 0.0007, 0.0, 0.0, 0.0])
    left = FakeLimb("left", q=Q0_LEFT - error, clock=clock)
    right = FakeLimb("right", clock=clock)
    left.fail_stream = Aborted("left trajectory aborted", start=None)
    executor = PhaseExecutor(left, FakeGripper("left"), right, lambda req: dual_arm.MotionReply(success=True),
                             lambda seq: None, FakeRecorder(), SETTINGS, clock)
    left_q, right_q = np.array([Q0_LEFT, Q0_LEFT + 0.01]), np.array([Q0_RIGHT, Q0_RIGHT])
    phase = Phase("place", np.array([0.0, 0.4]), left_q, right_q, left_q, right_q)
    outcome = executor.run(phase)
    assert not outcome.success
    np.testing.assert_allclose(left.commands[-1], Q0_LEFT)


class RestingLimb(FakeLimb):
    """A loaded fake arm: a streamed trajectory leaves it resting ``sag`` below its last point."""

    def __init__(self, *args, sag=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.sag = np.zeros(7) if sag is None else np.asarray(sag, float)

    def stream_trajectory(self, times, positions, start, pace=None):
        out = super().stream_trajectory(times, positions, start, pace)
        self.q = self.q - self.sag
        return out


SAG = np.array([0.0, 0.0021, 0.0, 0.0013, 0.0, 0.0, 0.0])


def test_a_stop_after_a_phase_uses_the_rest_error_where_the_phase_ended():
    clock = FakeClock()
    left = RestingLimb("left", q=Q0_LEFT, clock=clock, sag=SAG)
    right = FakeLimb("right", clock=clock)
    executor = PhaseExecutor(left, FakeGripper("left"), right, lambda req: dual_arm.MotionReply(success=True),
                             lambda seq: None, FakeRecorder(), SETTINGS, clock)
    end = Q0_LEFT + 0.01
    left_q, right_q = np.array([Q0_LEFT, end]), np.array([Q0_RIGHT, Q0_RIGHT])
    assert executor.run(Phase("lift", np.array([0.0, 0.4]), left_q, right_q, left_q, right_q)).success
    executor.stop()  # e.g. preempted before the next phase
    np.testing.assert_allclose(left.commands[-1], end)  # measured (end - sag) + the error noted at the end


def test_the_executor_reports_both_arms_rest_errors_where_the_phase_ended():
    """The main sees the right arm read-only: its rest error is noted from there, for the release."""
    clock = FakeClock()
    left = FakeLimb("left", q=Q0_LEFT, clock=clock)
    right = FakeLimb("right", q=Q0_RIGHT - 0.5 * SAG, clock=clock)  # resting its unloaded sag at the start
    end = Q0_RIGHT + 0.01

    def aux(req):  # the auxiliary streams the right arm: it ends resting its loaded sag below the end
        right.q = np.asarray(req.positions[-1], float) - SAG
        return dual_arm.MotionReply(success=True)

    executor = PhaseExecutor(left, FakeGripper("left"), right, aux, lambda seq: None, FakeRecorder(), SETTINGS,
                             clock)
    left_q, right_q = np.array([Q0_LEFT, Q0_LEFT]), np.array([Q0_RIGHT, end])
    assert executor.run(Phase("lower", np.array([0.0, 0.4]), left_q, right_q, left_q, right_q)).success
    errors = executor.rest_errors()
    np.testing.assert_allclose(errors["right"], SAG)  # the end's, not the start's 0.5 SAG
    np.testing.assert_allclose(errors["left"], np.zeros(7))
