"""The simulated workcell under faults, from a client's side: what the safety rostests
(test/rostest/safety_*.py) and the fault campaign (``run_trials --faults``,
:mod:`dualgrasp.ros.fault_campaign`) share.

- :class:`FaultWorkcell`: the grasp action client, the controllers' services, the world's truth,
  reset and judge, targets made from the world's truth (perception is not in these loops: they
  test what the controllers do under faults) and an :class:`ArmRecorder`.
- :class:`ArmRecorder`: both arms' joint states and the grippers' relative pose (FK on the URDF).
- :class:`TruthTips`: the grippers' TRUE positions (the mock's truth channel, 100 Hz; it keeps
  coming when the joint states stop), for the stop time of a fault.
- :func:`node_pid`, :func:`sigkill`: a node's process, to kill or stop it (SIGSTOP).
"""
from __future__ import annotations

import functools
import json
import math
import os
import signal
import threading
import time
from typing import Optional
from xmlrpc.client import ServerProxy

import actionlib
import numpy as np
import rosgraph
import rosnode
import rospy
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import Pose
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from dualgrasp.control.safety import HoldTolerances, distance_change, pose_deviation, relative_pose
from dualgrasp.control.plan import grasp_pose, gripper_yaw
from dualgrasp.control.settings import load_controller_settings, load_grasp_config
from dualgrasp.errors import WaitTimeout
from dualgrasp.msg import GraspObjectAction, GraspObjectGoal, GraspTarget, GraspTargetArray
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.robot.spec import JOINT_STATES_TOPIC, arm_joint_names
from dualgrasp.ros.truth import TRUTH_TOPIC
from dualgrasp.transforms import quaternion_from_yaw

__all__ = ["LEFT", "RIGHT", "SETTINGS", "HOLD", "STILL_RAD", "ONSET_M", "RESTART_SETTLE_S", "HEARTBEATS",
           "STATE_NAMES", "wait_until", "node_pid", "sigkill", "targets_from_truth", "ArmRecorder", "TruthTips",
           "FaultWorkcell"]

LEFT = list(arm_joint_names("left"))
RIGHT = list(arm_joint_names("right"))
SETTINGS = load_controller_settings()
HOLD = HoldTolerances.from_settings(SETTINGS)
#: "Stopped": an arm's joints move less than this between two joint states 10 ms apart [rad].
STILL_RAD = 2e-5
#: A restarted controller's first seconds are busy (connections, first calls): let it settle [s].
RESTART_SETTLE_S = 2.0
#: The divergence of the grips counts from this much relative displacement after the fault [m].
ONSET_M = 0.0005
HEARTBEATS = {"/aux_controller": "dualgrasp/heartbeat/aux", "/main_controller": "dualgrasp/heartbeat/main"}
STATE_NAMES = {v: k for k, v in vars(GoalStatus).items() if k.isupper() and isinstance(v, int)}


def wait_until(condition, timeout, what, exc=WaitTimeout):
    """Poll ``condition()`` every 10 ms (wall clock) until true; raises ``exc`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline or rospy.is_shutdown():
            raise exc(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.01)


def node_pid(name, caller="/safety_test", timeout=30.0):
    """The process id of a running node (through its XML-RPC API; waits for a restarted one).
    Raises WaitTimeout."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            uri = rosnode.get_api_uri(rosgraph.Master(caller), name, skip_cache=True)
            code, _, pid = ServerProxy(uri).getPid(caller)
            if code == 1:
                return int(pid)
        except (OSError, TypeError, rosnode.ROSNodeIOException):
            pass
        if time.monotonic() > deadline:
            raise WaitTimeout(f"no pid for {name} within {timeout} s")
        time.sleep(0.2)


