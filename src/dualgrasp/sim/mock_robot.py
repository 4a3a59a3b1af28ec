"""Kinematic Baxter simulation behind the mock_baxter node (pure: no rospy, time injected).

Every class here takes the current time ``now`` (seconds, any monotonic clock) as an argument,
so the behaviour is tested without a ROS master. The node ``scripts/mock_baxter_node`` only
converts messages and calls these classes.

What is simulated (the topic-level behaviour of the real robot, see baxter-sdk-facts.md):

- :class:`ArmSim`: 7 joints in SDK order (s0 s1 e0 e1 w0 w1 w2, rad) that move towards the last
  position command at no more than ``velocity_limit * speed_ratio`` (rad/s, per joint). A command
  is valid for ``command_timeout`` seconds after it arrived; after that the arm holds its current
  angles, like the real robot (which wants commands faster than 5 Hz, and on a timeout returns to
  position mode holding the current angles: Arm_Control_Modes wiki). Targets outside the joint
  limits are clipped. With :class:`~dualgrasp.sim.errors.JointDynamics` (an error profile) the
  servo reference is also acceleration-limited and the joints follow it plus a steady-state error
  (gravity sag) with a first-order lag; without, the arm is exactly where the reference is. So
  with dynamics a timeout sags a loaded arm once more: its reference becomes the measured angles,
  which rest the steady-state error below the command it stood under (as does a stop, an
  e-stop or a disable: :meth:`ArmSim.hold`).
- The true robot (issue 15, :mod:`dualgrasp.sim.errors`): :class:`MockBaxter` given an
  :class:`~dualgrasp.sim.errors.TrueRobot` integrates the true joint motion (lag, acceleration
  limit, gravity/payload sag), applies pad compression and position noise to the grippers, and
  answers :meth:`MockBaxter.true_pose` (the gripper and camera poses as they really are, which
  differ from the URDF's by the sampled mount, joint-zero and camera errors). The joint states it
  reports are the encoder angles (see :mod:`dualgrasp.sim.errors`); only the truth API shows the
  true poses.
- :class:`GripperSim`: an electric gripper, position in percent (0 closed, 100 open),
  calibration, go/grip/release/stop at a finite speed, ``gripping`` when the fingers close on an
  object whose width the simulated world gives (``set_object_width``), ``missed`` when a closing
  command ends fully closed on nothing.
- :class:`RobotEnableState`: enable/disable/reset/stop and the e-stop (AssemblyState fields).
- :class:`FaultConfig` / :class:`FaultInjector`: seeded fault decisions (IK failures, dropped,
  delayed or stopped joint states, an arm that ignores commands, a gripper that misses, e-stop,
  a gripper whose object slips after it gripped for a while, a gripper whose calibration ends in
  an error, camera closes and opens the robot ignores, a workstation clock offset);
  :meth:`MockBaxter.inject_slip` and :meth:`MockBaxter.press_estop` inject a slip or an e-stop at
  once, :meth:`MockBaxter.set_faults` replaces the fault settings (the node's runtime topics).
- :func:`solve_ik_request`: the SolvePositionIK seed-mode and result_type rules around any IK
  solver (the node passes :meth:`dualgrasp.robot.kinematics.RobotModel.ik`).
- :class:`MockBaxter`: both arms, both grippers, enable state and faults together.
"""
from __future__ import annotations

import collections
import json
import math
from dataclasses import dataclass
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

from dualgrasp.robot.spec import (CAMERAS, ESTOP_BUTTON_PRESSED, ESTOP_BUTTON_RELEASED, ESTOP_BUTTON_UNKNOWN,
                                  ESTOP_BUTTON_UNPRESSED, ESTOP_SOURCE_BRAIN,
                                  ESTOP_SOURCE_NONE, ESTOP_SOURCE_USER, FINGER_TRAVEL_M, POSITION_MODE,
                                  RAW_POSITION_MODE, RESULT_INVALID, SEED_AUTO, SEED_CURRENT, SEED_USER, SIDES,
                                  arm_joint_names, check_side, finger_joint_names)
from dualgrasp.config import check_keys, dataclass_from_mapping, dataclass_keys, deep_merge, shipped_config
from dualgrasp.errors import ConfigError
from dualgrasp.sim.errors import ErrorProfile, JointDynamics, PadErrors, TrueRobot, load_profile
from dualgrasp.validation import (check_finite_array, check_finite_scalar, check_non_negative, check_positive,
                                  check_vector)

__all__ = [
    "Outcome",
    "ArmSim",
    "GripperSim",
    "RobotEnableState",
    "FaultConfig",
    "FaultInjector",
    "DelayLine",
    "solve_ik_request",
    "twist_from_poses",
    "ArmSpec",
    "MockConfig",
    "MockSettings",
    "MockBaxter",
    "MOCK_CONFIG",
    "TRUTH_FRAMES",
]


IK_BASE_FRAMES = ("", "base", "/base")
#: The shipped file documenting the mock's settings and holding their values.
MOCK_CONFIG = "mock_baxter.yaml"


def _shipped_mock() -> dict:
    return shipped_config(MOCK_CONFIG)


@dataclass(frozen=True)
class Outcome:
    """Whether a command was taken; ``reason`` says why not (or what was changed, e.g. clipped)."""

    accepted: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.accepted


