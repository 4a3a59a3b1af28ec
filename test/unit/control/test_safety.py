"""Unit tests for dualgrasp.control.safety without ROS: the relative-pose and slip watch on the
URDF's kinematics, the peer heartbeat watch on a fake clock, the robot-state classification, and
how fast a StaleWatchdog running the hold check stops a phase (wall clock, in watch cycles).

Ground truth: gripper displacements made by IK to shifted tip poses (IK tolerance 1e-4 m) along
the line between the grippers (a distance change) or across it (shear), a wrist rotation of
exactly a known angle about the last joint (whose axis passes through the gripper tip, so the tip
does not move). The start poses' grippers are 0.70 m apart (mostly along base y)."""
import math
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from control_fakes import Q0_LEFT, Q0_RIGHT, FakeClock, FakeLimb
from dualgrasp.control.dual_arm import StaleWatchdog
from dualgrasp.control.outcomes import Failure
from dualgrasp.control.safety import (HoldTolerances, HoldWatch, PeerWatch, distance_change, pose_deviation,
                                      relative_pose, robot_state_fault)
from dualgrasp.control.settings import ControllerSettings
from dualgrasp.robot.kinematics import load_urdf

SETTINGS = ControllerSettings.from_dict({})
TOL = HoldTolerances.from_settings(SETTINGS)  # the shipped 2 mm / 1 deg / 3 %
IK_TOL_M = 2e-4


@pytest.fixture(scope="module")
def model():
    return load_urdf()


class Arms:
    """Both arms' 'measured' angles, as the watch reads them."""

    def __init__(self, q_left=Q0_LEFT, q_right=Q0_RIGHT):
        self.q_left, self.q_right = np.array(q_left, float), np.array(q_right, float)

    def __call__(self):
        return self.q_left.copy(), self.q_right.copy()


class Grip:
    def __init__(self, position=38.0, gripping=True):
        self.p, self.g = position, gripping

    def position(self):
        return self.p

    def gripping(self):
        return self.g


def shifted(model, side, q, offset):
    """Joint angles moving ``side``'s gripper tip by ``offset`` (3,) [m] in base, same rotation."""
    T = model.fk(side, q)
    T[:3, 3] += offset
    res = model.ik(side, T, q)
    assert res.success, res.message
    return res.q


