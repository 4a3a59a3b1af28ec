"""The controllers' start on a Baxter, bound to ROS (see :mod:`dualgrasp.robot.bringup`).

- :class:`TfLookup`: ``T_target_source`` (4, 4) from tf (latest), WaitTimeout when missing.
- :class:`PlanningModels`: the robot's ``robot_description`` with the configured tool offsets
  (and the arm alignment's mount corrections and the hand camera calibration's joint zero
  offsets, when given), checked once on the URDF and on tf
  (:meth:`PlanningModels.check`, raises ToolFrameMismatch);
  :meth:`PlanningModels.new` gives each thread its own model (KDL solvers are not shared).
- :func:`robot_bringup`: a :class:`~dualgrasp.robot.bringup.RobotBringup` on robot/state
  (a :class:`~dualgrasp.robot.client.RobotEnable`) and rospy's shutdown.
- :class:`PreflightVerdict`: the latest verdict on ``dualgrasp/preflight`` (None before one), for
  :meth:`~dualgrasp.robot.bringup.RobotBringup.wait_for_preflight`.
- :func:`arm_alignment_corrections`: the mount corrections of grasp.yaml's
  ``controller.arm_alignment_file`` (calibrate_arm_alignment's), for PlanningModels and the IK service.
- :func:`hand_camera_joint_offsets`: the joint zero offsets of the camera calibration file the
  perception nodes use (perception.yaml ``camera_calibration_file``, improved mode only), for
  PlanningModels and the IK service.
"""
from __future__ import annotations

from typing import Mapping, Optional

import numpy as np
import rospy
import tf2_ros
from std_msgs.msg import Bool

from dualgrasp.errors import ConfigError, WaitTimeout
from dualgrasp.robot.bringup import (RobotBringup, describe_mount_corrections, planning_model,
                                     require_tool_frames_on_model, require_tool_frames_on_tf)
from dualgrasp.robot.end_effector import GripperConfig
from dualgrasp.robot.kinematics import RobotModel
from dualgrasp.robot.messages import matrix_from_transform, strip_leading_slash
from dualgrasp.robot.spec import ROBOT_DESCRIPTION_PARAM, SIDES
from dualgrasp.ros.preflight import PREFLIGHT_TOPIC

__all__ = ["TfLookup", "PlanningModels", "PreflightVerdict", "robot_bringup", "check_flag", "arm_alignment_corrections",
           "hand_camera_joint_offsets"]


class TfLookup:
    """tf lookups with a timeout [s] (a new Buffer and TransformListener)."""

    def __init__(self, timeout: float):
        self.timeout = float(timeout)
        self.buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        self.listener = tf2_ros.TransformListener(self.buffer)

    def __call__(self, target: str, source: str) -> np.ndarray:
        target, source = strip_leading_slash(target), strip_leading_slash(source)
        try:
            msg = self.buffer.lookup_transform(target, source, rospy.Time(0), rospy.Duration(self.timeout))
        except tf2_ros.TransformException as exc:
            raise WaitTimeout(f"no tf {target} -> {source} within {self.timeout:g} s: {exc}") from None
        return matrix_from_transform(msg)


class PlanningModels:
    """The planner's robot model: ``robot_description`` (the package URDF when unset, with a
    warning) with ``gripper.tool.tool_offset`` per side, ``mount_corrections`` ({side: Z
    (4, 4)}, an arm alignment: that arm planned at ``Z @`` its URDF pose) and ``joint_offsets``
    ({side: d (7,) [rad], SDK order}, :func:`hand_camera_joint_offsets`: that arm at q planned
    where the URDF has it at q + d); None or empty: the URDF as it is.

    Raises:
        ValueError: a bad correction (unknown side, not rigid) or bad offsets, at construction.
    """

    def __init__(self, gripper: GripperConfig, log, mount_corrections: Optional[Mapping[str, np.ndarray]] = None,
                 joint_offsets: Optional[Mapping[str, np.ndarray]] = None):
        self.gripper = gripper
        self.log = log
        self.mount_corrections = dict(mount_corrections or {})
        self.joint_offsets = dict(joint_offsets or {})
        self.xml = rospy.get_param(ROBOT_DESCRIPTION_PARAM, "")
        self.source = f"/{ROBOT_DESCRIPTION_PARAM}" if self.xml else "urdf/baxter.urdf"
        if not self.xml:
            log.warning("no %s parameter: planning on the package's urdf/baxter.urdf", ROBOT_DESCRIPTION_PARAM)
        if self.mount_corrections or self.joint_offsets:
            self.new()  # a bad correction or bad offsets are refused here, before anything moves
        if self.mount_corrections:
            log.info("arm alignment: planning with mount corrections %s",
                     describe_mount_corrections(self.mount_corrections))

    def new(self) -> RobotModel:
        return planning_model(self.xml, self.gripper, self.mount_corrections, self.joint_offsets)

    def check(self, tf_timeout: float) -> None:
        """Refuse to plan with a tip that is not at the fingertips (on the URDF, then on tf).

        Raises:
            ToolFrameMismatch: the message gives the numbers and both fixes.
            WaitTimeout: tf has no hand -> gripper transform within ``tf_timeout`` s.
        """
        checks = require_tool_frames_on_model(self.new(), self.gripper, self.source)
        checks += require_tool_frames_on_tf(TfLookup(tf_timeout), self.gripper)
        self.log.info("tool frames at the fingertips: %s", "; ".join(
            f"{c.side} {c.source} {c.axial:.4f} m (tool_offset {c.tool_offset:g})" for c in checks))

    def tool_transforms(self, model: RobotModel):
        """{side: T_robotgripper_tip} of ``model`` (for the robot's IK service)."""
        return {side: model.tool_transform(side) for side in SIDES}