# --------------------------------------------------------------------------------------------
# Arm
# --------------------------------------------------------------------------------------------
class ArmSim:
    """Position-controlled kinematic arm with velocity limits and a command timeout.

    Args:
        side: 'left' or 'right'.
        lower, upper: joint limits (7,), rad.
        velocity: joint velocity limits (7,), rad/s.
        q0: initial joint angles (7,), rad (default: zeros, clipped to the limits).
        speed_ratio: fraction of the velocity limit used in position mode, 0..1.
        command_timeout: seconds a command stays valid after it arrived.
        (The mock's values of both are in config/mock_baxter.yaml: :class:`MockConfig`.)
        dynamics: the servo's lag and acceleration limit (an error profile's); None: the ideal
            arm, which is exactly at its velocity-limited reference.
    """

    #: Longest integration sub-step of the joint dynamics [s] (the acceleration limiter and the
    #: lag are integrated on it; both are exact for any step, so one 10 ms step of the node is one
    #: sub-step: cheap on a shared CPU).
    MAX_SUBSTEP_S = 0.01

    def __init__(self, side, lower, upper, velocity, q0=None, *, speed_ratio: float, command_timeout: float,
                 dynamics: Optional[JointDynamics] = None):
        self.side = check_side(side)
        self.names = arm_joint_names(side)
        self.lower = check_finite_array(lower, "lower", shape=(7,))
        self.upper = check_finite_array(upper, "upper", shape=(7,))
        self.velocity_limit = check_finite_array(velocity, "velocity", shape=(7,))
        if np.any(self.lower > self.upper):
            raise ValueError("lower joint limits must not exceed upper limits")
        if np.any(self.velocity_limit <= 0):
            raise ValueError(f"velocity limits must be > 0, got {self.velocity_limit}")
        q0 = np.zeros(7) if q0 is None else check_finite_array(q0, "q0", shape=(7,))
        self._q = np.clip(q0, self.lower, self.upper)
        self._velocity = np.zeros(7)
        self._target: Optional[np.ndarray] = None
        self._command_time = -math.inf
        self._last_step: Optional[float] = None
        self._stepped: Optional[Tuple[float, np.ndarray]] = None  # (time, angles) of the last step
        self.dynamics = dynamics
        self._ref = self._q.copy()            # servo reference (dynamics only) [rad]
        self._ref_velocity = np.zeros(7)      # its rate [rad/s]
        self._steady_state_error = np.zeros(7)
        self.speed_ratio = self.command_timeout = math.nan
        self.set_speed_ratio(speed_ratio)
        self.set_command_timeout(command_timeout)

    @property
    def q(self) -> np.ndarray:
        """Current joint angles (7,), rad, SDK order."""
        return self._q.copy()

    @property
    def velocity(self) -> np.ndarray:
        """Joint velocities (7,) [rad/s] over the last step: from the angles at the step before to
        now, whatever commands arrived in between (each integrates the arm up to its arrival)."""
        return self._velocity.copy()

    @property
    def target(self) -> Optional[np.ndarray]:
        """The active (not yet timed out) commanded position (7,), or None when holding."""
        return None if self._target is None else self._target.copy()

    @property
    def reference(self) -> np.ndarray:
        """The servo's reference (7,) [rad]: where the ideal arm is; with dynamics the
        acceleration-limited setpoint the joints lag behind."""
        return (self._q if self.dynamics is None else self._ref).copy()

    @property
    def steady_state_error(self) -> np.ndarray:
        """The steady-state error (7,) [rad] the joints settle at, relative to the reference."""
        return self._steady_state_error.copy()

    def set_steady_state_error(self, error) -> None:
        """Set the steady-state error (7,) [rad] (e.g. the gravity sag at the current pose); it
        acts only with dynamics (the ideal arm has none)."""
        self._steady_state_error = check_finite_array(error, "steady-state error", shape=(7,)).copy()

    def set_speed_ratio(self, ratio: float) -> float:
        """Set the position-mode speed ratio (clipped to 0..1); returns the value used."""
        self.speed_ratio = float(np.clip(check_finite_scalar(ratio, "speed_ratio"), 0.0, 1.0))
        return self.speed_ratio

    def set_command_timeout(self, timeout: float) -> float:
        """Set how long a command stays valid, s (> 0); returns it."""
        self.command_timeout = check_positive(timeout, "command_timeout")
        return self.command_timeout

    def command(self, names: Sequence[str], positions: Sequence[float], mode: int, now: float) -> Outcome:
        """Take a JointCommand received at ``now`` (s).

        Only POSITION_MODE and RAW_POSITION_MODE are simulated (both move the same way here).
        Joints not named keep their previous target (or hold). Unknown names, length mismatch or
        non-finite values reject the whole message. Out-of-limit values are clipped; the
        returned reason then names the clipped joints.
        """
        if mode not in (POSITION_MODE, RAW_POSITION_MODE):
            return Outcome(False, f"mode {mode} is not simulated (only POSITION_MODE=1 and RAW_POSITION_MODE=4)")
        names = list(names)
        if len(names) != len(positions):
            return Outcome(False, f"{len(names)} names but {len(positions)} positions")
        unknown = [n for n in names if n not in self.names]
        if unknown:
            return Outcome(False, f"unknown joint names for the {self.side} arm: {unknown}")
        values = np.asarray(positions, dtype=float)
        if not np.all(np.isfinite(values)):
            return Outcome(False, "command contains NaN or infinite positions")
        self._integrate_until(now)
        target = self.reference if self._target is None else self._target.copy()
        for name, value in zip(names, values):
            target[self.names.index(name)] = value
        clipped = np.clip(target, self.lower, self.upper)
        changed = [self.names[i] for i in np.flatnonzero(np.abs(clipped - target) > 0)]
        self._target = clipped
        self._command_time = float(now)
        return Outcome(True, f"clipped to joint limits: {changed}" if changed else "")

    def hold(self) -> None:
        """Drop the active command: the arm holds its current angles (with dynamics its joints
        then settle their steady-state error below them)."""
        self._hold_current()

    def _hold_current(self) -> None:
        """What the robot does when a command times out or it stops: it holds the measured angles.
        The reference restarts from them; a moving reference keeps its velocity and brakes at the
        acceleration limit (a servo cannot stop at once), an arm at rest stays there."""
        self._target = None
        self._ref = self._q.copy()

    def rebase(self, now: float) -> None:
        """The clock jumped back to ``now`` (simulated time restarted): the arm holds where it is
        (its command was timed on the other clock) and integrates from ``now`` on."""
        self._hold_current()
        self._velocity = np.zeros(7)
        self._last_step = float(now)
        self._stepped = (float(now), self._q.copy())

    def step(self, now: float) -> None:
        """Advance the arm to time ``now`` (s)."""
        self._integrate_until(now)
        before = self._stepped
        if before is not None and now > before[0]:
            self._velocity = (self._q - before[1]) / (now - before[0])
        elif before is None:
            self._velocity = np.zeros(7)
        if before is None or now > before[0]:
            self._stepped = (float(now), self._q.copy())

    def _integrate_until(self, now: float) -> None:
        now = float(now)
        if self._last_step is None:
            self._last_step = now
            return
        if now <= self._last_step:
            return
        if self.dynamics is not None:
            self._integrate_dynamics_until(now)
            return
        if self._target is not None:
            # A command counts only until its timeout: move for the part of the interval in which
            # it was valid, then hold (and forget it).
            valid_until = self._command_time + self.command_timeout
            dt = min(now, valid_until) - self._last_step
            if dt > 0:
                max_step = self.velocity_limit * self.speed_ratio * dt
                self._q = self._q + np.clip(self._target - self._q, -max_step, max_step)
            if now >= valid_until:
                self._target = None
        self._last_step = now

    # -- joint dynamics (error profiles) --------------------------------------------------------
    def _integrate_dynamics_until(self, now: float) -> None:
        """As the ideal arm (the command is valid until its timeout, then the arm holds its
        current angles), but the reference is acceleration-limited and the joints lag behind it."""
        t = self._last_step
        if self._target is not None:
            valid_until = self._command_time + self.command_timeout
            t_move = min(now, valid_until)
            if t_move > t:
                self._advance(t_move - t, self._target)
                t = t_move
            if now >= valid_until:
                self._hold_current()
        if now > t:
            self._advance(now - t, None)
        self._last_step = now

    def _advance(self, duration: float, target: Optional[np.ndarray]) -> None:
        n = max(1, int(math.ceil(duration / self.MAX_SUBSTEP_S - 1e-9)))
        h = duration / n
        tau = self.dynamics.lag_time_constant_s
        follow = 1.0 if tau == 0 else 1.0 - math.exp(-h / tau)  # exact first-order lag over h
        for _ in range(n):
            self._reference_step(target, h)
            goal = self._ref + self._steady_state_error
            self._q = self._q + follow * (goal - self._q)

    def _reference_step(self, target: Optional[np.ndarray], h: float) -> None:
        """One step of the servo reference: towards ``target`` at the velocity limit, braking in
        time to stop on it; with no target it brakes to a stop.

        Braking is exact in discrete time: the speed u' towards the target after a step of h is
        the largest with u'^2 / (2 a) <= the error left after the step, e - (u + u') h / 2 (a
        quadratic in u'), so the reference never runs past the target nor brakes harder than a.
        """
        acc = self.dynamics.acceleration_limit_rad_s2
        v_max = self.velocity_limit * self.speed_ratio
        if acc is None:  # velocity limit only (an ideal reference)
            if target is not None:
                self._ref = self._ref + np.clip(target - self._ref, -v_max * h, v_max * h)
            return
        v = self._ref_velocity
        dv = acc * h
        if target is None:
            v_new = v - np.minimum(np.maximum(v, -dv), dv)  # (np.clip is slow on small arrays)
            self._ref = self._ref + 0.5 * (v + v_new) * h
            self._ref_velocity = v_new
            return
        err = target - self._ref
        sign = np.where(err >= 0, 1.0, -1.0)
        e, u = np.abs(err), v * sign  # distance to go and the speed towards the target
        disc = 0.25 * h * h + (2.0 / acc) * (e - 0.5 * u * h)
        u_brake = acc * (np.sqrt(np.maximum(disc, 0.0)) - 0.5 * h)
        u_new = np.minimum(np.maximum(np.minimum(v_max, u_brake), u - dv), u + dv)
        travel = 0.5 * (u + u_new) * h
        arrive = (travel >= e) | ((e <= 0.5 * acc * h * h) & (np.abs(u) <= dv))
        self._ref = np.where(arrive, target, self._ref + sign * travel)
        self._ref_velocity = np.where(arrive, 0.0, sign * u_new)


