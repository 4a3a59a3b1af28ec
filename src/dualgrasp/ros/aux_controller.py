"""ROS adapter of the auxiliary arm controller (paper section 3.3): runs one arm's part of each
phase (:class:`dualgrasp.control.dual_arm.AuxMotionServer`).

Service ``dualgrasp/aux/execute`` (dualgrasp/ExecuteArmMotion): M1 -> M2. Topic
``dualgrasp/aux/abort`` (std_msgs/UInt32, 0 = any sequence) stops a running trajectory. It
watches the main: ``dualgrasp/heartbeat/main`` silent longer than ``controller/peer_timeout``
during a phase stops the arm and skips the phase's gripper command; in holding phases it also
watches the grippers' relative pose (M1's reference, both arms from /robot/joint_states) and its
gripper's grip. A main that falls silent while busy (its heartbeat named a goal or a phase, or a
phase runs here; holding or not, between phases too) is warned about once and reported in
``peer_lost`` of ``dualgrasp/heartbeat/aux`` until the next M1 (a restarted main reads it).
Private parameters (:class:`AuxControllerParams`): ``~side`` (right), ``~controller`` (the
section of config/grasp.yaml, laid over the shipped file), ``~gripper`` (config/gripper.yaml) and
``~plan`` (checked, unused: the launch file loads the whole grasp.yaml), ``~perception`` (as the
main controller's: the left arm's joint zero offsets of perception's camera calibration, so that the
hold watch sees both arms on the main's model), ``~wait_for_preflight`` (default false: as the
main controller's). Unknown keys stop the
node with exit code 2.

Start (as the main controller's, :mod:`dualgrasp.ros.bringup`): refuse a tool frame that is not at
the fingertips (exit code 3), wait for the robot to be enabled, calibrate and configure its
gripper, then serve.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import rospy
from std_msgs.msg import UInt32

from dualgrasp.config import check_keys, section
from dualgrasp.control.dual_arm import AuxMotionServer
from dualgrasp.control.safety import HoldTolerances, HoldWatch, PeerWatch
from dualgrasp.control.settings import ControllerSettings, GraspPlanConfig
from dualgrasp.control.verification import VerificationSettings
from dualgrasp.errors import ConfigError
from dualgrasp.perception.settings import PerceptionSettings
from dualgrasp.robot.client import Gripper, Limb, RobotEnable
from dualgrasp.robot.end_effector import GripperConfig, load_gripper_config
from dualgrasp.robot.spec import SIDES
from dualgrasp.ros.bringup import (PlanningModels, PreflightVerdict, arm_alignment_corrections, check_flag,
                                   hand_camera_joint_offsets, robot_bringup)
from dualgrasp.ros.control_io import (ABORT_TOPIC, AUX_SERVICE, HEARTBEAT_AUX, HEARTBEAT_MAIN, BothArmsReader,
                                      HeartbeatPublisher, RobotStateWatch, RosClock, SecondsLimb, heartbeat_clock,
                                      motion_reply_msg, motion_request_from_msg, stream_pacer, subscribe_heartbeat)
from dualgrasp.ros.nodes import node_logger, run_node
from dualgrasp.srv import ExecuteArmMotion

__all__ = ["AuxControllerParams", "AuxControllerNode", "main"]

NAME = "aux_controller"
ROBOT_TIMEOUT_S = 10.0  # first joint state, robot state, gripper calibration, tool-frame tf


@dataclass(frozen=True)
class AuxControllerParams:
    """The auxiliary controller's private parameters, checked."""

    settings: ControllerSettings
    gripper: GripperConfig
    perception: PerceptionSettings
    side: str = "right"
    wait_for_preflight: bool = False

    KEYS = ("side", "controller", "plan", "gripper", "wait_for_preflight", "verify", "perception")  # verify: the main's

    @classmethod
    def from_params(cls, params: Mapping, source: str) -> "AuxControllerParams":
        """Raises ConfigError (unknown or invalid keys, named with ``source``)."""
        params = check_keys(params, cls.KEYS, source)
        GraspPlanConfig.from_dict(section(params, "plan", source), source)
        VerificationSettings.from_dict(section(params, "verify", source), source)  # checked, used by the main
        extra = {k: params[k] for k in ("side", "wait_for_preflight") if k in params}
        check_flag(extra, "wait_for_preflight", source)
        if "side" in extra and extra["side"] not in SIDES:
            raise ConfigError(f"side must be one of {SIDES}, got {extra['side']!r}", source=source, key="side")
        return cls(ControllerSettings.from_dict(section(params, "controller", source), source),
                   load_gripper_config(section(params, "gripper", source), f"{source} (gripper)"),
                   PerceptionSettings.from_mapping(section(params, "perception", source), f"{source} (perception)"),
                   **extra)


