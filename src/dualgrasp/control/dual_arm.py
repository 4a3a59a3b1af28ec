"""Main/auxiliary execution of synchronised phases (the paper's Fig. 5; pure: no rospy).

- :class:`MotionRequest` / :class:`MotionReply`: M1 and M2 as plain data (the ROS layer converts
  them to and from ``dualgrasp/ExecuteArmMotion``).
- :class:`AuxMotionServer`: the auxiliary side. Answers M1 with M2: checks the sequence number,
  the sync mode and start time, the trajectory (names, lengths, limits, speeds) and that the arm
  stands at the trajectory's first point on fresh joint states; waits for the common start,
  streams the trajectory, runs the gripper command and answers M2.
- :class:`PhaseExecutor`: the main side. For one :class:`dualgrasp.control.plan.Phase` it sends M1 in a
  thread (the call blocks until M2), runs the left arm with the same start rule, waits for M2
  with a timeout (MWFA), and measures the start skew from the joint-state onsets. When the
  auxiliary fails or times out it stops the left arm at once (and tells the auxiliary to stop);
  it never opens a gripper on failure.
- :class:`StaleWatchdog`: stops motion when joint states go stale, an arm stops following its
  plan (or, :class:`~dualgrasp.control.safety.MotionWatch`, does not move at all while its plan
  moves it), or one of the safety checks of :mod:`dualgrasp.control.safety` fires (robot e-stopped or
  disabled, the other controller silent, the held object's grips changing).

Both sides watch each other and the held object while a phase runs (issue 17): the main checks
the auxiliary's heartbeat and, in holding phases, the grippers' relative pose and both grippers'
grip against the reference taken when the grippers closed; the auxiliary checks the main's
heartbeat and the same relative pose (M1 carries the main's reference) and its own gripper. On a
fault each side stops its own arm at once (the main also tells the auxiliary) and never runs a
gripper command after one; a controller halted by a cancel refuses new phases until resumed.

Time comes from an injected :class:`Clock` (``now()`` in seconds; ROS time in the nodes, a fake
clock in the tests); the MWFA wait for M2 runs on it too (a clock's optional ``join(thread,
timeout)``: in the simulated workcell the auxiliary's answer is awaited in simulated seconds,
however fast or slow the simulation runs). The limbs' ``stream_trajectory(times, positions, start)`` take and return
times in the same seconds; in holding phases both sides add ``pace=<M1 sequence>`` (the two streams
then pace each other: :mod:`dualgrasp.robot.pacing`). Joint angles rad, SDK order. Failures are typed
(:class:`dualgrasp.control.outcomes.Failure`); the messages are for people.
"""
from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Protocol, Sequence, Union

import numpy as np

from dualgrasp.control import sync
from dualgrasp.control.outcomes import PHASE_FAILURES, Failure, Fault, PhaseOutcome
from dualgrasp.control.plan import Phase
from dualgrasp.control.safety import ControllerStatus, MotionWatch, PeerLossMonitor
from dualgrasp.control.settings import ControllerSettings
from dualgrasp.control.vetting import check_trajectory
from dualgrasp.errors import Aborted, DualgraspError, RobotFault, Stalled

__all__ = ["Clock", "join_on", "MotionRequest", "MotionReply", "StaleWatchdog", "AuxMotionServer", "PhaseExecutor",
           "PhaseOutcome"]

_LOG = logging.getLogger(__name__)


class Clock(Protocol):
    """Where the controllers read the time: ``now()`` [s] and ``sleep_until(t)`` [s]. A clock may
    also offer ``join(thread, timeout)``: wait for a thread up to ``timeout`` seconds of this clock
    (without it, :func:`join_on` waits that many wall seconds)."""

    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


def join_on(clock, thread: threading.Thread, timeout: float) -> None:
    """Wait for ``thread`` at most ``timeout`` seconds of ``clock`` (its ``join`` when it has one,
    else the wall clock's)."""
    join = getattr(clock, "join", None)
    if join is None:
        thread.join(timeout=timeout)
    else:
        join(thread, timeout)


@dataclass
class MotionRequest:
    """M1: the right arm's part of one phase.

    sync_mode: ``sync.SYNC_DELAY`` or ``sync.SYNC_STAMP`` (anything else is refused);
    start_time: the common start [s] (stamp mode); delay: wait after receipt [s] (delay mode);
    joint_names, times (N,) [s from the start], positions (N, 7) [rad] in ``joint_names`` order;
    gripper_command: '' | 'open' | 'close', run after the trajectory;
    holding: both grippers hold the object in this phase; hold_reference: (4, 4) T_left_right
    the main measured when the grippers closed (None: not holding), for the auxiliary's watch.
    """

    sequence: int
    phase: str
    sync_mode: Union[str, int]
    joint_names: Sequence[str]
    times: Sequence[float]
    positions: Sequence[Sequence[float]]
    gripper_command: str = ""
    start_time: float = 0.0
    delay: float = 0.0
    holding: bool = False
    hold_reference: Optional[np.ndarray] = None


