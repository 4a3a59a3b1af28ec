"""The controllers' safety watch while the arms move (issue 17; pure: no rospy).

Each check returns ``None`` or the :class:`~dualgrasp.control.outcomes.Fault` it found; the
watchdog of a phase (:class:`dualgrasp.control.dual_arm.StaleWatchdog`) runs them every watch
cycle and stops both arms at the first fault.

- :class:`HoldWatch`: while both grippers hold the object, the right gripper's pose in the left
  gripper's frame (FK of the *measured* joint angles of both arms, read from one joint-state
  message) is compared with the reference taken when the grippers closed: the distance between
  the grippers must change by at most ``hold_distance_tolerance`` [m] (the object is stretched
  or squeezed), their relative rotation by at most ``hold_rotation_tolerance`` [rad], and their
  relative displacement (which also sees shear: one gripper lagging across the object) by at
  most the grip distance x ``hold_rotation_tolerance`` (the object would tilt in the grips by
  more than the rotation tolerance) (:attr:`Failure.HOLD_BREACH`); each gripper that gripped at
  the reference must still grip, its fingers within ``slip_position_tolerance`` [% of the
  stroke] of where they were (:attr:`Failure.SLIP`).
- :class:`PeerWatch`: the other controller's heartbeat (receipt times on the injected clock);
  silent longer than ``peer_timeout`` [s] is :attr:`Failure.PEER_SILENT`.
- :func:`robot_state_fault`: robot/state (AssemblyState, read by attribute) stopped
  (:attr:`Failure.ESTOP`) or not enabled (:attr:`Failure.DISABLED`).
- :class:`MotionWatch`: an arm that does not move while its plan moves it (it ignores its
  commands, or is blocked): once the plan, ``lag`` [s] before the measurement, had moved the arm
  by ``distance`` [rad] from where it stood at the phase start (largest joint), the arm must have
  moved by at least half of that (:attr:`Failure.TRACKING`). Found within ``lag`` of that point
  of the plan, long before a fixed tracking tolerance is exceeded.
- :class:`ControllerStatus`: what a controller's heartbeat says (the phase running, its M1
  sequence, whether it moves the held object, the main's task, the auxiliary's report of a lost
  main).
- :class:`PeerLossMonitor`: the other controller falling silent while busy (any phase or task,
  holding or not), reported once; :func:`interrupted_goal_report`: what a restarted main says
  about its predecessor from the auxiliary's heartbeat.

Frames: ``T_left_right`` is the right gripper frame in the left gripper frame (``<side>_gripper``
tips of the URDF), metres; rotations as angles [rad].
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, Mapping, Optional, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

from dualgrasp.control.outcomes import Failure, Fault
from dualgrasp.robot.spec import (ESTOP_BUTTON_PRESSED, ESTOP_BUTTON_UNPRESSED, ESTOP_SOURCE_BRAIN,
                                  ESTOP_SOURCE_NONE, ESTOP_SOURCE_USER, SIDES)
from dualgrasp.validation import check_non_negative, check_transform

__all__ = ["HoldTolerances", "HoldReference", "HoldWatch", "MotionWatch", "PeerWatch", "WallClock",
           "ControllerStatus", "PeerLossMonitor", "interrupted_goal_report", "relative_pose",
           "pose_deviation", "distance_change", "robot_state_fault"]

#: fk(side, q (7,)) -> T_base_gripper (4, 4)
ForwardKinematics = Callable[[str, np.ndarray], np.ndarray]
#: read_arms() -> (q_left (7,), q_right (7,)) [rad] of one joint-state message
ArmReader = Callable[[], Tuple[np.ndarray, np.ndarray]]

# AssemblyState.estop_button / estop_source values (baxter_core_msgs AssemblyState.msg: button 2
# UNKNOWN "asserted by a non-user source", 3 RELEASED "released, robot still stopped"; source 2
# UNKNOWN, 3 FAULT).
_ESTOP_BUTTON = {ESTOP_BUTTON_UNPRESSED: "unpressed", ESTOP_BUTTON_PRESSED: "pressed", 2: "unknown (software stop)",
                 3: "released, not reset"}
_ESTOP_SOURCE = {ESTOP_SOURCE_NONE: "none", ESTOP_SOURCE_USER: "user (red button)", 2: "unknown", 3: "joint fault",
                 ESTOP_SOURCE_BRAIN: "brain heartbeat lapse"}


def relative_pose(T_base_left, T_base_right) -> np.ndarray:
    """T_left_right (4, 4): the right gripper frame in the left gripper frame."""
    T_l = np.asarray(T_base_left, dtype=float)
    T_r = np.asarray(T_base_right, dtype=float)
    out = np.eye(4)
    out[:3, :3] = T_l[:3, :3].T @ T_r[:3, :3]
    out[:3, 3] = T_l[:3, :3].T @ (T_r[:3, 3] - T_l[:3, 3])
    return out


def pose_deviation(T_reference, T) -> Tuple[float, float]:
    """(displacement [m], rotation [rad]) of relative pose ``T`` from ``T_reference`` (both
    T_left_right): the distance between the two right-gripper positions in the left gripper frame
    and the angle of the rotation between them."""
    T_ref = np.asarray(T_reference, dtype=float)
    T = np.asarray(T, dtype=float)
    displacement = float(np.linalg.norm(T[:3, 3] - T_ref[:3, 3]))
    angle = float(Rotation.from_matrix(T_ref[:3, :3].T @ T[:3, :3]).magnitude())
    return displacement, angle


def distance_change(T_reference, T) -> float:
    """How much longer the gripper distance of relative pose ``T`` is than that of
    ``T_reference`` [m] (negative: shorter)."""
    return float(np.linalg.norm(np.asarray(T, float)[:3, 3]) - np.linalg.norm(np.asarray(T_reference, float)[:3, 3]))


@dataclass(frozen=True)
class HoldTolerances:
    """How far the held object's two grips may change (0 disables that check).

    distance: change of the gripper distance [m]; rotation: relative rotation of the grippers
    [rad] (also, times the grip distance, the relative displacement allowed); slip: finger motion
    of a gripping gripper [% of the stroke].
    """

    distance: float
    rotation: float
    slip: float

    def __post_init__(self):
        for name in ("distance", "rotation", "slip"):
            object.__setattr__(self, name, check_non_negative(getattr(self, name), name))

    @classmethod
    def from_settings(cls, settings) -> "HoldTolerances":
        """From :class:`~dualgrasp.control.settings.ControllerSettings`."""
        return cls(settings.hold_distance_tolerance, settings.hold_rotation_tolerance,
                   settings.slip_position_tolerance)

    def displacement(self, grip_distance: float) -> float:
        """The relative displacement allowed for grippers ``grip_distance`` [m] apart [m]: the
        object tilts in the grips by displacement / distance; at least the distance tolerance
        (0: off when the rotation check is off)."""
        return 0.0 if self.rotation <= 0 else max(self.distance, grip_distance * self.rotation)


@dataclass(frozen=True)
class HoldReference:
    """The held object's grips as they must stay: ``T_left_right`` (4, 4) and, per watched
    gripper side, (position [%], gripping) at the reference time."""

    T_left_right: np.ndarray
    grippers: Mapping[str, Tuple[float, bool]] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "T_left_right", check_transform(self.T_left_right, "T_left_right"))


class HoldWatch:
    """The relative-pose and slip check while both grippers hold the object.

    Args:
        fk: :data:`ForwardKinematics` of the model the controller plans with (use a model of
            its own: the watch runs in the watchdog thread).
        read_arms: :data:`ArmReader`: both arms' measured angles from ONE joint-state message,
            so the two poses are of the same instant.
        tolerances: :class:`HoldTolerances`.
        grippers: {side: reader with ``position()`` [%] and ``gripping()``} of the grippers
            watched for slip (the main watches both, the auxiliary its own).
    """

    def __init__(self, fk: ForwardKinematics, read_arms: ArmReader, tolerances: HoldTolerances,
                 grippers: Optional[Mapping[str, object]] = None):
        self.fk = fk
        self.read_arms = read_arms
        self.tolerances = tolerances
        self.grippers = dict(grippers or {})
        for side in self.grippers:
            if side not in SIDES:
                raise ValueError(f"gripper sides must be in {SIDES}, got {side!r}")
        self.reference: Optional[HoldReference] = None

    # ---- reference
    def measure(self) -> np.ndarray:
        """T_left_right (4, 4) now, from the measured joint angles."""
        q_left, q_right = self.read_arms()
        return relative_pose(self.fk("left", q_left), self.fk("right", q_right))

    def gripper_states(self) -> Dict[str, Tuple[float, bool]]:
        """{side: (position [%], gripping)} of the watched grippers now."""
        return {side: (float(g.position()), bool(g.gripping())) for side, g in self.grippers.items()}

    def capture(self) -> HoldReference:
        """Take the reference now (the grippers just closed, or a release starts from here)."""
        self.reference = HoldReference(self.measure(), self.gripper_states())
        return self.reference

    def set_reference(self, T_left_right) -> HoldReference:
        """Use a relative pose measured elsewhere (M1's, measured by the main at the grasp); the
        grippers' reference is their state now."""
        self.reference = HoldReference(T_left_right, self.gripper_states())
        return self.reference

    def clear(self) -> None:
        """Nothing is held (the grippers opened)."""
        self.reference = None

    @property
    def active(self) -> bool:
        return self.reference is not None

    # ---- the check
    def deviation(self) -> Tuple[float, float, float]:
        """(gripper distance change [m], relative displacement [m], relative rotation [rad])
        from the reference now; zeros without one."""
        ref = self.reference
        if ref is None:
            return 0.0, 0.0, 0.0
        T = self.measure()
        d, a = pose_deviation(ref.T_left_right, T)
        return distance_change(ref.T_left_right, T), d, a

    def check(self) -> Optional[Fault]:
        """The breach or slip found now, or None (also None without a reference)."""
        ref = self.reference
        if ref is None:
            return None
        tol = self.tolerances
        if tol.distance > 0 or tol.rotation > 0:
            change, moved, angle = self.deviation()
            allowed = tol.displacement(float(np.linalg.norm(ref.T_left_right[:3, 3])))
            if tol.distance > 0 and abs(change) > tol.distance:
                what = "grew" if change > 0 else "shrank"
                return Fault(Failure.HOLD_BREACH,
                             f"the gripper distance {what} {1000 * abs(change):.1f} mm while holding "
                             f"(tolerance {1000 * tol.distance:.1f} mm): both arms stopped")
            if tol.rotation > 0 and angle > tol.rotation:
                return Fault(Failure.HOLD_BREACH,
                             f"the grippers rotated {math.degrees(angle):.2f} deg relative to each other while "
                             f"holding (tolerance {math.degrees(tol.rotation):.2f} deg): both arms stopped")
            if allowed > 0 and moved > allowed:
                return Fault(Failure.HOLD_BREACH,
                             f"the grippers moved {1000 * moved:.1f} mm relative to each other while holding "
                             f"(tolerance {1000 * allowed:.1f} mm: the object would tilt in the grips by more "
                             f"than {math.degrees(tol.rotation):.2f} deg): both arms stopped")
        return self._slip(ref)

    def _slip(self, ref: HoldReference) -> Optional[Fault]:
        for side, (p0, gripping0) in ref.grippers.items():
            g = self.grippers.get(side)
            if g is None or not gripping0:
                continue
            p = float(g.position())
            if not g.gripping():
                return Fault(Failure.SLIP, f"the {side} gripper lost its grip while holding (gripping dropped, "
                                           f"fingers at {p:.1f} %, {p0:.1f} % at the grasp): both arms stopped")
            if self.tolerances.slip > 0 and abs(p - p0) > self.tolerances.slip:
                return Fault(Failure.SLIP, f"the {side} gripper's fingers moved {p - p0:+.1f} % of the stroke while "
                                           f"holding (tolerance {self.tolerances.slip:.1f} %): the object slips; "
                                           "both arms stopped")
        return None


class MotionWatch:
    """The check ``() -> Fault or None`` that an arm moves when its plan moves it.

    The plan's displacement P(tau) = max over joints |q_plan(tau) - q_plan(0)| and its running
    maximum are compared with the measured displacement M = the largest max-joint distance of a
    measured sample from the arm's position when the watch was built (the phase start; the arm
    stands there within start_position_tolerance, so the plan's first point is no reference for
    small motions). With the measurement taken ``age`` s ago (the limb's joint-state age), the
    arm must have moved at least half of ``distance`` once max P(tau <= now - age - lag) >=
    ``distance``: an arm that merely lags (a streaming loop's stall, servo lag, up to ``lag``)
    has moved by then, one that ignores its commands has not moved at all.

    Args:
        limb: reader with ``side``, ``joint_positions()`` (7,) [rad], ``joint_state_age()`` [s].
        times (N,) [s from ``start``], positions (N, 7) [rad]: the arm's planned trajectory.
        start: the trajectory's start [s] on ``clock``.
        clock: ``now()`` [s].
        distance: planned displacement that must show [rad] (0: off).
        lag: how long the arm may lag its plan [s].
    """

    def __init__(self, limb, times, positions, start: float, clock, distance: float, lag: float):
        self.limb = limb
        self.times = np.asarray(times, dtype=float)
        positions = np.asarray(positions, dtype=float)
        self.positions = positions
        self.start = float(start)
        self.clock = clock
        self.distance = check_non_negative(distance, "distance")
        self.lag = check_non_negative(lag, "lag")
        self._planned = np.maximum.accumulate(np.max(np.abs(positions - positions[0]), axis=1))
        self._origin = np.asarray(limb.joint_positions(), dtype=float)
        self.moved = 0.0  # the largest measured displacement so far [rad]

    def planned(self, tau: float) -> float:
        """The largest planned displacement up to ``tau`` s into the trajectory [rad]."""
        if tau <= self.times[0]:
            return 0.0
        i = int(np.searchsorted(self.times, tau, side="right")) - 1
        if i >= len(self.times) - 1:
            return float(self._planned[-1])
        q = np.array([np.interp(tau, self.times, self.positions[:, j]) for j in range(self.positions.shape[1])])
        return max(float(self._planned[i]), float(np.max(np.abs(q - self.positions[0]))))

    def __call__(self) -> Optional[Fault]:
        if self.distance <= 0 or self.moved >= 0.5 * self.distance:
            return None  # off, or the arm has moved: it obeys (the rest is tracking_tolerance's); ~1 us per check
        q = np.asarray(self.limb.joint_positions(), dtype=float)
        self.moved = max(self.moved, float(np.max(np.abs(q - self._origin))))
        tau = self.clock.now() - self.start - max(float(self.limb.joint_state_age()), 0.0) - self.lag
        planned = self.planned(tau)
        if planned < self.distance or self.moved >= 0.5 * self.distance:
            return None
        return Fault(Failure.TRACKING,
                     f"the {self.limb.side} arm does not move: its plan moved it {planned:.3f} rad by "
                     f"t = {tau:.2f} s, it moved {self.moved:.3f} rad {self.lag:.2f} s later (at least "
                     f"{0.5 * self.distance:.3f} rad expected): it ignores its commands or is blocked; "
                     "both arms stopped")


@dataclass(frozen=True)
class ControllerStatus:
    """What a controller's heartbeat says: the running phase ('' idle), its M1 sequence (0 idle)
    and whether it moves the held object; ``task``: the main's motion ('grasp', 'release',
    'move_to_start'; '' idle: also between the phases of a goal it is not idle); ``peer_lost``:
    the auxiliary's report that its main fell silent while busy ('' none; kept until the next M1
    it accepts, so a restarted main can read what was interrupted)."""

    phase: str = ""
    motion_sequence: int = 0
    holding: bool = False
    task: str = ""
    peer_lost: str = ""

    @property
    def busy(self) -> bool:
        """Running a phase or a task."""
        return bool(self.phase or self.task)

    def describe(self) -> str:
        """``grasp goal, phase release (sequence 12)`` and the like ('' when idle)."""
        parts = [f"{self.task} {'goal' if self.task == 'grasp' else 'call'}"] if self.task else []
        if self.phase:
            parts.append(f"phase {self.phase} (sequence {self.motion_sequence})")
        return ", ".join(parts)


class PeerLossMonitor:
    """The other controller falling silent while it was busy, reported once.

    :meth:`poll` (a timer of the node, every heartbeat period) looks at ``peer``: silent beyond
    its timeout while its last heartbeat said it ran a task or a phase (or while this controller
    runs one, ``own()``), it returns the report once and keeps it in :attr:`lost` until
    :meth:`clear`; a peer that beats again re-arms it. A peer that was idle when it fell silent
    (a normal shutdown, not started yet) is not a loss.

    Args:
        peer: :class:`PeerWatch` of the other controller.
        own: () -> this controller's :class:`ControllerStatus` (None: not considered).
    """

    def __init__(self, peer: "PeerWatch", own: Optional[Callable[[], "ControllerStatus"]] = None):
        self.peer = peer
        self.own = own
        self.lost = ""
        self._armed = True

    def poll(self) -> Optional[str]:
        """The report when the peer was just found lost, else None."""
        fault = self.peer.check()
        if fault is None:
            self._armed = True
            return None
        if not self._armed:
            return None
        theirs = self.peer.status or ControllerStatus()
        mine = self.own() if self.own is not None else ControllerStatus()
        if not (theirs.busy or mine.busy):
            return None
        self._armed = False
        silent = self.peer.silent_for()
        what = theirs.describe() or "idle"
        self.lost = (f"the {self.peer.name} fell silent during its {what} (no heartbeat for {silent:.2f} s, "
                     f"limit {self.peer.timeout:.2f} s)" + (f" while this controller ran {mine.describe()}"
                                                            if mine.busy else ""))
        return self.lost

    def clear(self) -> None:
        """A new phase was accepted: what was lost is history."""
        self.lost = ""


def interrupted_goal_report(aux_status: Optional["ControllerStatus"]) -> str:
    """What a (re)started main says about its predecessor from the auxiliary's heartbeat: '' when
    nothing was interrupted (or no heartbeat is known)."""
    if aux_status is None or not aux_status.peer_lost:
        return ""
    return (f"the previous main controller died mid-goal, its goal was interrupted: the auxiliary controller "
            f"reports: {aux_status.peer_lost}")


class WallClock:
    """Monotonic wall time [s] for receipt times: a jump of ROS time (a bag loop, a simulation
    that restarts its clock) neither silences a peer nor blinds the watch for the jump's length."""

    @staticmethod
    def now() -> float:
        return time.monotonic()


class PeerWatch:
    """The other controller's heartbeat, as seen here.

    Args:
        name: the peer, for messages ("auxiliary controller").
        timeout: silence that counts as gone [s] (0: never).
        clock: ``now()`` [s] of the receipt times (the nodes: :class:`WallClock`).
    """

    def __init__(self, name: str, timeout: float, clock):
        self.name = name
        self.timeout = check_non_negative(timeout, "timeout")
        self.clock = clock
        self.last: Optional[float] = None
        self.status: Optional[ControllerStatus] = None
        self.count = 0

    def beat(self, status: Optional[ControllerStatus] = None) -> None:
        """A heartbeat (or any other sign of life, e.g. an M1) arrived now."""
        self.last = self.clock.now()
        self.count += 1
        if status is not None:
            self.status = status

    def silent_for(self) -> float:
        """Seconds since the last sign of life (inf: none yet)."""
        return math.inf if self.last is None else self.clock.now() - self.last

    def check(self) -> Optional[Fault]:
        """PEER_SILENT when the peer has been silent longer than ``timeout``."""
        if self.timeout <= 0:
            return None
        silent = self.silent_for()
        if silent <= self.timeout:
            return None
        heard = "never heard" if math.isinf(silent) else f"no heartbeat for {silent:.2f} s"
        return Fault(Failure.PEER_SILENT, f"the {self.name} is silent ({heard}, limit {self.timeout:.2f} s): "
                                          "arm stopped")


def robot_state_fault(state) -> Optional[Fault]:
    """ESTOP / DISABLED from a robot/state message (baxter_core_msgs/AssemblyState, read by
    attribute), None when it is enabled and not stopped or when no state is known (None).

    A non-fatal ``error`` with ``enabled`` true is not a fault (the SDK allows both at once)."""
    if state is None:
        return None
    if state.stopped:
        button = _ESTOP_BUTTON.get(int(state.estop_button), str(state.estop_button))
        source = _ESTOP_SOURCE.get(int(state.estop_source), str(state.estop_source))
        return Fault(Failure.ESTOP, f"the robot is e-stopped (button {button}, source {source}): arms stopped; "
                                    "release the button, reset and enable the robot")
    if not state.enabled:
        return Fault(Failure.DISABLED, "the robot is disabled: enable it (robot/set_super_enable)")
    return None