# --------------------------------------------------------------------------------------------
# Gripper
# --------------------------------------------------------------------------------------------
class GripperSim:
    """Electric gripper: position 0 (closed) .. 100 (open) percent.

    Args:
        speed_pct_per_s: finger speed in percent of the stroke per second (> 0).
        calibration_s: how long calibration takes, s.
        min_gap_m, max_gap_m: distance between the finger pads at position 0 and 100, m.
        hardware_id: the id reported in state and properties.
        (The mock's values are in config/mock_baxter.yaml: :meth:`from_config`.)
        pad: pad errors (an error profile's): a grip that stops on an object squeezes the pads
            (the position ends below the contact position by the compression of both pads), and a
            move that ends without contact ends off its target by the position noise. None: exact.
    """

    def __init__(self, *, speed_pct_per_s: float, calibration_s: float, min_gap_m: float, max_gap_m: float,
                 hardware_id: int, pad: Optional[PadErrors] = None):
        self.speed = check_positive(speed_pct_per_s, "speed_pct_per_s")
        self.calibration_s = check_positive(calibration_s, "calibration_s")
        self.min_gap_m = check_finite_scalar(min_gap_m, "min_gap_m")
        self.max_gap_m = check_finite_scalar(max_gap_m, "max_gap_m")
        if not 0.0 <= self.min_gap_m < self.max_gap_m:
            raise ValueError(f"need 0 <= min_gap_m < max_gap_m, got {self.min_gap_m}, {self.max_gap_m}")
        self.hardware_id = int(hardware_id)
        self.pad = pad
        self.position = 100.0
        self.calibrated = False
        self.moving = False
        self.gripping = False
        self.missed = False
        self.error = False
        self.ignore_object = False  # fault: the fingers pass through the object (grip misses)
        self.calibration_fails = False  # fault: calibration ends in an error instead of calibrated
        self.last_command = ""
        self.last_sender = ""
        self.last_sequence = 0
        self._target: Optional[float] = None
        self._calibration_end: Optional[float] = None
        self._object_width: Optional[float] = None
        self._last_step: Optional[float] = None

    @classmethod
    def from_config(cls, config: "MockConfig", side: str, pad: Optional[PadErrors] = None) -> "GripperSim":
        """The gripper of ``side`` as :class:`MockConfig` describes it (calibrated when
        ``start_calibrated``, holding the configured object width), with optional pad errors."""
        g = cls(speed_pct_per_s=config.gripper_speed_pct_per_s, calibration_s=config.gripper_calibration_s,
                min_gap_m=config.gripper_min_gap_m, max_gap_m=config.gripper_max_gap_m,
                hardware_id=config.gripper_ids[check_side(side)], pad=pad)
        g.calibrated = bool(config.start_calibrated)
        g.set_object_width(config.object_widths[side])
        return g

    # -- world ---------------------------------------------------------------------------------
    def set_object_width(self, width_m: Optional[float]) -> None:
        """Tell the gripper an object of ``width_m`` (m) is between the fingers; None or <= 0: none."""
        if width_m is None:
            self._object_width = None
            return
        w = check_finite_scalar(width_m, "object width")
        self._object_width = w if w > 0 else None

    @property
    def object_width(self) -> Optional[float]:
        return self._object_width

    def position_for_gap(self, gap_m: float) -> float:
        """Percent position at which the finger pads are ``gap_m`` apart (clipped to 0..100)."""
        p = 100.0 * (check_finite_scalar(gap_m, "gap_m") - self.min_gap_m) / (self.max_gap_m - self.min_gap_m)
        return float(np.clip(p, 0.0, 100.0))

    def finger_positions(self) -> Tuple[float, float]:
        """(l_finger, r_finger) prismatic joint positions, m: +travel*p/100 and its mirror."""
        x = FINGER_TRAVEL_M * self.position / 100.0
        return x, -x

    @property
    def ready(self) -> bool:
        return self.calibrated and not self.error and self._calibration_end is None

    # -- commands ------------------------------------------------------------------------------
    def command(self, command: str, args: str, now: float, sender: str = "", sequence: int = 0) -> Outcome:
        """Apply an EndEffectorCommand string (``calibrate``, ``go``, ``grip``, ``release``,
        ``stop``, ``clear_calibration``, ``reset``, ``reboot``, ``configure``, ``no_op``) at ``now``.

        ``go`` takes JSON args ``{"position": p}`` (percent, clipped to 0..100). Position commands
        (go/grip/release) before calibration are refused, as on the real robot.
        """
        self.step(now)
        if command == "calibrate":
            self._calibration_end = float(now) + self.calibration_s
            self._target = None
            self.moving, self.gripping, self.missed, self.error = True, False, False, False
        elif command in ("go", "grip", "release"):
            if not self.calibrated or self._calibration_end is not None:
                return Outcome(False, f"gripper not calibrated: '{command}' refused (send calibrate first)")
            if command == "go":
                try:
                    target = float(json.loads(args or "{}")["position"])
                except (ValueError, KeyError, TypeError) as exc:
                    return Outcome(False, f"go needs args {{\"position\": 0..100}}, got {args!r} ({exc})")
                if not math.isfinite(target):
                    return Outcome(False, f"go position must be finite, got {target}")
                target = float(np.clip(target, 0.0, 100.0))
            else:
                target = 0.0 if command == "grip" else 100.0
            self._target = target
            self.moving = abs(target - self.position) > 0.0
            if target > self.position:
                self.gripping = False
            self.missed = False
            self._settle_if_blocked()
        elif command == "stop":
            self._target = None
            self.moving = False
        elif command in ("clear_calibration", "reboot"):
            self.calibrated = False
            self._calibration_end = None
            self._target = None
            self.moving = False
        elif command == "reset":
            self.error = False
        elif command in ("configure", "no_op", "set", "prepare_to_grip"):
            pass
        else:
            return Outcome(False, f"unknown gripper command {command!r}")
        self.last_command, self.last_sender, self.last_sequence = command, sender, int(sequence)
        return Outcome(True)

    def slip(self, pct: float) -> bool:
        """Fault: the gripped object slides out between the fingers: they close ``pct`` percent
        further and the gripper no longer reports gripping (``missed`` once fully closed).
        Returns whether it was gripping (nothing happens otherwise)."""
        if not self.gripping:
            return False
        self.position = max(0.0, self.position - check_positive(pct, "pct"))
        self.gripping = False
        self.missed = self.position <= 0.0
        return True

    def rebase(self, now: float) -> None:
        """The clock jumped back to ``now``: motion and calibration go on from ``now``."""
        if self._calibration_end is not None and self._last_step is not None:
            self._calibration_end = float(now) + max(0.0, self._calibration_end - self._last_step)
        self._last_step = float(now)

    def halt(self) -> None:
        """Stop any motion (robot disabled or stopped); calibration in progress is abandoned."""
        self._target = None
        self.moving = False
        if self._calibration_end is not None:
            self._calibration_end = None

    def step(self, now: float) -> None:
        """Advance fingers and calibration to ``now`` (s)."""
        now = float(now)
        dt = 0.0 if self._last_step is None else max(0.0, now - self._last_step)
        self._last_step = now if self._last_step is None else max(self._last_step, now)
        if self._calibration_end is not None:
            if now >= self._calibration_end:
                self._calibration_end = None
                self.moving = False
                if self.calibration_fails:  # a motor fault: the error flag, not calibrated
                    self.error = True
                    return
                self.calibrated = True
                self.position = 100.0  # calibration ends fully open
            return
        if self._target is None:
            return
        limit = self._contact_position()
        goal = self._target if limit is None or self._target >= self.position else max(self._target, limit)
        delta = float(np.clip(goal - self.position, -self.speed * dt, self.speed * dt))
        self.position += delta
        if abs(goal - self.position) <= 1e-9:
            self.position = goal
            contact = goal != self._target
            self._finish(contact=contact)
            self._apply_pad_errors(contact)

    def _apply_pad_errors(self, contact: bool) -> None:
        """Where a finished move really ends: squeezed into the object on contact, off its target
        by the position noise otherwise (no change without pad errors)."""
        if self.pad is None:
            return
        if contact:
            squeeze_pct = 100.0 * 2.0 * self.pad.compression_m() / (self.max_gap_m - self.min_gap_m)
            self.position = max(0.0, self.position - squeeze_pct)
        else:
            self.position = float(np.clip(self.position + self.pad.position_noise_pct(), 0.0, 100.0))

    def _contact_position(self) -> Optional[float]:
        if self._object_width is None or self.ignore_object:
            return None
        return self.position_for_gap(self._object_width)

    def _settle_if_blocked(self) -> None:
        # Already closed on the object and commanded to close further: gripping stays, no motion.
        limit = self._contact_position()
        if limit is not None and self._target < self.position and self.position <= limit + 1e-9:
            self._finish(contact=True)

    def _finish(self, contact: bool) -> None:
        self.moving = False
        self.gripping = contact
        # Closing all the way with nothing between the fingers is a missed grip.
        self.missed = (not contact) and self._target is not None and self._target <= 0.0
        self._target = None