@dataclass
class MotionReply:
    """M2: the auxiliary's answer once the right arm finished (or why it did not).

    start_stamp / end_stamp: the right arm's first command and the end of the motion [s] (None:
    not reached); final_joint_error: max |measured - commanded| at the end [rad].
    """

    success: bool = False
    message: str = ""
    failure: Failure = Failure.NONE
    start_stamp: Optional[float] = None
    end_stamp: Optional[float] = None
    final_joint_error: float = 0.0

    @classmethod
    def refused(cls, fault: Fault) -> "MotionReply":
        return cls(False, fault.message, fault.kind)


def _max_error(limb, q) -> float:
    return float(np.max(np.abs(limb.joint_positions() - np.asarray(q))))


#: A hold command is only sent on joint states at most this old [s]: older angles (e.g. read just
#: after the process was stopped and resumed) would move the arm back to where it was.
HOLD_MAX_AGE_S = 0.05


#: A rest error noted at one pose is used while the arm stands within this of it [rad] (every
#: joint): the sag changes with the gravity torque, by about 10 % over 0.1 rad of the shoulder.
REST_ERROR_RANGE_RAD = 0.15


def rest_error(limb, q_command, bound: float, still_speed: float) -> Optional[np.ndarray]:
    """(7,) [rad] ``q_command`` minus the arm's measured angles: what an arm standing still under
    its last command rests off it, the sag of its loaded joints' servos (grasp.yaml
    ``rest_offset_max`` says why). None unless the arm stands still (every joint velocity of its
    joint states within ``still_speed`` [rad/s]: a moving arm's lag is not a sag) and every joint
    is within ``bound`` (further off: something holds the arm); None also for ``bound`` 0."""
    error = np.asarray(q_command, dtype=float) - np.asarray(limb.joint_positions(), dtype=float)
    if bound <= 0 or not np.all(np.abs(error) <= bound) or not _standing_still(limb, still_speed):
        return None
    return error


def _standing_still(limb, speed: float) -> bool:
    """Every joint velocity of the limb's joint states within ``speed`` [rad/s] (False when the
    limb reports none, or NaN: joint states without velocities)."""
    velocities = getattr(limb, "joint_velocities", None)
    if velocities is None:
        return False
    v = np.asarray(list(velocities().values()), dtype=float)
    return v.size > 0 and bool(np.all(np.abs(v) <= speed))  # NaN compares False


class RestError:
    """One arm's rest error (:func:`rest_error`) as last noted on it standing still, for the pose
    it was noted at: :meth:`note` at each phase's start and end (a note on a moving arm keeps the
    one before), :meth:`current` while the arm stands within :data:`REST_ERROR_RANGE_RAD` of that
    pose (zeros elsewhere, or before any note).

    Args:
        limb: the arm (``joint_positions``, ``joint_velocities``); read only.
        bound: the largest rest error taken as a sag [rad] (``rest_offset_max``; 0: never any).
        still_speed: the fastest joint [rad/s] of an arm that stands still (``release_still_speed``).
    """

    def __init__(self, limb, bound: float, still_speed: float):
        self.limb = limb
        self.bound = float(bound)
        self.still_speed = float(still_speed)
        self._noted: Optional[tuple] = None  # (measured angles, error) (7,) each [rad]

    def note(self, q_command) -> bool:
        """The arm should stand under its command ``q_command`` (7,) [rad] (a phase's first point,
        or its last once reached): keep its rest error if it stands still there; True when kept."""
        error = rest_error(self.limb, q_command, self.bound, self.still_speed)
        if error is None:
            return False
        self._noted = (np.asarray(self.limb.joint_positions(), dtype=float), error)
        return True

    def current(self) -> np.ndarray:
        """(7,) [rad] the noted error while the arm stands near where it was noted, else zeros."""
        if self._noted is None:
            return np.zeros(7)
        at, error = self._noted
        if np.max(np.abs(np.asarray(self.limb.joint_positions(), dtype=float) - at)) > REST_ERROR_RANGE_RAD:
            return np.zeros(7)
        return error.copy()


class ArmHold:
    """How one arm is stopped where it stands: its current angles plus its rest error
    (:class:`RestError`, noted at the phases' starts and ends) are commanded, and the limb keeps
    that command (dualgrasp.robot.client.Limb re-sends it while nothing else is sent: the robot
    would drop it after its 0.2 s timeout and hold the measured angles, the same sag again).

    Why the rest error: a position-mode joint rests its steady-state error off its command. An arm
    commanded its measured angles therefore sags once more by that error: 1.0 mm at the gripper
    at the start pose under the ``baxter`` profile, 1.7 mm holding the bar, and the two arms by
    different amounts wherever their poses differ, which strains a held object. Measured plus
    the error is where it already stands. Without an error noted near the arm's pose (the arm was
    never seen standing still there), the hold is the measured angles, as without it.

    Args:
        limb: the arm (``joint_positions``, ``joint_velocities``, ``command_positions``,
            ``joint_state_age``, ``joint_state_measured_age``, ``side``).
        bound, still_speed: :class:`RestError`'s.
        log: where a hold that is not sent is reported.
    """

    def __init__(self, limb, bound: float, still_speed: float, log: logging.Logger = _LOG):
        self.limb = limb
        self.rest = RestError(limb, bound, still_speed)
        self.log = log

    def note(self, q_command) -> bool:
        """:meth:`RestError.note`."""
        return self.rest.note(q_command)

    @property
    def error(self) -> np.ndarray:
        """What a hold now adds to the measured angles (:meth:`RestError.current`)."""
        return self.rest.current()

    def __call__(self) -> None:
        """Command the current angles plus the rest error: the arm holds there while the limb keeps
        the command. On stale joint states nothing is sent: the limb's abort forgot the last
        stream point, so the robot holds that until its timeout, then the angles it measures.
        Stale is judged by when the angles arrived and when they were measured (their stamp):
        after a stop and resume the first message read can be one that arrived just now with the
        angles of the stop."""
        limb = self.limb
        try:
            age = max(limb.joint_state_age(), limb.joint_state_measured_age())
            if age > HOLD_MAX_AGE_S:
                self.log.warning("no hold command on the %s arm: its joint states are %.2f s old (the robot holds "
                                 "its last command for its timeout, then its current angles)", limb.side, age)
                return
            limb.command_positions(np.asarray(limb.joint_positions(), dtype=float) + self.rest.current())
        except Exception as exc:  # noqa: BLE001 (a failed hold must not hide the original failure)
            self.log.warning("could not command a hold on the %s arm: %s", limb.side, exc)