def test_relative_pose_and_deviation():
    T_l = np.eye(4)
    T_l[:3, 3] = [0.7, 0.15, 0.0]
    T_r = np.eye(4)
    T_r[:3, 3] = [0.7, -0.15, 0.0]
    T = relative_pose(T_l, T_r)
    np.testing.assert_allclose(T[:3, 3], [0.0, -0.30, 0.0], atol=1e-12)
    moved = T.copy()
    moved[:3, 3] += [0.0, 0.003, 0.004]  # 5 mm: 3 mm closer, 4 mm across
    c, s = math.cos(0.02), math.sin(0.02)
    moved[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ moved[:3, :3]
    d, a = pose_deviation(T, moved)
    assert d == pytest.approx(0.005, abs=1e-12) and a == pytest.approx(0.02, abs=1e-12)
    assert distance_change(T, moved) == pytest.approx(math.hypot(0.297, 0.004) - 0.30, abs=1e-12)


def test_displacement_allowed_scales_with_the_grip():
    assert TOL.displacement(0.30) == pytest.approx(0.30 * math.radians(1.0))  # 5.2 mm: a 1 deg tilt
    assert TOL.displacement(0.05) == TOL.distance  # at least the distance tolerance
    assert HoldTolerances(0.002, 0.0, 3.0).displacement(0.3) == 0.0  # rotation off: off


@pytest.mark.parametrize("offset_mm, trips", [(1.5, False), (2.5, True)])
def test_hold_watch_distance(model, offset_mm, trips):
    arms = Arms()
    watch = HoldWatch(model.fk, arms, TOL)
    assert watch.check() is None and not watch.active  # no reference: nothing watched
    watch.capture()
    assert watch.check() is None
    arms.q_right = shifted(model, "right", arms.q_right, [0.0, offset_mm / 1000.0, 0.0])  # towards the left
    change, moved, angle = watch.deviation()
    assert moved == pytest.approx(offset_mm / 1000.0, abs=IK_TOL_M) and angle < 1e-3
    assert change == pytest.approx(-offset_mm / 1000.0, abs=IK_TOL_M + 2e-4)  # mostly along the grip line
    fault = watch.check()
    assert (fault is not None) == trips
    if trips:
        assert fault.kind == Failure.HOLD_BREACH
        assert fault.message.startswith("the gripper distance shrank 2.5 mm while holding (tolerance 2.0 mm)")


@pytest.mark.parametrize("offset_mm, trips", [(10.0, False), (14.0, True)])
def test_hold_watch_shear(model, offset_mm, trips):
    """The left gripper lower than the right (a lagging vertical move): the distance hardly
    changes, the relative displacement does; allowed: grip distance x rotation tolerance
    (0.70 m x 1 deg = 12.2 mm at the start poses)."""
    arms = Arms()
    watch = HoldWatch(model.fk, arms, TOL)
    watch.capture()
    grip = float(np.linalg.norm(watch.reference.T_left_right[:3, 3]))
    assert grip == pytest.approx(0.70, abs=0.01)
    arms.q_left = shifted(model, "left", arms.q_left, [0.0, 0.0, -offset_mm / 1000.0])
    change, moved, _ = watch.deviation()
    assert moved == pytest.approx(offset_mm / 1000.0, abs=IK_TOL_M)
    assert abs(change) < 2e-4 < TOL.distance  # second order: sqrt(0.70^2 + 0.014^2) - 0.70 = 0.14 mm
    fault = watch.check()
    assert (fault is not None) == trips
    if trips:
        assert fault.kind == Failure.HOLD_BREACH and "the object would tilt in the grips" in fault.message
        assert f"(tolerance {1000 * TOL.displacement(grip):.1f} mm" in fault.message


def test_hold_watch_rotation(model):
    arms = Arms()
    watch = HoldWatch(model.fk, arms, TOL)
    watch.capture()
    arms.q_right[6] += math.radians(0.8)  # w2: a rotation about the axis through the tip
    assert watch.deviation()[1] < 1e-6 and watch.deviation()[2] == pytest.approx(math.radians(0.8), abs=1e-9)
    assert watch.check() is None
    arms.q_right[6] += math.radians(0.4)
    fault = watch.check()
    assert fault.kind == Failure.HOLD_BREACH and "rotated 1.20 deg" in fault.message


def test_hold_watch_reference_from_elsewhere_and_clear(model):
    arms = Arms()
    watch = HoldWatch(model.fk, arms, TOL)
    T = watch.measure()
    T[:3, 3] *= 1.0 + 0.003 / np.linalg.norm(T[:3, 3])  # M1's reference: the grippers 3 mm further apart
    watch.set_reference(T)
    assert watch.check().kind == Failure.HOLD_BREACH
    watch.clear()
    assert watch.check() is None


def test_slip(model):
    grips = {"left": Grip(38.0), "right": Grip(40.0)}
    watch = HoldWatch(model.fk, Arms(), TOL, grips)
    watch.capture()
    grips["right"].p = 37.5  # 2.5 % closer: within 3 %
    assert watch.check() is None
    grips["right"].p = 36.5
    fault = watch.check()
    assert fault.kind == Failure.SLIP and "right gripper's fingers moved -3.5 %" in fault.message
    grips["right"].p = 40.0
    grips["left"].g = False
    fault = watch.check()
    assert fault.kind == Failure.SLIP and fault.message.startswith("the left gripper lost its grip")


def test_slip_not_watched_for_a_gripper_that_did_not_grip(model):
    """A release after a slip: the slipped gripper is not watched again (it could never pass)."""
    grips = {"left": Grip(38.0, gripping=False), "right": Grip(40.0)}
    watch = HoldWatch(model.fk, Arms(), TOL, grips)
    watch.capture()
    grips["left"].p = 0.0
    assert watch.check() is None


def test_zero_tolerances_disable(model):
    arms = Arms()
    watch = HoldWatch(model.fk, arms, HoldTolerances(0.0, 0.0, 0.0), {"left": Grip()})
    watch.capture()
    arms.q_right = arms.q_right + 0.1
    assert watch.check() is None
    with pytest.raises(ValueError):
        HoldTolerances(-1.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        HoldWatch(model.fk, arms, TOL, {"middle": Grip()})


def test_peer_watch():
    clock = FakeClock()
    peer = PeerWatch("auxiliary controller", 0.25, clock)
    fault = peer.check()
    assert fault.kind == Failure.PEER_SILENT and "never heard" in fault.message
    peer.beat()
    clock.advance(0.25)
    assert peer.check() is None and peer.silent_for() == pytest.approx(0.25)
    clock.advance(0.05)
    fault = peer.check()
    assert fault.kind == Failure.PEER_SILENT
    assert fault.message == "the auxiliary controller is silent (no heartbeat for 0.30 s, limit 0.25 s): arm stopped"
    assert PeerWatch("x", 0.0, clock).check() is None  # 0: not watched


def _state(enabled=True, stopped=False, button=0, source=0, error=False):
    return SimpleNamespace(enabled=enabled, stopped=stopped, estop_button=button, estop_source=source, error=error)


def test_robot_state_fault():
    assert robot_state_fault(None) is None
    assert robot_state_fault(_state()) is None
    assert robot_state_fault(_state(error=True)) is None  # non-fatal error while enabled
    fault = robot_state_fault(_state(enabled=False, stopped=True, button=1, source=1))
    assert fault.kind == Failure.ESTOP
    assert fault.message.startswith("the robot is e-stopped (button pressed, source user (red button))")
    assert "button released, not reset" in robot_state_fault(_state(False, True, 3, 1)).message
    assert "unknown (software stop)" in robot_state_fault(_state(False, True, 2, 4)).message
    assert robot_state_fault(_state(enabled=False)).kind == Failure.DISABLED


def test_watchdog_stops_within_two_cycles_of_a_breach(model):
    """Wall-clock latency of the watch itself: from the breach (the measured relative pose beyond
    the tolerance) to on_stale. The watch runs every 1/watch_rate s, so the bound is one cycle
    plus scheduling; asserted at 3 cycles + 20 ms for a loaded CI machine."""
    arms = Arms()
    watch = HoldWatch(model.fk, arms, TOL)
    watch.capture()
    limb = FakeLimb(clock=FakeClock())
    fired = threading.Event()
    latencies = []
    for _ in range(5):
        fired.clear()
        arms.q_right = np.array(Q0_RIGHT)
        with StaleWatchdog([limb], 1.0, lambda m: fired.set(), clock=limb.clock, rate=SETTINGS.watch_rate,
                           checks=[watch.check]) as wd:
            time.sleep(0.05)
            assert not fired.is_set()
            breached = shifted(model, "right", Q0_RIGHT, [0.0, 0.003, 0.0])
            t0 = time.monotonic()
            arms.q_right = breached
            assert fired.wait(2.0)
            latencies.append(time.monotonic() - t0)
        assert wd.fault.kind == Failure.HOLD_BREACH
    period = 1.0 / SETTINGS.watch_rate
    assert np.median(latencies) < 3 * period + 0.02, latencies


def test_a_new_sample_wakes_the_watch_at_once(model):
    """With ``wake`` (set by the joint-state reader on every sample) the checks run as a sample
    arrives, not up to a period later: here the period is 0.5 s and the breach is seen in < 0.1 s."""
    arms = Arms()
    watch = HoldWatch(model.fk, arms, TOL)
    watch.capture()
    limb = FakeLimb(clock=FakeClock())
    wake, fired = threading.Event(), threading.Event()
    with StaleWatchdog([limb], 10.0, lambda m: fired.set(), clock=limb.clock, rate=2.0, checks=[watch.check],
                       wake=wake):
        time.sleep(0.6)  # one slow periodic check has passed
        arms.q_right = shifted(model, "right", Q0_RIGHT, [0.0, 0.003, 0.0])
        t0 = time.monotonic()
        wake.set()
        assert fired.wait(2.0)
        assert time.monotonic() - t0 < 0.1


# ------------------------------------------------------------------ an arm that does not move (MotionWatch)
def _ramp(rate=0.2, duration=1.0, joint=0, q0=Q0_RIGHT):
    """A plan moving one joint at ``rate`` rad/s from ``q0``: (times (N,), positions (N, 7))."""
    times = np.linspace(0.0, duration, 21)
    positions = np.repeat(np.asarray(q0, float)[None], len(times), axis=0)
    positions[:, joint] += rate * times
    return times, positions


def _motion_watch(limb, times, positions, start, distance=0.02, lag=0.3):
    from dualgrasp.control.safety import MotionWatch
    return MotionWatch(limb, times, positions, start, limb.clock, distance, lag)


def test_motion_watch_finds_an_arm_that_ignores_its_commands_before_the_tracking_tolerance():
    clock = FakeClock()
    limb = FakeLimb(clock=clock, age=0.01)  # stands still at Q0_RIGHT
    times, positions = _ramp(rate=0.2)       # the plan has moved it 0.02 rad at 0.10 s
    start = clock.now()
    watch = _motion_watch(limb, times, positions, start)
    tracking = StaleWatchdog([limb], 1.0, lambda m: None, clock=clock, track=(limb, times, positions, start, 0.15))
    clock.advance(0.40)  # 0.10 s + lag 0.30 s + joint-state age 0.01 s = 0.41 s
    assert watch() is None
    clock.advance(0.02)
    fault = watch()
    assert fault.kind == Failure.TRACKING and fault.message.startswith("the right arm does not move")
    assert "it ignores its commands or is blocked" in fault.message
    assert tracking.check() is None  # 0.084 rad behind: the 0.15 rad tolerance is reached only at 0.75 s
    assert watch.planned(0.10) == pytest.approx(0.02, abs=1e-12)


def test_motion_watch_allows_for_the_joint_state_age():
    clock = FakeClock()
    limb = FakeLimb(clock=clock, age=0.2)   # the newest sample is 0.2 s old
    times, positions = _ramp(rate=0.2)
    watch = _motion_watch(limb, times, positions, clock.now())
    clock.advance(0.59)                     # 0.10 + 0.30 + 0.20 = 0.60 s
    assert watch() is None
    clock.advance(0.02)
    assert watch().kind == Failure.TRACKING


@pytest.mark.parametrize("late_s", [0.0, 0.1, 0.25])
def test_motion_watch_lets_a_lagging_arm_go_on(late_s):
    """An arm that follows its plan ``late_s`` late (a streaming stall, servo lag), standing
    0.025 rad off the plan's first point (within start_position_tolerance): never a fault."""
    clock = FakeClock()
    times, positions = _ramp(rate=0.2)
    offset = np.full(7, 0.025)
    limb = FakeLimb(clock=clock, q=positions[0] + offset, age=0.01)
    start = clock.now()
    watch = _motion_watch(limb, times, positions, start)
    for t in np.arange(0.0, 1.6, 0.01):
        clock.sleep_until(start + t)
        tau = min(max(t - late_s, 0.0), 1.0)
        limb.q = positions[0] + offset + np.array([np.interp(tau, times, positions[:, j]) - positions[0, j]
                                                   for j in range(7)])
        assert watch() is None, t


def test_motion_watch_ignores_small_plans_and_can_be_off():
    clock = FakeClock()
    limb = FakeLimb(clock=clock)
    small = _ramp(rate=0.015)              # 0.015 rad in all: below the 0.02 rad distance
    big = _ramp(rate=0.5)
    watches = [_motion_watch(limb, *small, clock.now()), _motion_watch(limb, *big, clock.now(), distance=0.0)]
    clock.advance(5.0)
    assert [w() for w in watches] == [None, None]


def test_motion_watch_uses_the_largest_planned_motion_so_far():
    """An out-and-back plan (0.05 rad out in 0.5 s, back at 1.0 s): an arm that stood still is
    found also after the plan came back (the running maximum)."""
    clock = FakeClock()
    limb = FakeLimb(clock=clock, age=0.0)
    times = np.array([0.0, 0.5, 1.0])
    positions = np.repeat(Q0_RIGHT[None], 3, axis=0)
    positions[1, 2] += 0.05
    watch = _motion_watch(limb, times, positions, clock.now())
    assert watch.planned(0.9) == pytest.approx(0.05) and watch.planned(2.0) == pytest.approx(0.05)
    assert watch.planned(0.25) == pytest.approx(0.025)
    clock.advance(1.5)
    assert watch().kind == Failure.TRACKING


def test_motion_watch_lets_an_arm_that_moved_then_stopped_to_the_tracking_check():
    clock = FakeClock()
    times, positions = _ramp(rate=0.2)
    limb = FakeLimb(clock=clock, age=0.0)
    watch = _motion_watch(limb, times, positions, clock.now())
    limb.q = positions[0] + np.array([0.011, 0, 0, 0, 0, 0, 0])  # moved 0.011 rad, then blocked
    assert watch() is None
    limb.q = positions[0].copy()
    clock.advance(1.0)
    assert watch() is None  # it did move (half the distance): tracking_tolerance's case


# ------------------------------------------------------------------ the peer lost while busy (PeerLossMonitor)
def test_peer_loss_is_reported_once_when_the_peer_was_busy():
    from dualgrasp.control.safety import ControllerStatus, PeerLossMonitor

    clock = FakeClock()
    peer = PeerWatch("main controller", 0.25, clock)
    monitor = PeerLossMonitor(peer)
    peer.beat(ControllerStatus("release", 12, False, task="grasp"))  # the main's last heartbeat: a goal's phase
    clock.advance(0.2)
    assert monitor.poll() is None and monitor.lost == ""
    clock.advance(0.1)                                                # 0.30 s silent > 0.25 s
    report = monitor.poll()
    assert report == ("the main controller fell silent during its grasp goal, phase release (sequence 12) "
                      "(no heartbeat for 0.30 s, limit 0.25 s)")
    assert monitor.lost == report
    clock.advance(1.0)
    assert monitor.poll() is None and monitor.lost == report          # once; kept
    peer.beat(ControllerStatus())                                    # a (restarted) main beats again, idle
    assert monitor.poll() is None and monitor.lost == report          # kept until the next phase
    monitor.clear()
    assert monitor.lost == ""


def test_peer_loss_between_phases_and_while_this_side_is_busy():
    from dualgrasp.control.safety import ControllerStatus, PeerLossMonitor

    clock = FakeClock()
    peer = PeerWatch("main controller", 0.25, clock)
    peer.beat(ControllerStatus(task="release"))                      # between two phases of a release call
    clock.advance(0.3)
    assert PeerLossMonitor(peer).poll().startswith("the main controller fell silent during its release call ")
    peer.beat(ControllerStatus())                                    # idle when it fell silent
    clock.advance(0.3)
    assert PeerLossMonitor(peer).poll() is None                       # a normal shutdown: no loss
    own = ControllerStatus("close", 7, False)                         # ... unless this side runs a phase
    report = PeerLossMonitor(peer, lambda: own).poll()
    assert report.endswith("while this controller ran phase close (sequence 7)") and "during its idle" in report


def test_interrupted_goal_report():
    from dualgrasp.control.safety import ControllerStatus, interrupted_goal_report

    assert interrupted_goal_report(None) == "" and interrupted_goal_report(ControllerStatus()) == ""
    report = interrupted_goal_report(ControllerStatus(peer_lost="the main controller fell silent during ..."))
    assert report == ("the previous main controller died mid-goal, its goal was interrupted: the auxiliary "
                      "controller reports: the main controller fell silent during ...")