# --------------------------------------------------------------------------------------------
# Enable state
# --------------------------------------------------------------------------------------------
class RobotEnableState:
    """The robot's enable / stop / e-stop state as reported in AssemblyState."""

    def __init__(self, enabled: bool = True):
        self.enabled = bool(enabled)
        self.stopped = False
        self.error = False
        self.estop_button = ESTOP_BUTTON_UNPRESSED
        self.estop_source = ESTOP_SOURCE_NONE

    @property
    def ready(self) -> bool:
        return not self.stopped and not self.error

    @property
    def accepts_commands(self) -> bool:
        return self.enabled and not self.stopped

    def set_enable(self, enable: bool) -> Outcome:
        """Enable (refused while stopped: reset first) or disable."""
        if enable and self.stopped:
            return Outcome(False, "robot is stopped (e-stop): enable refused until /robot/set_super_reset")
        self.enabled = bool(enable)
        return Outcome(True)

    def reset(self) -> Outcome:
        """Clear stop and error; the robot stays disabled. Refused while the e-stop button is
        pressed, as on the real robot (baxter_interface: "Failed to Reset: E-Stop Engaged"): the
        button is released by hand first (:meth:`release_button`)."""
        if self.stopped and self.estop_button == ESTOP_BUTTON_PRESSED:
            return Outcome(False, "reset refused: the e-stop button is pressed (release it by hand first)")
        self.stopped = False
        self.error = False
        self.enabled = False
        self.estop_button = ESTOP_BUTTON_UNPRESSED
        self.estop_source = ESTOP_SOURCE_NONE
        return Outcome(True)

    def stop(self, source: int = ESTOP_SOURCE_BRAIN, button_pressed: bool = False) -> Outcome:
        """Stop the robot: the e-stop button when ``button_pressed`` (button PRESSED), else a
        software stop, which the real robot reports as button UNKNOWN (2: "S/W Stop was called")."""
        self.stopped = True
        self.enabled = False
        self.estop_source = int(source)
        self.estop_button = ESTOP_BUTTON_PRESSED if button_pressed else ESTOP_BUTTON_UNKNOWN
        return Outcome(True)

    def release_button(self) -> Outcome:
        """The operator twists the pressed e-stop button out: the robot reports RELEASED (3) and
        stays stopped until a reset."""
        if self.estop_button != ESTOP_BUTTON_PRESSED:
            return Outcome(False, "the e-stop button is not pressed")
        self.estop_button = ESTOP_BUTTON_RELEASED
        return Outcome(True)


# --------------------------------------------------------------------------------------------
# Faults
# --------------------------------------------------------------------------------------------
def _side_set(value, name: str) -> frozenset:
    if value in (None, "", "none"):
        return frozenset()
    if value == "both":
        return frozenset(SIDES)
    values = [value] if isinstance(value, str) else list(value)
    for v in values:
        if v not in SIDES:
            raise ValueError(f"{name} must be '', 'left', 'right', 'both' or a list of sides, got {value!r}")
    return frozenset(values)


def _flag(value, name: str) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    return value


def _probability(value, name: str) -> float:
    p = check_finite_scalar(value, name)
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {p}")
    return p


def _optional_time(value, name: str) -> Optional[float]:
    """Times where a negative value or None means 'never' (ROS params cannot hold None)."""
    if value is None:
        return None
    t = check_finite_scalar(value, name)
    return None if t < 0 else t