def sigkill(pid):
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def targets_from_truth(truth, stamp=None, aim=None):
    """A GraspTargetArray (one selected target) for the world's bar: each marker's centre and
    x-axis yaw from its true corners (TL, TR, BR, BL in base); left = the marker at larger y; the
    table plane at the truth's table_z.

    ``aim``: (side, T_true (4, 4)) -> the pose to command on the nominal URDF for that arm's true
    gripper to reach T_true (:meth:`dualgrasp.sim.errors.TrueRobot.nominal_aim`), for a true robot
    that is not its URDF (an error profile): each marker is then reported where its arm must aim
    at the planner's own grasp pose of it (:func:`dualgrasp.control.plan.grasp_pose` from the start
    pose), and the table raised as the more raised of the two markers (the planner's table checks
    keep their margin for both arms). None: the truth as it is (the ideal robot)."""
    markers = [m for m in truth["markers"] if m.get("object")]
    if len(markers) != 2:
        raise ValueError(f"expected the bar's two markers in the truth, got {len(markers)}")
    markers.sort(key=lambda m: -m["center_base"][1])
    centers, yaws = [], []
    for side, m in zip(("left", "right"), markers):
        c = np.asarray(m["corners_base"], float)
        center, yaw = np.asarray(m["center_base"], float), math.atan2(c[1, 1] - c[0, 1], c[1, 0] - c[0, 0])
        if aim is not None:
            center, yaw = _aimed(aim, side, center, yaw)
        centers.append(center)
        yaws.append(yaw)
    table_z = float(truth["table_z"]) + max(c[2] - float(m["center_base"][2]) for c, m in zip(centers, markers))
    poses = []
    for center, yaw in zip(centers, yaws):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in center)
        q = quaternion_from_yaw(yaw)
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
        poses.append(pose)
    width = float(np.linalg.norm(centers[0] - centers[1]))
    msg = GraspTargetArray(mode="improved", selected=0)
    msg.header.frame_id = "base"
    msg.header.stamp = stamp if stamp is not None else rospy.Time.now()
    msg.targets.append(GraspTarget(index=0, marker_ids=sorted(int(m["id"]) for m in markers),
                                   left_id=int(markers[0]["id"]), right_id=int(markers[1]["id"]), left=poses[0],
                                   right=poses[1], left_yaw=yaws[0], right_yaw=yaws[1], yaw=0.0, width=width,
                                   depth=0.5, depth_std=0.001, frames=20, confidence=1.0, table_z=table_z))
    return msg


@functools.lru_cache(maxsize=1)
def _grasp_config_and_starts():
    """The grasp config and both arms' start tip poses {side: (4, 4)} on the URDF, loaded once."""
    plan = load_grasp_config()
    model = load_urdf()
    return plan, {"left": model.fk("left", plan.start_left), "right": model.fk("right", plan.start_right)}


def _aimed(aim, side: str, center: np.ndarray, yaw: float):
    """(centre (3,) [m], yaw [rad]) of a marker as ``side``'s arm must aim at it (see
    :func:`targets_from_truth`): the planner's grasp pose of the true marker, aimed, and the
    marker that the planner turns into that aimed pose (the grasp depth added back, the gripper's
    yaw turned back by the yaw the planner adds)."""
    plan, starts = _grasp_config_and_starts()
    T = grasp_pose(center, yaw, starts[side], plan)
    A = aim(side, T)
    added = gripper_yaw(T) - yaw  # gripper_yaw_offset, or that + pi
    position = A[:3, 3] + np.array([0.0, 0.0, plan.grasp_depth])
    return position, math.atan2(math.sin(gripper_yaw(A) - added), math.cos(gripper_yaw(A) - added))