class AuxControllerNode:
    """The M1 handler on one Baxter arm, with its service, abort subscriber and heartbeats."""

    def __init__(self, params: AuxControllerParams):
        s, side = params.settings, params.side
        log = node_logger(NAME)
        # the hold watch's model: the main controller's (the same arm alignment and joint offsets), so both
        # see one relative pose
        models = PlanningModels(params.gripper, log,
                                mount_corrections=arm_alignment_corrections(s.arm_alignment_file, log),
                                joint_offsets=hand_camera_joint_offsets(params.perception, log))
        models.check(tf_timeout=ROBOT_TIMEOUT_S)  # ToolFrameMismatch: refuse to start
        enable = RobotEnable(timeout=ROBOT_TIMEOUT_S)
        bringup = robot_bringup(enable, log)
        if params.wait_for_preflight:
            bringup.wait_for_preflight(PreflightVerdict())
        limb = SecondsLimb(Limb(side, timeout=ROBOT_TIMEOUT_S, stale_after_s=s.max_joint_state_age),
                           max_gap=s.max_command_gap, pacer=stream_pacer(side, s))
        gripper = Gripper(side, timeout=ROBOT_TIMEOUT_S)
        bringup.wait_until_enabled()
        limb.set_speed_ratio(s.arm_speed_ratio)
        bringup.prepare_grippers({side: gripper}, params.gripper.configure, ROBOT_TIMEOUT_S)
        watch_model = models.new()  # the watchdog thread's own KDL solvers
        for arm in SIDES:  # build its chains now, not in the first check of a phase
            watch_model.fk(arm, np.zeros(7))
        arms = BothArmsReader(max_age=s.max_joint_state_age)
        hold = HoldWatch(watch_model.fk, arms, HoldTolerances.from_settings(s), {side: gripper})
        peer = PeerWatch("main controller", s.peer_timeout, heartbeat_clock())
        subscribe_heartbeat(HEARTBEAT_MAIN, peer)
        self.server = AuxMotionServer(limb, gripper, models.new().joint_limits(side), s, RosClock(),
                                      log=log, peer=peer, hold=hold, robot_fault=RobotStateWatch(enable),
                                      wake=arms.new_sample)
        self.heartbeat = HeartbeatPublisher(HEARTBEAT_AUX, "aux", self.server.status, s.heartbeat_rate)
        # the main falling silent while busy, between phases too: warned once, reported in the heartbeat
        self.main_timer = rospy.Timer(rospy.Duration(1.0 / s.heartbeat_rate), lambda _e: self.server.watch_main(),
                                      reset=True)
        rospy.Subscriber(ABORT_TOPIC, UInt32, lambda m: self.server.abort(m.data), queue_size=10)
        rospy.Service(AUX_SERVICE, ExecuteArmMotion, self.handle)
        rospy.loginfo("%s: %s arm ready on %s (sync mode from M1)", NAME, side, rospy.resolve_name(AUX_SERVICE))

    def handle(self, req):
        return motion_reply_msg(self.server.handle(motion_request_from_msg(req)))


def build(params: Mapping, source: str) -> AuxControllerNode:
    return AuxControllerNode(AuxControllerParams.from_params(params, source))


def main(**run_kwargs) -> int:
    """The node's exit code (2: bad parameters); ``run_kwargs`` go to :func:`run_node`."""
    return run_node(NAME, build, **run_kwargs)