@dataclass(frozen=True)
class FaultConfig:
    """Fault injection settings (the fault keys of config/mock_baxter.yaml, which documents them
    and holds their values: build it with :meth:`from_dict`). Times in s, boxes in the base
    frame in m; ``None`` times mean never."""

    ik_failure_probability: float
    ik_fail_poses: Tuple[Tuple[np.ndarray, np.ndarray, frozenset], ...]
    joint_state_drop_probability: float
    joint_state_delay_s: float
    joint_states_stop_after_s: Optional[float]
    ignore_commands_arm: frozenset
    gripper_miss: frozenset
    estop_at_s: Optional[float]
    estop_release_after_s: Optional[float]
    gripper_slip: frozenset
    gripper_slip_after_s: float
    gripper_slip_pct: float
    gripper_calibration_fails: frozenset
    camera_close_ignored: bool
    camera_open_ignored: bool
    clock_offset_s: float
    seed: int

    @classmethod
    def keys(cls) -> List[str]:
        return dataclass_keys(cls)

    @classmethod
    def from_dict(cls, params: Optional[Mapping] = None, source: str = "") -> "FaultConfig":
        """From the fault keys of a parameter mapping, laid over config/mock_baxter.yaml's.

        ``ik_fail_poses`` is a list of ``{min: [x, y, z], max: [x, y, z], side: left|right|both}``
        boxes (side optional: both).

        Raises:
            ConfigError: unknown keys (catches typos) or invalid values, naming the key and ``source``.
        """
        given = check_keys(params, cls.keys(), source)
        p = deep_merge({k: v for k, v in _shipped_mock().items() if k in cls.keys()}, given)
        try:
            return cls(
                ik_failure_probability=_probability(p["ik_failure_probability"], "ik_failure_probability"),
                ik_fail_poses=_fail_boxes(p["ik_fail_poses"], source),
                joint_state_drop_probability=_probability(p["joint_state_drop_probability"],
                                                          "joint_state_drop_probability"),
                joint_state_delay_s=check_non_negative(p["joint_state_delay_s"], "joint_state_delay_s"),
                joint_states_stop_after_s=_optional_time(p["joint_states_stop_after_s"], "joint_states_stop_after_s"),
                ignore_commands_arm=_side_set(p["ignore_commands_arm"], "ignore_commands_arm"),
                gripper_miss=_side_set(p["gripper_miss"], "gripper_miss"),
                estop_at_s=_optional_time(p["estop_at_s"], "estop_at_s"),
                estop_release_after_s=_optional_time(p["estop_release_after_s"], "estop_release_after_s"),
                gripper_slip=_side_set(p["gripper_slip"], "gripper_slip"),
                gripper_slip_after_s=check_non_negative(p["gripper_slip_after_s"], "gripper_slip_after_s"),
                gripper_slip_pct=check_positive(p["gripper_slip_pct"], "gripper_slip_pct"),
                gripper_calibration_fails=_side_set(p["gripper_calibration_fails"], "gripper_calibration_fails"),
                camera_close_ignored=_flag(p["camera_close_ignored"], "camera_close_ignored"),
                camera_open_ignored=_flag(p["camera_open_ignored"], "camera_open_ignored"),
                clock_offset_s=check_finite_scalar(p["clock_offset_s"], "clock_offset_s"),
                seed=int(p["seed"]),
            )
        except ConfigError:
            raise
        except (TypeError, ValueError) as exc:
            raise ConfigError(str(exc), source=source) from None


def _fail_boxes(boxes, source: str) -> tuple:
    out = []
    for i, box in enumerate(boxes or []):
        name = f"ik_fail_poses[{i}]"
        if not isinstance(box, Mapping) or "min" not in box or "max" not in box:
            raise ConfigError(f"{name} must be a dict with 'min' and 'max', got {box!r}", source=source, key=name)
        box = check_keys(box, ("min", "max", "side"), source, prefix=name)
        lo = check_finite_array(box["min"], f"{name}.min", shape=(3,))
        hi = check_finite_array(box["max"], f"{name}.max", shape=(3,))
        if np.any(lo > hi):
            raise ValueError(f"{name}: min must not exceed max")
        out.append((lo, hi, _side_set(box.get("side", "both"), f"{name}.side")))  # the one home of 'both'
    return tuple(out)


class FaultInjector:
    """Seeded fault decisions; times are measured from ``start_time`` (s)."""

    def __init__(self, config: FaultConfig, start_time: float):
        self.config = config
        self.start_time = float(start_time)
        self._rng = np.random.default_rng(config.seed)
        self.estop_fired = False
        self.estop_fired_at: Optional[float] = None
        self.estop_released = False
        self.joint_states_stopped_until: Optional[float] = None  # run-time fault (stop_joint_states)
        self.ignoring_commands: set = set()                       # run-time fault (ignore_commands)

    def ik_fails(self, side: str, position) -> bool:
        """Whether the IK request for a tip ``position`` (3,) in base must fail."""
        p = check_finite_array(position, "position", shape=(3,))
        for lo, hi, sides in self.config.ik_fail_poses:
            if side in sides and np.all(p >= lo) and np.all(p <= hi):
                return True
        return self.config.ik_failure_probability > 0 and self._rng.random() < self.config.ik_failure_probability

    def drop_joint_state(self) -> bool:
        """Whether to drop this joint-state message."""
        p = self.config.joint_state_drop_probability
        return p > 0 and self._rng.random() < p

    def joint_states_stopped(self, now: float) -> bool:
        t = self.config.joint_states_stop_after_s
        until = self.joint_states_stopped_until
        return (t is not None and now - self.start_time >= t) or (until is not None and now < until)

    def stop_joint_states(self, now: float, duration: float) -> None:
        """Run-time fault: no joint states from ``now`` for ``duration`` s (<= 0: publish again now)."""
        duration = check_finite_scalar(duration, "duration")
        self.joint_states_stopped_until = float(now) + duration if duration > 0 else None

    def ignores_commands(self, side: str) -> bool:
        return side in self.config.ignore_commands_arm or side in self.ignoring_commands

    def ignore_commands(self, sides) -> None:
        """Run-time fault: the arms ``sides`` (a subset of left, right; empty: none) ignore joint
        commands from now on (an arm stopped by a collision or a dead joint controller)."""
        sides = set(sides)
        if not sides <= set(SIDES):
            raise ValueError(f"ignore_commands wants sides of {SIDES}, got {sorted(sides)}")
        self.ignoring_commands = sides

    def gripper_misses(self, side: str) -> bool:
        return side in self.config.gripper_miss

    def gripper_calibration_fails(self, side: str) -> bool:
        return side in self.config.gripper_calibration_fails

    def slip_due(self, side: str, gripping_for: float) -> bool:
        """Whether ``side``'s object slips now, its gripper having gripped for ``gripping_for`` s
        (``gripper_slip`` sides, after ``gripper_slip_after_s``; once per grip: the gripper no
        longer grips afterwards)."""
        return side in self.config.gripper_slip and gripping_for >= self.config.gripper_slip_after_s

    def estop_due(self, now: float) -> bool:
        """True once, at the first call at or after ``estop_at_s``."""
        t = self.config.estop_at_s
        if t is None or self.estop_fired or now - self.start_time < t:
            return False
        self.estop_fired = True
        return True

    def estop_pressed(self, now: float) -> None:
        """The e-stop was pressed at ``now`` (injected at its time or at run time): the button
        release of ``estop_release_after_s`` counts from here."""
        self.estop_fired_at = float(now)
        self.estop_released = False

    def estop_release_due(self, now: float) -> bool:
        """True once, ``estop_release_after_s`` after the injected e-stop was pressed."""
        t = self.config.estop_release_after_s
        fired_at = self.estop_fired_at
        if t is None or fired_at is None or self.estop_released or now - fired_at < t:
            return False
        self.estop_released = True
        return True