class ArmRecorder:
    """Both arms' joint states (header stamps) and the grippers' relative pose (FK on the URDF)."""

    def __init__(self):
        self.model = load_urdf()
        self._lock = threading.Lock()
        self.t, self.q = [], []
        self.recording = False
        rospy.Subscriber(JOINT_STATES_TOPIC, JointState, self._cb, queue_size=50)
        wait_until(lambda: self.latest() is not None, 30.0, "joint states")

    def _cb(self, msg):
        idx = {n: i for i, n in enumerate(msg.name)}
        if not all(n in idx for n in LEFT + RIGHT):
            return
        q = np.array([msg.position[idx[n]] for n in LEFT + RIGHT])
        with self._lock:
            self._latest = q
            if self.recording:
                self.t.append(msg.header.stamp.to_sec())
                self.q.append(q)

    def latest(self):
        with self._lock:
            return getattr(self, "_latest", None)

    def start(self):
        with self._lock:
            self.t, self.q, self.recording = [], [], True

    def stop(self):
        with self._lock:
            self.recording = False
            return np.asarray(self.t), np.asarray(self.q).reshape(-1, 14)

    def relative(self, q):
        return relative_pose(self.model.fk("left", q[:7]), self.model.fk("right", q[7:]))

    def tips(self, q):
        return self.model.fk("left", q[:7])[:3, 3], self.model.fk("right", q[7:])[:3, 3]

    def stop_analysis(self, times, Q, t_reference, t_fault, moving_side):
        """From a recording of a fault at ``t_fault`` (ROS time) while holding: the grippers'
        relative pose against the last sample before ``t_reference`` (the grasp: the lift's
        feedback comes right after the controller took its reference there), from the fault on:
        the largest change of the gripper distance, the largest relative displacement and the
        displacement the watch allows (grip distance x rotation tolerance), the onset of the
        divergence (the first sample displaced ``ONSET_M`` more than at the fault) and the first
        sample after it at which the moving arm stood still (the stop).

        Returns dict: max_distance_change_m, max_displacement_m, displacement_allowed_m, onset_t,
        stop_t, onset_to_stop_s (None times when nothing diverged).
        """
        before = np.flatnonzero(times <= t_reference)
        assert before.size, "no joint state before the reference time"
        ref = self.relative(Q[before[-1]])
        start = np.flatnonzero(times <= t_fault)
        assert start.size, "no joint state before the fault"
        times, Q = times[start[-1]:], Q[start[-1]:]
        rel = [self.relative(q) for q in Q]
        moved = np.array([pose_deviation(ref, T)[0] for T in rel])
        change = np.array([distance_change(ref, T) for T in rel])
        arm = slice(0, 7) if moving_side == "left" else slice(7, 14)
        steps = np.max(np.abs(np.diff(Q[:, arm], axis=0)), axis=1)
        after = np.flatnonzero(moved > moved[0] + ONSET_M)
        out = {"max_distance_change_m": float(np.max(np.abs(change))), "max_displacement_m": float(moved.max()),
               "displacement_allowed_m": HOLD.displacement(float(np.linalg.norm(ref[:3, 3]))), "onset_t": None,
               "stop_t": None, "onset_to_stop_s": None}
        if after.size:
            b = int(after[0])
            still = np.flatnonzero(steps[b:] < STILL_RAD)
            out["onset_t"] = float(times[b])
            if still.size:
                s = b + int(still[0])
                out["stop_t"] = float(times[s])
                out["onset_to_stop_s"] = float(times[s] - times[b])
        return out


class TruthTips:
    """The grippers' true positions (base, m) from the mock's truth channel, recorded between
    :meth:`start` and :meth:`stop` with their stamps (workstation time, s)."""

    FRAMES = ("left_gripper", "right_gripper")

    def __init__(self, topic: str = TRUTH_TOPIC):
        self._lock = threading.Lock()
        self.t, self.p = [], []
        self.recording = False
        rospy.Subscriber(topic, TFMessage, self._cb, queue_size=200)

    def _cb(self, msg):
        found = {}
        for tf in msg.transforms:
            if tf.child_frame_id in self.FRAMES:
                v = tf.transform.translation
                found[tf.child_frame_id] = (v.x, v.y, v.z)
        if len(found) != len(self.FRAMES) or not msg.transforms:
            return
        with self._lock:
            if self.recording:
                self.t.append(msg.transforms[0].header.stamp.to_sec())
                self.p.append([found[f] for f in self.FRAMES])

    def start(self):
        with self._lock:
            self.t, self.p, self.recording = [], [], True

    def stop(self):
        """(times (N,), positions (N, 2, 3): left, right gripper)."""
        with self._lock:
            self.recording = False
            return np.asarray(self.t), np.asarray(self.p).reshape(-1, 2, 3)