def robot_bringup(enable, log) -> RobotBringup:
    """A RobotBringup on ``enable`` (a RobotEnable: its latest robot/state)."""
    return RobotBringup(enable.status, log, rospy.is_shutdown)


class PreflightVerdict:
    """() -> the latest verdict latched on :data:`~dualgrasp.ros.preflight.PREFLIGHT_TOPIC`
    (True: passed, False: failed, None: none yet)."""

    def __init__(self, topic: str = PREFLIGHT_TOPIC):
        self.value = None
        self._sub = rospy.Subscriber(topic, Bool, self._on_verdict, queue_size=1)

    def _on_verdict(self, msg) -> None:
        self.value = bool(msg.data)

    def __call__(self):
        return self.value


def check_flag(params, key: str, source: str) -> None:
    """A node parameter that must be true or false when given (``~wait_for_preflight``).

    Raises:
        ConfigError: present and not a bool (naming the key and ``source``).
    """
    if key in params and not isinstance(params[key], bool):
        raise ConfigError(f"{key} must be true or false, got {params[key]!r}", source=source, key=key)


def arm_alignment_corrections(path: str, log) -> dict:
    """{side: Z} of the arm alignment file at ``path`` (grasp.yaml ``controller.arm_alignment_file``;
    '' = none: {}), logged; both controllers plan and watch with the same corrected model.

    Raises:
        ConfigError: an unreadable or malformed file (the controller refuses to start: planning
            with a wrong correction, or silently without the one asked for, moves the arm wrong).
    """
    if not path:
        return {}
    from dualgrasp.perception.arm_alignment import load_arm_alignment

    alignment = load_arm_alignment(path)
    log.info("arm alignment %s (%s)", path, alignment.describe())
    return alignment.corrections()


def hand_camera_joint_offsets(perception, log) -> dict:
    """{side: d (7,) [rad], SDK order} of the joint zero offsets in the camera calibration file
    the perception nodes use, {} when there are none; logged (:meth:`JointOffsets.describe`).

    ``perception``: :class:`~dualgrasp.perception.settings.PerceptionSettings` as perception.launch
    gives them to marker_detector and target_localizer (its ``config``, ``mode`` and
    ``camera_calibration`` args; controllers.launch loads the same into ``~perception``). The file
    is perception's ``camera_calibration_file``, read by perception's own rule
    (:func:`~dualgrasp.perception.hand_eye.camera_calibration_of`: the improved mode only), so the
    arm is planned with the offsets exactly when the hand camera is placed with them. {}: no file,
    another mode, or a file without ``dualgrasp.joint_offsets`` (calibrated without them).

    Raises:
        ConfigError: an unreadable or malformed file or offsets block (the controller refuses to
            start: planning without the offsets the camera is placed with puts the gripper off
            what the camera saw).
    """
    from dualgrasp.perception.hand_eye import camera_calibration_of

    path = perception.camera_calibration_file
    calibration = camera_calibration_of(perception)
    if calibration is None:
        if path:
            log.info("camera calibration %s not used for planning: the %s mode plans on the URDF's joint zeros",
                     path, perception.mode)
        return {}
    offsets = calibration.joint_offsets(path)
    if offsets is None:
        log.info("camera calibration %s has no joint offsets: planning on the URDF's joint zeros", path)
        return {}
    log.info("joint offsets from the camera calibration %s: the %s arm planned at q + d (%s)", path, offsets.side,
             offsets.describe())
    return {offsets.side: offsets.arm_offsets()}