class DelayLine:
    """Holds items for ``delay`` seconds (joint-state latency)."""

    def __init__(self, delay: float):
        self.delay = check_finite_scalar(delay, "delay")
        if self.delay < 0:
            raise ValueError(f"delay must be >= 0, got {self.delay}")
        self._queue: collections.deque = collections.deque()

    def push(self, now: float, item) -> None:
        self._queue.append((float(now), item))

    def pop_ready(self, now: float) -> list:
        """Items pushed at least ``delay`` ago, oldest first."""
        out = []
        while self._queue and self._queue[0][0] + self.delay <= now + 1e-9:
            out.append(self._queue.popleft()[1])
        return out


# --------------------------------------------------------------------------------------------
# IK service rules
# --------------------------------------------------------------------------------------------
IKSolver = Callable[[np.ndarray, np.ndarray], Optional[np.ndarray]]


def solve_ik_request(
    poses: Sequence[Tuple[str, np.ndarray]],
    seeds: Sequence[Optional[np.ndarray]],
    seed_mode: int,
    current_q: np.ndarray,
    solver: IKSolver,
    must_fail: Callable[[np.ndarray], bool] = lambda T: False,
) -> List[Tuple[int, Optional[np.ndarray]]]:
    """Apply SolvePositionIK's rules to each requested pose.

    Args:
        poses: (frame_id, T_frame_tip (4, 4)) per pose; only 'base' or '' frames are valid.
        seeds: user seed (7,) per pose, or None where none was given (shorter lists allowed).
        seed_mode: SEED_AUTO tries the user seed, then the current angles; SEED_USER only the
            user seed; SEED_CURRENT only the current angles; SEED_NS_MAP (and anything else) is
            not supported and gives RESULT_INVALID.
        current_q: the arm's current angles (7,), rad.
        solver: ``solver(T, seed) -> q (7,)`` or None when it finds no valid solution.
        must_fail: fault hook; True makes that pose invalid.

    Returns:
        per pose (result_type, q or None): result_type is SEED_USER or SEED_CURRENT (the seed that
        worked) or RESULT_INVALID with None.
    """
    current_q = check_finite_array(current_q, "current_q", shape=(7,))
    results = []
    for i, (frame_id, T) in enumerate(poses):
        if frame_id not in IK_BASE_FRAMES or must_fail(T):
            results.append((RESULT_INVALID, None))
            continue
        user_seed = seeds[i] if i < len(seeds) else None
        attempts = []
        if seed_mode in (SEED_AUTO, SEED_USER) and user_seed is not None:
            attempts.append((SEED_USER, user_seed))
        if seed_mode in (SEED_AUTO, SEED_CURRENT):
            attempts.append((SEED_CURRENT, current_q))
        result = (RESULT_INVALID, None)
        for seed_type, seed in attempts:
            q = solver(T, seed)
            if q is not None:
                result = (seed_type, np.asarray(q, dtype=float))
                break
        results.append(result)
    return results


