"""How a controller comes up on a Baxter (pure: no rospy; robot, clock and log are injected).

A real Baxter boots disabled, its grippers uncalibrated, and its ``/robot_description`` may put
``<side>_gripper`` 0.025 m past the hand (no gripper fragment sent). A controller therefore:

1. plans on the robot's own URDF with the configured tool offsets and, when an arm alignment
   is configured, its arms' mount corrections and, when the hand camera calibration estimated
   them, the left arm's joint zero offsets (:func:`planning_model`), and refuses to start
   when the planner's tip is not at the fingertips, on that URDF and on tf
   (:func:`require_tool_frames_on_tf`; both raise :class:`~dualgrasp.errors.ToolFrameMismatch`,
   whose message names both fixes; a mount correction moves a whole arm, hand and gripper
   alike, and joint offsets turn the arm's joints, not the hand's gripper, so neither changes
   the checks);
2. waits for the robot to be enabled, saying so periodically instead of dying
   (:meth:`RobotBringup.wait_until_enabled`: "waiting for the robot to be enabled: run preflight
   --enable");
3. then calibrates and configures its grippers with config/gripper.yaml's values
   (:meth:`RobotBringup.prepare_grippers`; a robot disabled during the calibration is waited for
   again, a gripper that reports an error raises :class:`~dualgrasp.errors.RobotFault`).

Distances in m; times in s.
"""
from __future__ import annotations

import time
from typing import Callable, List, Mapping, Optional, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from dualgrasp.errors import NotEnabled, Shutdown, ToolFrameMismatch, WaitTimeout
from dualgrasp.robot.end_effector import GripperConfig, GripperParameters
from dualgrasp.robot.kinematics import RobotModel, load_urdf
from dualgrasp.robot.spec import SIDES, gripper_frame, hand_frame
from dualgrasp.robot.state import Readiness, RobotStatus
from dualgrasp.robot.tool_frame import ToolFrameCheck, check_tool_frame, require_tool_frames, shift_along_hand_z
from dualgrasp.validation import check_positive

__all__ = ["planning_model", "describe_mount_corrections", "require_tool_frames_on_model",
           "require_tool_frames_on_tf", "RobotBringup", "WAITING_FOR_ENABLE", "WAITING_FOR_PREFLIGHT"]

#: The periodic message of a controller waiting for the robot (followed by the robot's state).
WAITING_FOR_ENABLE = "waiting for the robot to be enabled: run preflight --enable"
#: The periodic message of a controller waiting for the preflight of dualgrasp.launch to pass.
WAITING_FOR_PREFLIGHT = "waiting for the preflight to pass before touching the robot"


def planning_model(robot_description: Optional[str], gripper: GripperConfig,
                   mount_corrections: Optional[Mapping[str, np.ndarray]] = None,
                   joint_offsets: Optional[Mapping[str, np.ndarray]] = None) -> RobotModel:
    """The model a controller plans with: the robot's URDF (``robot_description``; the package's
    urdf/baxter.urdf when it is empty) with ``<side>_gripper`` moved ``tool.tool_offset[side]``
    along each hand's z, then, for each side of ``mount_corrections`` ({side: Z (4, 4)}, an
    arm alignment: Z = T_seen_urdf), that arm moved to ``Z @`` its URDF pose in base
    (:meth:`~dualgrasp.robot.kinematics.RobotModel.with_mount_correction`), and for each side of
    ``joint_offsets`` ({side: d (7,) [rad], SDK order}, the hand camera calibration's joint zero
    offsets), that arm at q placed where the URDF has it at q + d
    (:meth:`~dualgrasp.robot.kinematics.RobotModel.with_joint_offsets`).

    Raises:
        ValueError: not a URDF, an offset for a side without ``<side>_gripper``, a bad
            correction (unknown side, not rigid) or bad joint offsets (not 7 finite numbers).
    """
    offsets = dict(gripper.tool.tool_offset)
    if robot_description:
        model = RobotModel.from_xml(robot_description, tool_offsets=offsets)
    else:
        model = load_urdf(tool_offsets=offsets)
    if mount_corrections:
        model = model.with_mount_correction(mount_corrections)
    return model.with_joint_offsets(joint_offsets) if joint_offsets else model


def describe_mount_corrections(corrections: Mapping[str, np.ndarray]) -> str:
    """One line per log: each side's correction as its translation [mm] (norm and xyz) and
    rotation angle [deg], e.g. ``right 4.1 mm (1.0, -2.3, 3.2), 0.21 deg``; ``none`` if empty."""
    parts = []
    for side, Z in sorted(dict(corrections).items()):
        Z = np.asarray(Z, float)
        t_mm = 1e3 * Z[:3, 3]
        angle = np.degrees(Rotation.from_matrix(Z[:3, :3]).magnitude())
        parts.append(f"{side} {np.linalg.norm(t_mm):.1f} mm ({', '.join(f'{v:.1f}' for v in t_mm)}), "
                     f"{angle:.2f} deg")
    return "; ".join(parts) if parts else "none"