def _run_gripper(gripper, command: str, timeout: float, gate_checks=()) -> Optional[Fault]:
    """Run 'open' / 'close' ('' = nothing); returns the fault or None. A gripper that fails while
    one of ``gate_checks`` (robot state, peer) fails too is reported under that cause: an e-stop or
    a disable during the gripper's motion stops the gripper, and the stop is what the operator must
    deal with, not the gripper."""
    if not command:
        return None
    try:
        if command == "open":
            gripper.open(block=True, timeout=timeout)
            return None
        gripper.close(block=True, timeout=timeout)
    except DualgraspError as exc:
        failed = f"{gripper.side} gripper {command} failed: {exc}"
        cause = _first_fault(gate_checks)
        if cause is not None:
            return Fault(cause.kind, f"{cause.message} ({failed})")
        return Fault(Failure.GRIPPER_FAILED, failed)
    if gripper.missed() or not gripper.gripping():
        return Fault(Failure.GRIPPER_MISSED, f"{gripper.side} gripper missed the object (closed on nothing)")
    return None


def arm_not_ready(limb, q_first, settings: ControllerSettings) -> Optional[Fault]:
    """None when the joint states are fresh and the arm stands at ``q_first``, else why not."""
    age = limb.joint_state_age()
    if age > settings.max_joint_state_age:
        return Fault(Failure.STALE_JOINT_STATES,
                     f"joint states stale: the last {limb.side} arm state is {age:.2f} s old "
                     f"(limit {settings.max_joint_state_age:.2f} s); not moving on stale data")
    err = _max_error(limb, q_first)
    if err > settings.start_position_tolerance:
        return Fault(Failure.NOT_AT_START, f"the {limb.side} arm is {err:.3f} rad from the trajectory's first point "
                                           f"(tolerance {settings.start_position_tolerance:.3f} rad)")
    return None


def _finish_arm(limb, q_last, settings: ControllerSettings, holding: bool = False) -> Optional[Fault]:
    """Wait until the arm reaches the last point (the holding limits while both grippers hold
    the object: :meth:`ControllerSettings.settle_limits`); None or the fault."""
    tolerance, timeout = settings.settle_limits(holding)
    try:
        limb.wait_until_reached(q_last, threshold=tolerance, timeout=max(timeout, 0.05), resend=True)
    except DualgraspError as exc:
        return Fault(Failure.ARM_FAILED, f"{limb.side} arm: {exc}")
    return None