class FaultWorkcell:
    """The running simulated workcell (launch/fault_workcell.launch): action client, services,
    world, recorder. Raises WaitTimeout when something is not up in time. ``aim``: see
    :func:`targets_from_truth` (None: the targets are the truth)."""

    def __init__(self, truth_tips: bool = False, aim=None):
        self.aim = aim
        self.client = actionlib.SimpleActionClient("dualgrasp/grasp", GraspObjectAction)
        if not self.client.wait_for_server(rospy.Duration(90.0)):
            raise WaitTimeout("no dualgrasp/grasp action server within 90 s")
        for name in ("dualgrasp/move_to_start", "dualgrasp/release", "dualgrasp/sim/judge", "dualgrasp/sim/reset"):
            rospy.wait_for_service(name, 60.0)
        self.target_pub = rospy.Publisher("dualgrasp/targets", GraspTargetArray, queue_size=1, latch=True)
        self.truth = None
        rospy.Subscriber("dualgrasp/sim/truth_json", String, self._on_truth, queue_size=1)
        self.phases = []
        self.recorder = ArmRecorder()
        self.tips: Optional[TruthTips] = TruthTips() if truth_tips else None
        wait_until(lambda: self.truth is not None, 30.0, "the world's truth")

    def _on_truth(self, msg):
        self.truth = json.loads(msg.data)

    # ---- services
    def call(self, name, timeout=60.0):
        rospy.wait_for_service(name, timeout)
        return rospy.ServiceProxy(name, Trigger)()

    def judge(self):
        return json.loads(self.call("dualgrasp/sim/judge").message)

    def reset_world(self):
        """Every bar back at its scene pose, trial record cleared (the arms must be clear)."""
        self.truth = None
        answer = self.call("dualgrasp/sim/reset")
        if not answer.success:
            raise WaitTimeout(f"the world refused its reset: {answer.message}")
        wait_until(lambda: self.truth is not None, 10.0, "the truth after the reset")

    def publish_targets(self):
        self.target_pub.publish(targets_from_truth(self.truth, aim=self.aim))
        time.sleep(0.3)  # latched: the controller's subscriber has it

    def move_to_start(self):
        return self.call("dualgrasp/move_to_start")

    def release(self):
        return self.call("dualgrasp/release", timeout=90.0)

    # ---- goals
    def send_goal(self):
        self.phases = []
        self.client.send_goal(GraspObjectGoal(target_index=GraspObjectGoal.AUTO_SELECT),
                              feedback_cb=lambda fb: self.phases.append((time.monotonic(), rospy.get_time(), fb.phase)))

    def phase(self):
        return self.phases[-1][2] if self.phases else ""

    def wait_phase(self, name, timeout=60.0, exc=WaitTimeout):
        """Wait for the feedback of phase ``name``; returns its ROS time."""
        wait_until(lambda: any(p == name for _, _, p in self.phases), timeout, f"the {name} phase", exc)
        return next(t for _, t, p in self.phases if p == name)

    def result(self, timeout=30.0):
        """(state, result); raises WaitTimeout when no result comes within ``timeout`` s."""
        if not self.client.wait_for_result(rospy.Duration(timeout)):
            raise WaitTimeout(f"no grasp result in {timeout} s")
        return self.client.get_state(), self.client.get_result()

    def arms_still(self, duration=0.3):
        """The largest joint motion of either arm over ``duration`` s [rad]."""
        q0 = self.recorder.latest().copy()
        time.sleep(duration)
        return float(np.max(np.abs(self.recorder.latest() - q0)))

    def wait_controller(self, name, timeout=60.0):
        """Wait until a (respawned) controller is up: its heartbeat arrives."""
        rospy.wait_for_message(HEARTBEATS[name], rospy.AnyMsg, timeout=timeout)
        time.sleep(RESTART_SETTLE_S)
        if name == "/main_controller":
            if not self.client.wait_for_server(rospy.Duration(timeout)):
                raise WaitTimeout("the respawned main has no action server")
            rospy.wait_for_service("dualgrasp/release", timeout)