def twist_from_poses(T_prev, T_now, dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """Finite-difference twist between two poses in the same frame.

    Returns (linear (3,) m/s, angular (3,) rad/s), both expressed in that frame.
    """
    T_prev = check_finite_array(T_prev, "T_prev", shape=(4, 4))
    T_now = check_finite_array(T_now, "T_now", shape=(4, 4))
    dt = check_positive(dt, "dt")
    linear = (T_now[:3, 3] - T_prev[:3, 3]) / dt
    angular = Rotation.from_matrix(T_now[:3, :3] @ T_prev[:3, :3].T).as_rotvec() / dt
    return linear, angular


# --------------------------------------------------------------------------------------------
# The whole robot
# --------------------------------------------------------------------------------------------
@dataclass
class ArmSpec:
    """Joint limits of one arm: lower, upper (7,) rad, velocity (7,) rad/s."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class MockConfig:
    """Settings of :class:`MockBaxter`: the robot keys of config/mock_baxter.yaml, which documents
    them (units there) and holds their values; build it with :meth:`from_dict`."""

    start_enabled: bool
    start_calibrated: bool
    speed_ratio: float
    command_timeout_s: float
    initial_positions: Dict[str, np.ndarray]
    gripper_speed_pct_per_s: float
    gripper_calibration_s: float
    gripper_min_gap_m: float
    gripper_max_gap_m: float
    left_gripper_id: int
    right_gripper_id: int
    left_gripper_object_width: float
    right_gripper_object_width: float

    def __post_init__(self):
        object.__setattr__(self, "initial_positions",
                           {s: check_vector(q, f"initial_positions.{s}", 7) for s, q in self.initial_positions.items()})
        for name in ("left_gripper_object_width", "right_gripper_object_width"):
            object.__setattr__(self, name, check_finite_scalar(getattr(self, name), name))

    @property
    def gripper_ids(self) -> Dict[str, int]:
        return {"left": int(self.left_gripper_id), "right": int(self.right_gripper_id)}

    @property
    def object_widths(self) -> Dict[str, float]:
        """Initial object width between each gripper's fingers [m] (0: none)."""
        return {"left": self.left_gripper_object_width, "right": self.right_gripper_object_width}

    @classmethod
    def keys(cls) -> List[str]:
        return dataclass_keys(cls)

    @classmethod
    def from_dict(cls, params: Optional[Mapping] = None, source: str = "") -> "MockConfig":
        """From the robot keys of a parameter mapping, laid over config/mock_baxter.yaml's.

        Raises:
            ConfigError: unknown keys (also below ``initial_positions``) or invalid values.
        """
        given = check_keys(params, cls.keys(), source)
        check_keys(given.get("initial_positions"), SIDES, source, prefix="initial_positions")
        merged = deep_merge({k: v for k, v in _shipped_mock().items() if k in cls.keys()}, given)
        return dataclass_from_mapping(cls, merged, source)


@dataclass(frozen=True)
class MockSettings:
    """Everything config/mock_baxter.yaml sets: the robot (:class:`MockConfig`), the faults
    (:class:`FaultConfig`), the node's rates [Hz] and IK service budget, the error profile of
    the true robot (``errors``: a name of config/sim_errors/ or a file; ``errors_seed``: its seed,
    None for the profile's own), and the real robot's habits the node plays (software version,
    camera services, URDF fragments; config/mock_profiles/real_robot.yaml turns them on)."""

    robot: MockConfig
    faults: FaultConfig
    rate_hz: float
    robot_state_rate_hz: float
    gripper_state_rate_hz: float
    ik_max_restarts: int
    ik_timeout_s: float
    errors: str
    errors_seed: Optional[int]
    software_version: str
    camera_services: bool
    cameras_powered_at_start: Tuple[str, ...]
    camera_power_settle_s: float
    urdf_fragments: bool

    NODE_KEYS = ("rate_hz", "robot_state_rate_hz", "gripper_state_rate_hz", "ik_max_restarts", "ik_timeout_s",
                 "errors", "errors_seed", "software_version", "camera_services", "cameras_powered_at_start",
                 "camera_power_settle_s", "urdf_fragments")

    def __post_init__(self):
        for name in ("rate_hz", "robot_state_rate_hz", "gripper_state_rate_hz", "ik_timeout_s"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        object.__setattr__(self, "ik_max_restarts", int(self.ik_max_restarts))
        object.__setattr__(self, "software_version", str(self.software_version))
        for name in ("camera_services", "urdf_fragments"):
            object.__setattr__(self, name, _flag(getattr(self, name), name))
        cameras = tuple(str(c) for c in self.cameras_powered_at_start)
        bad = [c for c in cameras if c not in CAMERAS]
        if bad or len(set(cameras)) != len(cameras) or len(cameras) > 2:
            raise ValueError(f"cameras_powered_at_start must be at most two different cameras of {CAMERAS}, "
                             f"got {list(cameras)}")
        object.__setattr__(self, "cameras_powered_at_start", cameras)
        check_non_negative(self.camera_power_settle_s, "camera_power_settle_s")
        if not isinstance(self.errors, str) or not self.errors.strip():
            raise ValueError(f"errors must be a profile name or a file path, got {self.errors!r}")
        seed = None if self.errors_seed is None else int(self.errors_seed)
        object.__setattr__(self, "errors_seed", None if seed is None or seed < 0 else seed)

    def error_profile(self) -> ErrorProfile:
        """The error profile ``errors`` with ``errors_seed`` (ConfigError if unknown or invalid)."""
        return load_profile(self.errors, seed=self.errors_seed)

    @classmethod
    def keys(cls) -> List[str]:
        return list(cls.NODE_KEYS) + MockConfig.keys() + FaultConfig.keys()

    @classmethod
    def from_dict(cls, params: Optional[Mapping] = None, source: str = "") -> "MockSettings":
        """From one flat mapping (the mock node's ``~`` parameters) laid over
        config/mock_baxter.yaml.

        Raises:
            ConfigError: a key the file does not know, or an invalid value (named with ``source``).
        """
        given = check_keys(params, cls.keys(), source)
        pick = lambda keys: {k: v for k, v in given.items() if k in keys}  # noqa: E731
        node = deep_merge({k: _shipped_mock()[k] for k in cls.NODE_KEYS}, pick(cls.NODE_KEYS))
        return dataclass_from_mapping(cls, node, source, robot=MockConfig.from_dict(pick(MockConfig.keys()), source),
                                      faults=FaultConfig.from_dict(pick(FaultConfig.keys()), source))


#: The frames :meth:`MockBaxter.true_poses` reports (the sim's truth channel): what the judge (the
#: grippers) and the renderer (the hand camera) need; any arm frame is available from true_pose().
TRUTH_FRAMES = ("left_gripper", "right_gripper", "left_hand_camera")
#: Time going back by more than this between two steps is a jump of the clock (a restarted
#: simulation); less is the node's threads stepping with times read a moment apart [s].
TIME_JUMP_S = 0.1
#: The gravity sag is recomputed when an arm moved this far (max |dq|) [rad], and once more when
#: it comes to rest: the sag changes by < 1e-4 rad over 0.05 rad of motion (about 0.004 rad per
#: rad at most), and each evaluation costs ~10 forward kinematics.
SAG_UPDATE_RAD = 0.05
SAG_REST_RAD = 1e-5  # an arm that moved less than this since the previous step is at rest


def _side_of_frame(frame: str) -> str:
    side = frame.lstrip("/").split("_", 1)[0]
    if side not in SIDES:
        raise ValueError(f"frame {frame!r} is on neither arm (expected left_... or right_...)")
    return side


class MockBaxter:
    """Both arms, both grippers and the enable state, stepped with injected time.

    Args:
        arms: {'left': ArmSpec, 'right': ArmSpec}.
        config: MockConfig (default: config/mock_baxter.yaml's).
        faults: FaultConfig (default: config/mock_baxter.yaml's, all off).
        start_time: time of start (s), origin of the time-based faults.
        truth: the true robot (:class:`~dualgrasp.sim.errors.TrueRobot`: an error profile, one
            robot's sampled errors and the nominal URDF); None: the ideal robot without a truth
            API (as before issue 15). An ideal profile's TrueRobot behaves exactly like None and
            adds :meth:`true_pose`.
    """

    def __init__(self, arms: Dict[str, ArmSpec], config: Optional[MockConfig] = None,
                 faults: Optional[FaultConfig] = None, start_time: float = 0.0, truth: Optional[TrueRobot] = None):
        self.config = config if config is not None else MockConfig.from_dict()
        self.faults = FaultInjector(faults if faults is not None else FaultConfig.from_dict(), start_time)
        self.state = RobotEnableState(self.config.start_enabled)
        self.truth = truth
        self.arms: Dict[str, ArmSim] = {}
        self.grippers: Dict[str, GripperSim] = {}
        self._sag_at: Dict[str, Optional[Tuple[np.ndarray, bool]]] = {s: None for s in SIDES}
        self._previous_q: Dict[str, np.ndarray] = {}
        dynamics = truth.joint_dynamics() if truth is not None else None
        for side in SIDES:
            spec = arms[side]
            self.arms[side] = ArmSim(side, spec.lower, spec.upper, spec.velocity,
                                     q0=self.config.initial_positions.get(side),
                                     speed_ratio=self.config.speed_ratio,
                                     command_timeout=self.config.command_timeout_s, dynamics=dynamics)
            self.grippers[side] = GripperSim.from_config(self.config, side, pad=self._pad_errors(side))
        self._apply_gripper_faults()
        self.head_pan = 0.0
        self._gripping_since: Dict[str, Optional[float]] = {side: None for side in SIDES}
        self._last_now: Optional[float] = None
        self.step(start_time)

    def _apply_gripper_faults(self) -> None:
        for side in SIDES:
            self.grippers[side].ignore_object = self.faults.gripper_misses(side)
            self.grippers[side].calibration_fails = self.faults.gripper_calibration_fails(side)

    def set_faults(self, faults: FaultConfig) -> None:
        """Replace the fault settings at run time (the node's ~set_faults): decisions from now on
        follow ``faults`` (the seeded random stream and the timed faults' clock go on)."""
        self.faults.config = faults
        self._apply_gripper_faults()

    def _pad_errors(self, side: str) -> Optional[PadErrors]:
        if self.truth is None:
            return None
        g = self.truth.profile.gripper
        if g.pad_compression_mean_m == 0 and g.pad_compression_sd_m == 0 and g.position_noise_sd_pct == 0:
            return None  # exact grippers (the ideal profile)
        return PadErrors(g, self.truth.sample.seed, side)

    # -- truth (the sim's judge and renderer only; never the controllers') ---------------------
    def true_pose(self, frame: str) -> np.ndarray:
        """``T_base_frame`` (4, 4) of an arm frame (``left_gripper``, ``left_hand_camera``, ...)
        as the robot really is at its current joint angles: the true geometry (mount, joint-zero
        and camera errors), not the URDF's. tf and endpoint_state give the URDF's.

        Raises:
            ValueError: no ``truth`` was given, or the frame is not on an arm.
        """
        if self.truth is None:
            raise ValueError("this MockBaxter has no true kinematics: build it with truth=TrueRobot(...)")
        side = _side_of_frame(frame)
        return self.truth.pose(side, self.arms[side].q, tip=frame.lstrip("/"))

    def nominal_pose(self, frame: str) -> np.ndarray:
        """``T_base_frame`` (4, 4) that the URDF gives at the reported joint angles (what tf says)."""
        if self.truth is None:
            raise ValueError("this MockBaxter has no kinematics: build it with truth=TrueRobot(...)")
        side = _side_of_frame(frame)
        return self.truth.nominal_pose(side, self.arms[side].q, tip=frame.lstrip("/"))

    def true_poses(self, frames: Sequence[str] = TRUTH_FRAMES) -> Dict[str, np.ndarray]:
        """{frame: true T_base_frame} of ``frames`` (default :data:`TRUTH_FRAMES`)."""
        return {f: self.true_pose(f) for f in frames}

    def _update_sag(self) -> None:
        """The joints' steady-state error at the current pose and payload (when the profile has one)."""
        if self.truth is None or not self.truth.profile.joints.has_steady_state_error:
            return
        for side in SIDES:
            arm, gripping = self.arms[side], self.grippers[side].gripping
            q, last, previous = arm.q, self._sag_at[side], self._previous_q.get(side)
            self._previous_q[side] = q
            if last is not None and last[1] == gripping:
                moved = float(np.max(np.abs(q - last[0])))
                at_rest = previous is not None and float(np.max(np.abs(q - previous))) < SAG_REST_RAD
                if moved < SAG_UPDATE_RAD and not (at_rest and moved > SAG_REST_RAD):
                    continue
            arm.set_steady_state_error(self.truth.steady_state_error(side, q, gripping=gripping))
            self._sag_at[side] = (q, gripping)

    def _refuse_if_inactive(self, what: str) -> Optional[Outcome]:
        if self.state.stopped:
            return Outcome(False, f"robot is stopped: {what} ignored")
        if not self.state.enabled:
            return Outcome(False, f"robot is disabled: {what} ignored")
        return None

    def joint_command(self, side: str, names, positions, mode: int, now: float) -> Outcome:
        """A JointCommand for ``side`` received at ``now``."""
        refused = self._refuse_if_inactive(f"{side} joint command")
        if refused is not None:
            return refused
        if self.faults.ignores_commands(side):
            return Outcome(False, f"fault injection: {side} arm ignores commands")
        return self.arms[side].command(names, positions, mode, now)

    def gripper_command(self, side: str, command: str, args: str, now: float, sender="", sequence=0) -> Outcome:
        refused = self._refuse_if_inactive(f"{side} gripper command '{command}'")
        if refused is not None:
            return refused
        return self.grippers[side].command(command, args, now, sender, sequence)

    def set_enable(self, enable: bool, now: float) -> Outcome:
        self.step(now)
        outcome = self.state.set_enable(enable)
        if not self.state.enabled:
            self._halt_all()
        return outcome

    def reset(self, now: float) -> Outcome:
        self.step(now)
        self._halt_all()
        return self.state.reset()

    def stop(self, now: float, button_pressed: bool = False) -> Outcome:
        self.step(now)
        self._halt_all()
        source = ESTOP_SOURCE_USER if button_pressed else ESTOP_SOURCE_BRAIN
        return self.state.stop(source=source, button_pressed=button_pressed)

    def _halt_all(self) -> None:
        for side in SIDES:
            self.arms[side].hold()
            self.grippers[side].halt()

    def step(self, now: float) -> List[str]:
        """Advance everything to ``now``; returns event messages (e.g. the injected e-stop)."""
        events = []
        if self._last_now is not None and now < self._last_now - TIME_JUMP_S:
            events.append(self._time_jumped_back(now))
            self._last_now = float(now)
        else:
            self._last_now = float(now) if self._last_now is None else max(self._last_now, float(now))
        if self.faults.estop_due(now):
            events.append(self.press_estop(now, step=False))
        if self.faults.estop_release_due(now) and self.state.release_button().accepted:
            events.append("fault injection: e-stop button released (the robot stays stopped until a reset)")
        self._update_sag()
        for side in SIDES:
            self.arms[side].step(now)
            self.grippers[side].step(now)
        events += self._slips_due(now)
        return events

    def _time_jumped_back(self, now: float) -> str:
        """ROS time moved backwards (a simulation restarted its clock, a bag looped): the arms hold
        where they are (commands timed on the other clock are dropped), the grippers go on."""
        jump = self._last_now - now
        for side in SIDES:
            self.arms[side].rebase(now)
            self.grippers[side].rebase(now)
            if self._gripping_since[side] is not None:
                self._gripping_since[side] = float(now)
        return f"time jumped back {jump:.2f} s: arm commands dropped, the arms hold"

    # -- fault injection at run time (the node's ~inject_* topics) and timed slips --------------
    def press_estop(self, now: float, step: bool = True) -> str:
        """Fault: the e-stop button is pressed now (arms and grippers halt, robot stopped)."""
        if step:
            self.step(now)
        self._halt_all()
        self.state.stop(source=ESTOP_SOURCE_USER, button_pressed=True)
        self.faults.estop_pressed(now)  # estop_release_after_s counts from here
        return "fault injection: e-stop pressed"

    def inject_slip(self, side: str, now: float) -> Outcome:
        """Fault: ``side``'s gripped object slips now (:meth:`GripperSim.slip` by ``gripper_slip_pct``)."""
        self.step(now)
        if not self.grippers[check_side(side)].slip(self.faults.config.gripper_slip_pct):
            return Outcome(False, f"fault injection: {side} slip ignored (the gripper does not grip)")
        self._gripping_since[side] = None
        return Outcome(True, f"fault injection: the {side} gripper's object slipped")

    def _slips_due(self, now: float) -> List[str]:
        """The timed slips (FaultConfig.gripper_slip): each grip slips once after gripper_slip_after_s."""
        events = []
        for side in SIDES:
            g = self.grippers[side]
            if not g.gripping:
                self._gripping_since[side] = None
                continue
            if self._gripping_since[side] is None:
                self._gripping_since[side] = float(now)
            if self.faults.slip_due(side, now - self._gripping_since[side]):
                g.slip(self.faults.config.gripper_slip_pct)
                self._gripping_since[side] = None
                events.append(f"fault injection: the {side} gripper's object slipped")
        return events

    def joint_state(self) -> Tuple[List[str], np.ndarray, np.ndarray]:
        """(names, positions, velocities) of head_pan, both arms and the finger joints
        (rad, rad/s; fingers in m, m/s with velocity reported as 0)."""
        names, pos, vel = ["head_pan"], [self.head_pan], [0.0]
        for side in SIDES:
            arm = self.arms[side]
            names += arm.names
            pos += list(arm.q)
            vel += list(arm.velocity)
            names += finger_joint_names(side)
            pos += list(self.grippers[side].finger_positions())
            vel += [0.0, 0.0]
        return names, np.asarray(pos), np.asarray(vel)