class StaleWatchdog:
    """While active, stops motion as soon as any watched limb's joint states go stale, one of the
    ``checks`` finds a fault, or (with ``track`` / ``tracks``) an arm stops following its planned
    trajectory.

    Trajectory streaming is open loop; without this an arm would keep moving for the rest of a
    phase on data nobody can see, or while the other arm (run by a stalled auxiliary) stands
    still and the held object is dragged. ``on_stale(message)`` is called once, from the
    watchdog thread, which runs :meth:`check` ``rate`` times per second.

    Args:
        clock: :class:`Clock` of ``start`` (for ``track``).
        track: optional (limb, times (N,), positions (N, 7), start [s], tolerance [rad]): the limb
            must stay within ``tolerance`` of the trajectory (linearly interpolated) while it runs.
        tracks: more such tuples (one per arm).
        checks: callables () -> Fault or None, run in order after the staleness check (robot
            state, peer heartbeat, the held object's grips, a stop request).
        wake: optional threading.Event set on every new joint state (cleared here): then the
            checks run as soon as a sample arrives (not up to a period later), and at least
            ``rate`` times per second.
    """

    def __init__(self, limbs, max_age: float, on_stale, *, clock: Clock, rate: float = 50.0, track=None,
                 tracks=(), checks=(), wake: Optional[threading.Event] = None):
        self.limbs = list(limbs)
        self.max_age = max(float(max_age), 0.02)
        self.on_stale = on_stale
        self.clock = clock
        self.tracks = ([track] if track is not None else []) + list(tracks)
        self.checks = list(checks)
        self.period = 1.0 / rate
        self.wake = wake
        self.fault: Optional[Fault] = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="stale-watchdog", daemon=True)

    @property
    def track(self):
        """The first tracked trajectory (or None)."""
        return self.tracks[0] if self.tracks else None

    @property
    def reason(self) -> Optional[str]:
        """The message of the fault found, or None."""
        return self.fault.message if self.fault else None

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self.wake is not None:
            self.wake.set()
        self._thread.join(1.0)
        return False

    def _wait(self) -> bool:
        """Until the next check (a new sample or a period); False when stopped."""
        if self.wake is None:
            return not self._stop.wait(self.period)
        self.wake.wait(self.period)
        self.wake.clear()
        return not self._stop.is_set()

    def _run(self):
        while self._wait():
            try:
                fault = self.check()
            except Exception as exc:  # noqa: BLE001 (a watch that cannot look must stop the motion)
                fault = Fault(Failure.ARM_FAILED, f"the safety watch failed ({exc}): motion stopped")
            if fault is not None:
                self.fault = fault
                self.on_stale(fault.message)
                return

    def check(self) -> Optional[Fault]:
        """One look at the watched limbs and checks: the fault found now, or None."""
        for limb in self.limbs:
            age = limb.joint_state_age()
            if age > self.max_age:
                return Fault(Failure.JOINT_STATES_STOPPED,
                             f"joint states stopped: no {limb.side} arm update for {age:.2f} s "
                             f"(limit {self.max_age:.2f} s); motion stopped")
        for check in self.checks:
            fault = check()
            if fault is not None:
                return fault
        for track in self.tracks:
            fault = self._tracking_fault(*track)
            if fault is not None:
                return fault
        return None

    def _tracking_fault(self, limb, times, positions, start, tolerance) -> Optional[Fault]:
        t = self.clock.now() - start
        if t < 0.0 or t > times[-1]:
            return None
        expected = np.array([np.interp(t, times, positions[:, j]) for j in range(positions.shape[1])])
        error = float(np.max(np.abs(limb.joint_positions() - expected)))
        if error > tolerance:
            return Fault(Failure.TRACKING,
                         f"the {limb.side} arm does not follow its trajectory ({error:.3f} rad off at t = {t:.2f} s, "
                         f"tolerance {tolerance:.3f} rad): auxiliary stalled or arm blocked; both arms stopped")
        return None


def _paced(sequence: int, holding: bool) -> dict:
    """The stream's keywords: while both grippers hold the object, each arm's stream is paced by
    the other's (``pace``: the phase's M1 sequence; :mod:`dualgrasp.robot.pacing`), so a starved
    streaming loop cannot pull the grippers apart; both sides decide it from M1's ``holding``."""
    return {"pace": int(sequence)} if holding else {}


def _first_fault(checks) -> Optional[Fault]:
    for check in checks:
        fault = check()
        if fault is not None:
            return fault
    return None