def require_tool_frames_on_tf(lookup: Callable[[str, str], np.ndarray], gripper: GripperConfig,
                              sides: Sequence[str] = SIDES) -> List[ToolFrameCheck]:
    """The tool-frame check on tf: ``lookup(hand, gripper)`` -> ``T_hand_gripper`` (4, 4) as the
    robot publishes it, moved by the configured offset, against the gripper geometry.

    Raises:
        ToolFrameMismatch: a side's tip is not at the fingertips (numbers and fixes for each).
        WaitTimeout (from ``lookup``): tf has no hand -> gripper transform.
    """
    checks = []
    for side in sides:
        offset = gripper.tool.offset(side)
        T = shift_along_hand_z(lookup(hand_frame(side), gripper_frame(side)), offset)
        checks.append(check_tool_frame(T, side, gripper.geometry, offset, gripper.tool.tolerance, "tf"))
    failed = [c for c in checks if not c.passed]
    if failed:
        raise ToolFrameMismatch("refusing to plan: " + " | ".join(f"{c.detail()}. Fix: {c.fix()}" for c in failed))
    return checks


def require_tool_frames_on_model(model: RobotModel, gripper: GripperConfig, source: str,
                                 sides: Sequence[str] = SIDES) -> List[ToolFrameCheck]:
    """:func:`~dualgrasp.robot.tool_frame.require_tool_frames` with the configured geometry."""
    return require_tool_frames(model, gripper.geometry, gripper.tool.tolerance, source, sides)


class RobotBringup:
    """Waits for an enabled robot and prepares grippers.

    Args:
        status: () -> the latest :class:`~dualgrasp.robot.state.RobotStatus` (None before the first).
        log: a logging.Logger-like object (``info``, ``warning``).
        is_shutdown: () -> True when the process is stopping (the waits raise Shutdown).
        sleep: s -> None; clock: () -> s (monotonic; tests pass fakes).
        poll_s: how often the state is looked at [s]; message_period_s: how often the waiting
            message is repeated [s].
    """

    def __init__(self, status: Callable[[], Optional[RobotStatus]], log, is_shutdown: Callable[[], bool],
                 sleep: Callable[[float], None] = time.sleep, clock: Callable[[], float] = time.monotonic,
                 poll_s: float = 0.1, message_period_s: float = 10.0):
        self._status = status
        self.log = log
        self._is_shutdown = is_shutdown
        self._sleep = sleep
        self._clock = clock
        self.poll_s = check_positive(poll_s, "poll_s")
        self.message_period_s = check_positive(message_period_s, "message_period_s")

    def _message(self, status: Optional[RobotStatus]) -> str:
        if status is None:
            return f"{WAITING_FOR_ENABLE} (no robot/state yet: is ROS_MASTER_URI the robot's?)"
        hint = status.fix_hint()
        return f"{WAITING_FOR_ENABLE} (robot {status.describe()}" + (f"; {hint})" if hint else ")")

    def wait_until_enabled(self) -> RobotStatus:
        """Return once the robot is enabled; until then log the waiting message every
        ``message_period_s`` (the first at once).

        Raises:
            Shutdown: ``is_shutdown()`` became true.
        """
        last_message = None
        while True:
            status = self._status()
            if status is not None and status.readiness is Readiness.ENABLED:
                if last_message is not None:
                    self.log.info("robot enabled")
                return status
            if self._is_shutdown():
                raise Shutdown("shutdown while waiting for the robot to be enabled")
            now = self._clock()
            if last_message is None or now - last_message >= self.message_period_s:
                self.log.warning(self._message(status))
                last_message = now
            self._sleep(self.poll_s)

    def wait_for_preflight(self, result: Callable[[], Optional[bool]]) -> None:
        """Return once ``result()`` is True (the preflight passed); until then log
        :data:`WAITING_FOR_PREFLIGHT` every ``message_period_s`` (the first at once), with
        whether a result came (None: none yet, False: it failed).

        Raises:
            Shutdown: ``is_shutdown()`` became true.
        """
        last_message = None
        while True:
            passed = result()
            if passed:
                if last_message is not None:
                    self.log.info("preflight passed")
                return
            if self._is_shutdown():
                raise Shutdown("shutdown while waiting for the preflight")
            now = self._clock()
            if last_message is None or now - last_message >= self.message_period_s:
                state = "no result yet" if passed is None else "it failed: see its checklist"
                self.log.warning("%s (%s)", WAITING_FOR_PREFLIGHT, state)
                last_message = now
            self._sleep(self.poll_s)

    def prepare_grippers(self, grippers: Mapping[str, object], parameters: GripperParameters, timeout: float,
                         clear: bool = False) -> None:
        """Calibrate (reset on error, calibrate unless calibrated) and configure each gripper with
        ``parameters``, on an enabled robot; a robot that is disabled (or stops) during a
        calibration is waited for again and the calibration repeated.

        Raises:
            RobotFault: a gripper's error persists or comes back while it calibrates.
            Shutdown: the process is stopping.
        """
        for side, gripper in grippers.items():
            while True:
                self.wait_until_enabled()
                try:
                    gripper.calibrate(timeout=timeout, clear=clear, parameters=parameters)
                    break
                except (WaitTimeout, NotEnabled) as exc:
                    status = self._status()
                    if status is not None and status.readiness is Readiness.ENABLED:
                        raise
                    self.log.warning("the %s gripper's calibration was interrupted (%s): the robot is not "
                                     "enabled", side, exc)
            self.log.info("%s gripper calibrated and configured (%s)", side,
                          ", ".join(f"{k} {v:g}" for k, v in parameters.as_args().items()))
