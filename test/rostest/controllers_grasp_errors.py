#!/usr/bin/python3
"""A grasp on the mock with an error profile (baxter; ~profile names it): it completes, or fails with a reason; the
robot's stamps carry the sampled clock offset; the truth channel gives the true gripper poses.
Prints the figures: true vs tf (nominal) vs planned tip poses at the grasp, the true gripper
distance change while holding, the arms' final joint error. Both arms stay under a valid command
from their first command to the end of the grasp: no gap between two commands reaches the
robot's 0.2 s timeout, after which it would hold the measured angles and the loaded arm sag."""
import json
import math
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from scipy.spatial.transform import Rotation
from baxter_core_msgs.msg import JointCommand
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from controller_test_utils import DEFAULT_TARGET, ControllerClient, JointWatch, target_array, wait_until
from dualgrasp.control.plan import HOLDING_PHASES, PHASE_NAMES, plan_grasp
from dualgrasp.control.settings import load_grasp_config
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.robot.spec import COMMAND_TIMEOUT_S
from dualgrasp.ros.truth import ERRORS_TOPIC, TruthBuffer

# The measured offset is the stamp minus the arrival time: transport takes a few ms on a loaded
# machine, so the offset must match the sampled one within this [s].
CLOCK_TOL_S = 0.02


def mm(v):
    return round(float(v) * 1000.0, 2)


def angle_deg(A, B):
    return round(math.degrees(Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).magnitude()), 3)


class StampWatch:
    """Robot stamp minus workstation arrival time of each joint_states message [s]."""

    def __init__(self):
        self.offsets = []
        rospy.Subscriber("robot/joint_states", JointState, self._cb, queue_size=50)

    def _cb(self, msg):
        if len(self.offsets) < 500:
            self.offsets.append(msg.header.stamp.to_sec() - rospy.get_time())


class CommandGaps:
    """Arrival times [wall s] of each arm's joint commands while ``recording``."""

    def __init__(self):
        self.recording = False
        self.times = {"left": [], "right": []}
        for side in self.times:
            rospy.Subscriber(f"robot/limb/{side}/joint_command", JointCommand, self._cb, side, queue_size=100,
                             tcp_nodelay=True)

    def _cb(self, _msg, side):
        if self.recording:
            self.times[side].append(time.monotonic())

    def largest(self, until: float) -> dict:
        """{side: (largest gap between two commands, or from the last one to ``until``) [s]}."""
        out = {}
        for side, t in self.times.items():
            t = np.array(t + [until])
            out[side] = float(np.max(np.diff(t))) if len(t) > 1 else math.inf
        return out