class AuxMotionServer:
    """The auxiliary controller's M1 handler for one arm (the right one in the paper).

    Args:
        limb, gripper: the arm's limb (seconds-based ``stream_trajectory``) and gripper.
        joint_limits: (lower, upper, velocity) (7,) each, from the RobotModel.
        settings: :class:`ControllerSettings`.
        clock: :class:`Clock`.
        log: where refusals and failures are reported.
        peer: :class:`~dualgrasp.control.safety.PeerWatch` of the main's heartbeat (an M1 counts
            as a beat); None: not watched.
        hold: :class:`~dualgrasp.control.safety.HoldWatch` used in holding phases with M1's
            reference; None: not watched.
        robot_fault: () -> Fault or None (robot e-stopped or disabled); None: not watched.
        wake: threading.Event set on every new joint state (the watch checks each sample at once).
    """

    def __init__(self, limb, gripper, joint_limits, settings: ControllerSettings, clock: Clock,
                 log: logging.Logger = _LOG, peer=None, hold=None, robot_fault: Optional[Callable] = None,
                 wake: Optional[threading.Event] = None):
        self.limb = limb
        self.gripper = gripper
        self.lower, self.upper, self.velocity = joint_limits
        self.settings = settings
        self.clock = clock
        self.log = log
        self.peer = peer
        self.hold = hold
        self.robot_fault = robot_fault
        self.wake = wake
        self.last_sequence: Optional[int] = None
        self.hold_arm = ArmHold(limb, settings.rest_offset_max, settings.release_still_speed, log)
        self._busy = threading.Lock()
        self._current_sequence = 0
        self._current: Optional[MotionRequest] = None
        self.main_watch = PeerLossMonitor(peer, self.status) if peer is not None else None

    def status(self) -> ControllerStatus:
        """What the heartbeat says: the phase running now (idle: '') and, once the main fell
        silent while busy, that report (until the next M1 accepted)."""
        lost = self.main_watch.lost if self.main_watch is not None else ""
        req = self._current
        if req is None:
            return ControllerStatus(peer_lost=lost)
        return ControllerStatus(req.phase, int(req.sequence), bool(req.holding), peer_lost=lost)

    def watch_main(self) -> Optional[str]:
        """One look at the main's heartbeat (call it every heartbeat period, also between
        phases): the main fell silent while it or this server was busy (any phase, holding or
        not) -> a warning, once, and the report in the heartbeat; returned (else None). A phase
        running here stops on the same silence (its watchdog); no gripper command runs after it
        (the gate before the command)."""
        if self.main_watch is None:
            return None
        report = self.main_watch.poll()
        if report is not None:
            self.log.warning("%s: its goal is lost unless it comes back; the %s arm holds where it is and runs no "
                             "gripper command until a main controller sends a new phase", report, self.limb.side)
        return report

    def abort(self, sequence: int = 0) -> None:
        """Stop the running trajectory (``sequence`` 0 = whatever runs)."""
        if sequence in (0, self._current_sequence):
            self.limb.abort()

    def stop(self) -> None:
        """Stop the arm now: end the stream and command the current angles at once (the stream
        would otherwise send its next point before it sees the abort); it stays where it stands
        (:class:`ArmHold`)."""
        self.limb.abort()
        self.hold_arm()

    def _refuse(self, fault: Fault) -> MotionReply:
        self.log.warning("refusing M1: %s", fault.message)
        return MotionReply.refused(fault)

    def handle(self, req: MotionRequest) -> MotionReply:
        """M1 -> M2."""
        received = self.clock.now()
        if self.peer is not None:
            self.peer.beat()  # the main is alive: it just sent this
        if not self._busy.acquire(blocking=False):
            return self._refuse(Fault(Failure.REFUSED, f"busy with sequence {self._current_sequence}"))
        try:
            return self._handle(req, received)
        finally:
            self._current = None
            if self.hold is not None:
                self.hold.clear()
            self._busy.release()

    def _check(self, req: MotionRequest, received: float):
        """(times, positions, start) of a valid M1, or the Fault refusing it."""
        if self.last_sequence is not None and req.sequence <= self.last_sequence:
            return Fault(Failure.REFUSED,
                         f"stale or repeated sequence {req.sequence} (last accepted {self.last_sequence})")
        if req.sync_mode not in sync.SYNC_MODES:
            return Fault(Failure.REFUSED, f"unknown sync_mode {req.sync_mode}")
        if req.gripper_command not in ("", "open", "close"):
            return Fault(Failure.REFUSED, f"unknown gripper_command {req.gripper_command!r}")
        try:
            positions = req.positions if len(req.times) else np.zeros((0, 7))
            times, positions = check_trajectory(req.joint_names, self.limb.joint_names(), req.times, positions,
                                                self.lower, self.upper, self.velocity)
            start = sync.aux_start_time(req.sync_mode, received, delay=req.delay, stamp=req.start_time)
            sync.check_start_time(start, self.clock.now(), self.settings.start_tolerance)
        except ValueError as exc:
            return Fault(Failure.REFUSED, f"invalid M1 (phase {req.phase!r}): {exc}")
        robot = self.robot_fault() if self.robot_fault is not None else None
        return robot or arm_not_ready(self.limb, positions[0], self.settings) or (times, positions, start)

    def _gate_checks(self) -> list:
        """The checks that must pass before any command: robot state and the main's heartbeat."""
        return [c for c in (self.robot_fault, self.peer.check if self.peer is not None else None) if c]

    def _watch_checks(self, req: MotionRequest) -> list:
        checks = self._gate_checks()
        if req.holding and self.hold is not None and req.hold_reference is not None:
            self.hold.set_reference(req.hold_reference)
            change, moved, angle = self.hold.deviation()
            self.log.info("phase %s holds the object: the grips are %.1f mm (distance %+.1f mm) / %.2f deg from "
                          "the main's reference", req.phase, 1000 * moved, 1000 * change, math.degrees(angle))
            checks.append(self.hold.check)
        return checks

    def _handle(self, req: MotionRequest, received: float) -> MotionReply:
        checked = self._check(req, received)
        if isinstance(checked, Fault):
            return self._refuse(checked)
        times, positions, start = checked
        s = self.settings
        self.hold_arm.note(positions[0])
        self.last_sequence = req.sequence
        self._current_sequence = req.sequence
        self._current = req
        if self.main_watch is not None:
            self.main_watch.clear()  # a main commands again: a loss reported before is history
        if times.size == 1:  # a single point: hold it until its time
            times, positions = np.array([0.0, max(times[0], 0.01)]), np.repeat(positions, 2, axis=0)
        reply = MotionReply()
        checks = self._watch_checks(req)
        watchdog = StaleWatchdog([self.limb], s.max_joint_state_age, lambda _m: self.stop(), clock=self.clock,
                                 rate=s.watch_rate, checks=checks, wake=self.wake)
        try:
            with watchdog:
                first, _ = self.limb.stream_trajectory(times, positions, start, **_paced(req.sequence, req.holding))
            reply.start_stamp = first
        except Aborted as exc:
            self.hold_arm()
            reply.start_stamp = exc.start
            stalled = f": {exc}" if isinstance(exc, Stalled) else ""
            fault = watchdog.fault or Fault(Failure.ARM_FAILED,
                                            f"{self.limb.side} arm trajectory aborted (phase {req.phase}){stalled}")
            reply.message, reply.failure = fault.message, fault.kind
            reply.final_joint_error = _max_error(self.limb, positions[-1])
            self.log.warning("phase %s (sequence %d) stopped: %s", req.phase, req.sequence, fault.message)
            return reply
        except DualgraspError as exc:  # shutdown, closed publisher
            reply.message = f"{self.limb.side} arm trajectory failed (phase {req.phase}): {exc}"
            reply.failure = Failure.ARM_FAILED
            return reply
        fault = _finish_arm(self.limb, positions[-1], s, bool(req.holding))
        if fault is None:
            self.hold_arm.note(positions[-1])  # where the arm stands now, for a stop before the next phase
        reply.end_stamp = self.clock.now()
        reply.final_joint_error = _max_error(self.limb, positions[-1])
        if fault is None and req.gripper_command:
            # Never run a gripper command for a main that is gone (or on a stopped robot).
            fault = _first_fault(self._gate_checks())
            if fault is not None:
                fault = Fault(fault.kind, f"{fault.message}; {self.gripper.side} gripper command "
                                          f"{req.gripper_command!r} not run")
        if fault is None:
            fault = _run_gripper(self.gripper, req.gripper_command, s.gripper_timeout, self._gate_checks())
        if fault:
            self.hold_arm()
            reply.message, reply.failure = fault.message, fault.kind
            self.log.warning("phase %s (sequence %d) failed: %s", req.phase, req.sequence, fault.message)
            return reply
        reply.success = True
        return reply