class TestGraspWithErrors(unittest.TestCase):
    def test_grasp_with_the_baxter_profile(self):
        doc = {}
        rospy.Subscriber(ERRORS_TOPIC, String, lambda m: doc.update(json.loads(m.data)))
        truth = TruthBuffer()
        stamps = StampWatch()
        ctl = ControllerClient()
        joints = JointWatch()
        commands = CommandGaps()
        wait_until(lambda: doc and truth.received > 5, 20.0, "the truth channel")
        profile = rospy.get_param("~profile")
        self.assertEqual(doc["profile"], profile)
        sample = doc["sample"]

        wait_until(lambda: len(stamps.offsets) >= 200, 20.0, "200 joint states")
        measured = float(np.median(stamps.offsets))
        self.assertLess(abs(measured - sample["clock_offset_s"]), CLOCK_TOL_S,
                        f"stamps - arrival {measured:.4f} s vs sampled offset {sample['clock_offset_s']:.4f} s")

        commands.recording = True
        resp = ctl.move_to_start()
        cfg = load_grasp_config()
        figures = {"profile": profile, "seed": doc["seed"], "clock_offset_s": sample["clock_offset_s"],
                   "measured_stamp_offset_s": round(measured, 4), "move_to_start": resp.success,
                   "move_to_start_reason": resp.message}
        if not resp.success:
            self.assertTrue(resp.message, "move_to_start failed without a reason")
            print("ERROR FIGURES " + json.dumps(figures), flush=True)
            return
        model = load_urdf()
        q0l, q0r = joints.left.copy(), joints.right.copy()
        figures["start_joint_error_rad"] = {"left": float(np.max(np.abs(q0l - cfg.start_left))),
                                            "right": float(np.max(np.abs(q0r - cfg.start_right)))}
        plan = plan_grasp(DEFAULT_TARGET, model, q0l, q0r, cfg)
        samples = {"grasp": None, "hold": []}
        stop = threading.Event()

        def sampler():
            while not stop.is_set():
                phase = ctl.current_phase()
                try:
                    nominal = ctl.gripper_poses()
                    true = (truth.pose("left_gripper")[0], truth.pose("right_gripper")[0])
                except Exception:  # noqa: BLE001 (not there yet)
                    time.sleep(0.05)
                    continue
                if phase == "close" and samples["grasp"] is None:
                    samples["grasp"] = (nominal, true)
                elif phase in HOLDING_PHASES and phase != "close":
                    samples["hold"].append((np.linalg.norm(nominal[0][:3, 3] - nominal[1][:3, 3]),
                                            np.linalg.norm(true[0][:3, 3] - true[1][:3, 3])))
                time.sleep(0.05)

        thread = threading.Thread(target=sampler, daemon=True)
        ctl.publish(target_array())
        thread.start()
        result = ctl.grasp(timeout=120.0)
        gaps = commands.largest(until=time.monotonic())
        stop.set()
        thread.join(2.0)
        figures.update({"success": result.success, "reason": result.reason,
                        "phases": list(result.phase_names), "max_start_skew_s": result.max_start_skew})
        if samples["grasp"] is not None:
            (nl, nr), (tl, tr_) = samples["grasp"]
            figures["grasp"] = {}
            for side, N, T, P in (("left", nl, tl, plan.grasp_left), ("right", nr, tr_, plan.grasp_right)):
                figures["grasp"][side] = {
                    "true_vs_tf_mm": mm(np.linalg.norm(T[:3, 3] - N[:3, 3])),
                    "true_vs_tf_xyz_mm": [mm(v) for v in T[:3, 3] - N[:3, 3]],
                    "true_vs_tf_deg": angle_deg(N, T),
                    "tf_vs_plan_mm": mm(np.linalg.norm(N[:3, 3] - P[:3, 3])),
                    "true_vs_plan_mm": mm(np.linalg.norm(T[:3, 3] - P[:3, 3])),
                    "true_vs_plan_xyz_mm": [mm(v) for v in T[:3, 3] - P[:3, 3]],
                    "true_vs_plan_deg": angle_deg(P, T)}
            dn0 = np.linalg.norm(nl[:3, 3] - nr[:3, 3])
            dt0 = np.linalg.norm(tl[:3, 3] - tr_[:3, 3])
            if samples["hold"]:
                figures["hold_distance_change_mm"] = {
                    "tf_max": mm(max(abs(d - dn0) for d, _ in samples["hold"])),
                    "true_max": mm(max(abs(d - dt0) for _, d in samples["hold"]))}
        figures["largest_command_gap_s"] = {side: round(g, 3) for side, g in gaps.items()}
        figures["final_joint_error_rad"] = {"left": float(np.max(np.abs(joints.left - q0l))),
                                            "right": float(np.max(np.abs(joints.right - q0r)))}
        print("ERROR FIGURES " + json.dumps(figures), flush=True)
        rospy.loginfo("controllers_grasp_errors: %s", json.dumps(figures))
        # the robot never dropped a command: it never held the measured angles (a sag) on its own
        for side, gap in gaps.items():
            self.assertLess(gap, COMMAND_TIMEOUT_S, f"{side} arm: {gap:.3f} s without a command")
        # completes, or fails with a reason after a known phase
        if result.success:
            self.assertEqual(list(result.phase_names), list(PHASE_NAMES))
        else:
            self.assertTrue(result.reason, "failed without a reason")
            self.assertEqual(list(result.phase_names), list(PHASE_NAMES)[:len(result.phase_names)])


if __name__ == "__main__":
    rospy.init_node("controllers_grasp_errors")
    rostest.rosrun("dualgrasp", "controllers_grasp_errors", TestGraspWithErrors)