# The left arm's reaction to a stop (not a cause of its own).
_LEFT_STOPPED = Fault(Failure.ARM_FAILED, "left arm stopped")
# A halted executor (cancelled goal): the cause of the stop.
_HALTED = Fault(Failure.STOPPED, "stopped on request (goal cancelled): arms holding where they are")


@dataclass
class _AuxCall:
    """M1 sent from a worker thread; its M2 or the exception of the call."""

    reply: Optional[MotionReply] = None
    error: Optional[BaseException] = None
    thread: Optional[threading.Thread] = field(default=None, repr=False)


class PhaseExecutor:
    """Runs synchronised phases: left arm here, right arm through the auxiliary.

    Args:
        left_limb, left_gripper: the main's arm (seconds-based ``stream_trajectory``).
        right_limb: read-only view of the right arm (start checks, skew); never commanded here.
        aux_call: callable(MotionRequest) -> MotionReply (blocks until M2; may raise on transport errors).
        send_abort: callable(sequence) telling the auxiliary to stop that sequence's trajectory.
        recorder: ``start()`` / ``stop()`` -> (times (N,) [s], positions (N, 14) left then right joints).
        settings: :class:`ControllerSettings`.
        clock: :class:`Clock`.
        sequence_start: first M1 sequence number (keep it increasing across restarts).
        log: where failed holds are reported.
        hold: :class:`~dualgrasp.control.safety.HoldWatch` (both grippers): its reference is
            taken when a ``close`` phase succeeds and cleared when an ``open`` phase succeeds;
            holding phases are watched against it. None: not watched.
        peer: :class:`~dualgrasp.control.safety.PeerWatch` of the auxiliary's heartbeat; None:
            not watched.
        robot_fault: () -> Fault or None (robot e-stopped or disabled); None: not watched.
        wake: threading.Event set on every new joint state (the watch checks each sample at once).
    """

    def __init__(self, left_limb, left_gripper, right_limb, aux_call: Callable[[MotionRequest], MotionReply],
                 send_abort: Callable[[int], None], recorder, settings: ControllerSettings, clock: Clock,
                 sequence_start: int = 1, log: logging.Logger = _LOG, hold=None, peer=None,
                 robot_fault: Optional[Callable] = None, wake: Optional[threading.Event] = None):
        self.left = left_limb
        self.gripper = left_gripper
        self.right = right_limb
        self.aux_call = aux_call
        self.send_abort = send_abort
        self.recorder = recorder
        self.settings = settings
        self.clock = clock
        self.log = log
        self.hold_left = ArmHold(left_limb, settings.rest_offset_max, settings.release_still_speed, log)
        # the right arm's rest error as seen from here (its hold is the auxiliary's): for the release
        self.rest_right = RestError(right_limb, settings.rest_offset_max, settings.release_still_speed)
        self.hold = hold
        self.peer = peer
        self.robot_fault = robot_fault
        self.wake = wake
        self.sequence = int(sequence_start) - 1
        self._halted = threading.Event()
        self._current: Optional[MotionRequest] = None

    # ---- stopping
    def stop(self) -> None:
        """Stop both arms where they stand (left directly, :class:`ArmHold`; right through the
        auxiliary)."""
        self.left.abort()
        self.hold_left()
        # Name the sequence, so a late abort cannot stop the auxiliary's next (recovery) phase.
        self.send_abort(self.sequence)

    def halt(self) -> None:
        """Stop both arms now and refuse phases until :meth:`resume` (a cancelled goal): a phase
        about to start is stopped by its watchdog within one watch cycle."""
        self._halted.set()
        self.stop()

    def resume(self) -> None:
        """Accept phases again (a new goal or service call)."""
        self._halted.clear()

    @property
    def halted(self) -> bool:
        return self._halted.is_set()

    def _halt_check(self) -> Optional[Fault]:
        return _HALTED if self._halted.is_set() else None

    def _gate_checks(self) -> list:
        """What must hold before and during any command: not halted, robot enabled, the
        auxiliary alive."""
        peer = self.peer.check if self.peer is not None else None
        return [c for c in (self._halt_check, self.robot_fault, peer) if c is not None]

    @property
    def holding(self) -> bool:
        """Both grippers closed on the object (a hold reference is set)."""
        return self.hold is not None and self.hold.active

    def rest_errors(self) -> dict:
        """{side: (7,) [rad]}: each arm's rest error last noted (:class:`ArmHold`; zeros where none
        was): measured + this is where a stopped arm was commanded to stand, so a plan from there
        (the release) does not sag it once more."""
        return {"left": self.hold_left.error, "right": self.rest_right.current()}

    def status(self) -> ControllerStatus:
        """What the heartbeat says: the phase running now (idle: '')."""
        req = self._current
        if req is None:
            return ControllerStatus()
        return ControllerStatus(req.phase, int(req.sequence), bool(req.holding))

    # ---- one phase
    def _request(self, phase: Phase, mode: str) -> MotionRequest:
        self.sequence += 1
        holding = bool(phase.holding and self.holding)
        return MotionRequest(sequence=self.sequence, phase=phase.name, sync_mode=mode,
                             joint_names=self.right.joint_names(), times=np.asarray(phase.times, dtype=float),
                             positions=np.asarray(phase.right, dtype=float), gripper_command=phase.gripper,
                             holding=holding, hold_reference=self.hold.reference.T_left_right if holding else None)

    def _start_aux(self, req: MotionRequest) -> _AuxCall:
        call = _AuxCall()

        def run():
            try:
                call.reply = self.aux_call(req)
            except Exception as exc:  # noqa: BLE001 (service transport errors of any kind)
                call.error = exc
            if call.error is not None or not call.reply.success:
                self.left.abort()  # the auxiliary failed: stop the left arm at once

        call.thread = threading.Thread(target=run, name=f"aux-{req.phase}", daemon=True)
        call.thread.start()
        return call

    def _run_left(self, phase: Phase, start: float, watchdog: StaleWatchdog, holding: bool = False):
        """Stream the left arm's part; (first command time or None, fault or None)."""
        first = None
        try:
            with watchdog:
                first, _ = self.left.stream_trajectory(phase.times, phase.left, start,
                                                       **_paced(self.sequence, holding))
            fault = _finish_arm(self.left, phase.left[-1], self.settings, holding)
            if fault is None:
                self.hold_left.note(phase.left[-1])  # where the arm stands now, for a stop before the next phase
        except Stalled as exc:
            fault = watchdog.fault or Fault(Failure.ARM_FAILED, f"left arm: {exc}")
        except Aborted:
            fault = watchdog.fault or _LEFT_STOPPED
        except DualgraspError as exc:
            fault = Fault(Failure.ARM_FAILED, f"left arm: {exc}")
        if fault is None and phase.gripper:
            gate = _first_fault(self._gate_checks())
            if gate is not None:
                fault = Fault(gate.kind, f"{gate.message}; left gripper command {phase.gripper!r} not run")
        if fault is None and phase.gripper:
            fault = _run_gripper(self.gripper, phase.gripper, self.settings.gripper_timeout, self._gate_checks())
        return first, fault

    @staticmethod
    def _aux_fault(call: _AuxCall, wait: float) -> Optional[Fault]:
        if call.thread.is_alive():
            return Fault(Failure.AUX_TIMEOUT, f"the auxiliary controller did not answer M2 within {wait:.1f} s "
                                              "(MWFA timeout)")
        if call.error is not None:
            return Fault(Failure.AUX_UNREACHABLE, f"the auxiliary controller failed: {call.error}")
        if not call.reply.success:
            kind = call.reply.failure if call.reply.failure in PHASE_FAILURES else Failure.AUX_FAILED
            return Fault(kind, f"the auxiliary controller reported failure: {call.reply.message}")
        return None

    def _checks(self, phase: Phase, req: MotionRequest, start: float) -> list:
        checks = self._gate_checks()
        if req.holding:
            checks.append(self.hold.check)
        return checks + self._motion_watches(phase, start)

    def _motion_watches(self, phase: Phase, start: float) -> list:
        """Both arms must move when their plans move them (built now: where they stand is the
        reference)."""
        s = self.settings
        if s.motion_watch_distance <= 0:
            return []
        return [MotionWatch(limb, phase.times, q, start, self.clock, s.motion_watch_distance, s.motion_watch_lag)
                for limb, q in ((self.right, phase.right), (self.left, phase.left))]

    def _tracks(self, phase: Phase, start: float) -> list:
        tol = self.settings.tracking_tolerance
        if tol <= 0:
            return []
        return [(self.right, phase.times, phase.right, start, tol), (self.left, phase.times, phase.left, start, tol)]

    def run(self, phase: Phase) -> PhaseOutcome:
        """Execute ``phase`` on both arms; never raises for robot-side failures."""
        s = self.settings
        fault = _first_fault(self._gate_checks())
        if fault:
            return PhaseOutcome.failed(f"phase {phase.name}: {fault.message}", [fault.kind])
        for limb, q in ((self.left, phase.left[0]), (self.right, phase.right[0])):
            fault = arm_not_ready(limb, q, s)
            if fault:
                return PhaseOutcome.failed(f"phase {phase.name}: {fault.message}", [fault.kind])
        self.hold_left.note(phase.left[0])
        self.rest_right.note(phase.right[0])
        mode = s.sync_mode
        req = self._request(phase, mode)
        now = self.clock.now()
        if mode == sync.SYNC_STAMP:
            start = req.start_time = sync.main_start_time(mode, now, margin=s.start_margin)
        else:
            req.delay = s.delay
            start = sync.main_start_time(mode, now, delay=s.delay)
        self._current = req
        try:
            return self._execute(phase, req, start)
        finally:
            self._current = None

    def _execute(self, phase: Phase, req: MotionRequest, start: float) -> PhaseOutcome:
        s = self.settings
        self.recorder.start()
        call = self._start_aux(req)
        watchdog = StaleWatchdog([self.left, self.right], s.max_joint_state_age, lambda _m: self.stop(),
                                 clock=self.clock, rate=s.watch_rate, tracks=self._tracks(phase, start),
                                 checks=self._checks(phase, req, start), wake=self.wake)
        left_first, left_fault = self._run_left(phase, start, watchdog, bool(req.holding))
        settle_timeout = s.settle_limits(bool(req.holding))[1]
        wait = max(0.0, start - self.clock.now()) + phase.duration + settle_timeout + s.aux_timeout_margin
        if phase.gripper:
            wait += s.gripper_timeout
        if left_fault is not None:
            wait = min(wait, 1.0)  # we are stopping anyway: give M2 a moment to explain
        join_on(self.clock, call.thread, wait)
        if call.reply is not None and call.reply.success:
            self.rest_right.note(phase.right[-1])  # the auxiliary reached it: where the right arm stands now
        times, q = self.recorder.stop()
        duration = self.clock.now() - start
        aux_fault = self._aux_fault(call, wait)
        if aux_fault or left_fault:
            self.stop()
            cause = watchdog.fault or (_HALTED if self.halted else None)  # a halt may beat the watchdog to it
            return self._failure(phase, cause, aux_fault, left_fault, duration, start)
        if self.hold is not None and phase.gripper == "close":
            try:
                self.hold.capture()  # both grippers closed on the object: its grips from now on
            except RobotFault as exc:
                # no fresh joint state with both arms (they stopped at the close): the grips cannot
                # be watched, so nothing more moves (found by the fault campaign: this used to end
                # the grasp as an internal error)
                self.stop()
                return PhaseOutcome.failed(f"phase {phase.name}: the grips cannot be watched: {exc}",
                                           [Failure.JOINT_STATES_STOPPED], duration, start)
        elif self.hold is not None and phase.gripper == "open":
            self.hold.clear()
        right_first = call.reply.start_stamp if call.reply.start_stamp is not None else math.nan
        return PhaseOutcome(True, "", (), duration, self._skew(phase, times, q, start), start,
                            left_first if left_first is not None else math.nan, right_first)

    @staticmethod
    def _failure(phase: Phase, watchdog_fault, aux_fault, left_fault, duration: float, start: float) -> PhaseOutcome:
        # The watchdog's finding is the cause; "left arm stopped" is only our reaction.
        if watchdog_fault is not None and aux_fault is not None and aux_fault.kind == watchdog_fault.kind:
            aux_fault = Fault(aux_fault.kind, "the auxiliary controller stopped for the same cause")
        faults: List[Fault] = [f for f in (watchdog_fault, aux_fault) if f is not None]
        if left_fault is not None and left_fault is not watchdog_fault and left_fault is not _LEFT_STOPPED:
            faults.append(left_fault)
        if not faults:  # stopped from outside (PhaseExecutor.stop) with no cause seen here
            faults.append(left_fault)
        return PhaseOutcome.failed(f"phase {phase.name}: " + "; ".join(f.message for f in faults),
                                   [f.kind for f in faults], duration, start)

    def _skew(self, phase: Phase, times, q, start: float) -> float:
        """The arms' start skew [s] from the phase's joint_states recording, NaN when not measurable.
        Each arm's onset is measured from where it stood when the motion started (the last sample
        at or before ``start``), not from the plan's first point: a real arm rests up to its
        steady-state error (0.5 deg a joint) off its commanded pose, more than the onset threshold,
        and would read as moving from the first sample. The samples' robot stamps are compared with
        the workstation's ``start``: the preflight holds the two clocks within its ``clock``
        bound (config/preflight.yaml), a few control steps, far less than an onset takes."""
        thr = self.settings.skew_threshold
        off_l = sync.planned_onset(phase.times, phase.left, thr)
        off_r = sync.planned_onset(phase.times, phase.right, thr)
        times, q = np.asarray(times, float), np.asarray(q, float)
        if off_l is None or off_r is None or len(times) < 2:
            return math.nan
        i0 = max(0, int(np.searchsorted(times, start, side="right")) - 1)
        times, q = times[i0:], q[i0:]
        m = sync.measure_start_skew(times, q[:, :7], q[:, 7:], q[0, :7], q[0, 7:], thr, off_l, off_r)
        return math.nan if m.abs_skew is None else m.abs_skew
