#!/usr/bin/python3
"""rostest (sim_world.test): the simulated workcell's world node with the mock Baxter.

a) the rendered hand camera image shows the markers where the truth topic says: detected
   corners (dualgrasp.perception.markers detector) vs the truth corners projected through the TRUE
   calibration from the TF camera pose at the image stamp;
b) moving the left arm (JointCommand stream through dualgrasp.robot.client.Limb) changes the view
   consistently: the markers move in the image and still match the projection;
c) grasp physics with the mock: both grippers closed on the ribs (IK to the truth marker poses)
   grip the bar (mock gripping, truth "held"), a synchronised lift carries it (truth z and the
   image follow), lowering and opening places it: the judge says SG and RS;
d) the Table 2 operator's hand (table2_NL4.yaml) is in the frames while the robot stands and has
   left them a second after the left arm moved (dualgrasp.sim.operator), also when the arm is back
   where it stood: the hand's truth box differs between the two frames, the rest of the image not.
"""
import json
import math
import threading
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
import yaml
from sensor_msgs.msg import Image
from std_msgs.msg import String
from std_srvs.srv import Trigger

from dualgrasp.robot.client import Gripper, Limb, RobotEnable
from dualgrasp.perception.camera import CameraModel
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.perception.markers import make_detector
from dualgrasp.resources import package_file
from dualgrasp.ros.conversions import image_to_numpy
from dualgrasp.robot.messages import matrix_from_transform, strip_leading_slash
from dualgrasp.transforms import invert_transform, make_transform, transform_points
from dualgrasp.waiting import wait_for

# Noise-free render, same TF pose for rendering and projection: the detector's corner error on
# renders is ~0.1-0.2 px RMS (bench/results/marker_corners.md); 1.5 px leaves room for blur.
CORNER_TOL_PX = 1.5
GRASP_DEPTH_M = 0.015        # tip below the marker surface (config/grasp.yaml plan/grasp_depth)
# gripper frame over a rib: z down, fingers (y) closing along the rib normal (marker x)
R_END_GRIPPER = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


class SimWorldCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_sim_world")
        cls.tf = tf2_ros.Buffer(cache_time=rospy.Duration(30.0))
        cls.listener = tf2_ros.TransformListener(cls.tf)
        cls.detector = make_detector(yaml.safe_load(open(package_file("config", "markers.yaml"))))
        cls.model = load_urdf()
        cls.limbs = {s: Limb(s) for s in ("left", "right")}
        cls.grippers = {s: Gripper(s) for s in ("left", "right")}
        RobotEnable().enable()
        cls.images = []
        cls.truth = None
        cls.cond = threading.Condition()
        rospy.Subscriber("/cameras/left_hand_camera/image", Image, cls.on_image, queue_size=1,
                         buff_size=2 ** 24)
        rospy.Subscriber("/dualgrasp/sim/truth_json", String, cls.on_truth, queue_size=10)
        rospy.wait_for_service("/dualgrasp/sim/reset", timeout=30.0)
        cls.reset = rospy.ServiceProxy("/dualgrasp/sim/reset", Trigger)
        cls.judge = rospy.ServiceProxy("/dualgrasp/sim/judge", Trigger)

    @classmethod
    def on_image(cls, msg):
        with cls.cond:
            cls.images = (cls.images + [msg])[-3:]

    @classmethod
    def on_truth(cls, msg):
        cls.truth = json.loads(msg.data)

    # ------------------------------------------------------------------ helpers
    def image_after(self, stamp, timeout=10.0):
        """First image whose stamp is later than ``stamp``."""
        def newer():
            with self.cond:
                return next((m for m in self.images if m.header.stamp > stamp), None)
        return wait_for(newer, timeout, rate=50.0, description=f"an image stamped after {stamp.to_sec():.3f}")

    def check_image_matches_truth(self, msg):
        """Detected corners vs the truth projected at the image's TF pose; returns {id: centre px}."""
        truth = self.truth
        cam = truth["camera_true"]
        model = CameraModel.from_camera_info(cam["K"], cam["D"], cam["width"], cam["height"])
        T_base_cam = matrix_from_transform(self.tf.lookup_transform(
            "base", strip_leading_slash(msg.header.frame_id), msg.header.stamp, rospy.Duration(1.0)))
        detections = {d.id: d for d in self.detector.detect(image_to_numpy(msg))}
        centres = {}
        for m in truth["markers"]:
            pts_cam = transform_points(invert_transform(T_base_cam), np.array(m["corners_base"]))
            expected = model.project(pts_cam) if np.all(pts_cam[:, 2] > 0) else None
            if expected is None or not np.all(model.in_image(expected, margin=5.0)):
                continue  # out of view (the camera rides on the left arm)
            self.assertIn(m["id"], detections, f"marker {m['id']} not detected (expected at {expected.mean(0)})")
            err = np.linalg.norm(detections[m["id"]].corners - expected, axis=1)
            self.assertLess(err.max(), CORNER_TOL_PX, f"marker {m['id']} corners off by {err} px")
            centres[m["id"]] = detections[m["id"]].center
            rospy.loginfo("marker %d: corner error vs truth max %.3f px, mean %.3f px", m["id"], err.max(), err.mean())
        self.assertTrue(centres, "no marker in view")
        return centres

    def stream_both(self, q_targets, duration):
        """Joint-linear motion of both arms to ``q_targets`` over ``duration`` s, started together."""
        start = rospy.Time.now() + rospy.Duration(0.2)
        threads = []
        for s, limb in self.limbs.items():
            q0 = limb.joint_positions()
            traj = np.asarray(q_targets[s]) if np.ndim(q_targets[s]) == 2 else np.vstack([q0, q_targets[s]])
            times = np.linspace(0.0, duration, len(traj))
            t = threading.Thread(target=limb.stream_trajectory, args=(times, traj, start))
            t.start()
            threads.append(t)
        for t in threads:
            t.join(duration + 5.0)
        for s, limb in self.limbs.items():
            final = np.asarray(q_targets[s])[-1] if np.ndim(q_targets[s]) == 2 else q_targets[s]
            limb.move_to_positions(final, threshold=0.002, timeout=5.0)

    def cartesian(self, side, T_from, T_to, q_seed, step=0.005):
        """IK waypoints (N, 7) along the straight line T_from -> T_to (same orientation)."""
        n = max(2, int(math.ceil(np.linalg.norm(T_to[:3, 3] - T_from[:3, 3]) / step)) + 1)
        out, q = [], np.asarray(q_seed, float)
        for u in np.linspace(0.0, 1.0, n):
            T = T_to.copy()
            T[:3, 3] = (1 - u) * T_from[:3, 3] + u * T_to[:3, 3]
            r = self.model.ik(side, T, q)
            self.assertTrue(r.success, f"IK failed for {side} at {T[:3, 3]}: {r.message}")
            q = r.q
            out.append(q)
        return np.array(out)

    def grasp_poses(self):
        """Gripper tip poses on each rib from the truth (end 0 -> left, end 1 -> right)."""
        obj = self.truth["objects"][0]
        yaw = obj["yaw"]
        R_end = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        poses = {}
        for m in self.truth["markers"]:
            if m["object"] == obj["name"]:
                side = "left" if m["end"] == 0 else "right"
                p = np.array(m["center_base"]) - [0.0, 0.0, GRASP_DEPTH_M]
                poses[side] = make_transform(R_end @ R_END_GRIPPER, p)
        return poses

    # ------------------------------------------------------------------ tests
    def test_a_image_matches_truth(self):
        self.assertTrue(self.reset().success)
        wait_for(lambda: self.truth is not None, 10.0, description="the truth topic")
        msg = self.image_after(rospy.Time.now())
        self.assertEqual(msg.header.frame_id, "/left_hand_camera")  # the robot's leading slash
        self.assertEqual((msg.width, msg.height), (1280, 800))
        centres = self.check_image_matches_truth(msg)
        self.assertEqual(sorted(centres), [0, 1])

    def test_b_moving_the_arm_moves_the_view(self):
        before = self.check_image_matches_truth(self.image_after(rospy.Time.now()))
        left = self.limbs["left"]
        q0 = left.joint_positions()
        q1 = q0 + np.array([0.06, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25])  # swing the shoulder, roll the wrist
        left.set_speed_ratio(1.0)
        left.move_to_positions(q1, threshold=0.002, timeout=10.0)
        after = self.check_image_matches_truth(self.image_after(rospy.Time.now()))
        shift = min(np.linalg.norm(after[i] - before[i]) for i in before)
        rospy.loginfo("arm motion moved the markers by >= %.1f px in the image", shift)
        self.assertGreater(shift, 20.0, f"markers moved only {shift:.1f} px")
        left.move_to_positions(q0, threshold=0.002, timeout=10.0)

    def test_c_grasp_lift_place_with_the_mock(self):
        self.assertTrue(self.reset().success)
        for g in self.grippers.values():
            g.calibrate(timeout=5.0)
            g.open(timeout=5.0)
        for limb in self.limbs.values():
            limb.set_speed_ratio(1.0)
        rospy.sleep(0.3)  # truth refreshed after the reset
        grasp = self.grasp_poses()
        above = {s: grasp[s].copy() for s in grasp}
        for s in above:
            above[s][2, 3] += 0.08
        q_above = {}
        for s in ("left", "right"):
            r = self.model.ik(s, above[s], self.limbs[s].joint_positions())
            self.assertTrue(r.success, r.message)
            q_above[s] = r.q
        self.stream_both(q_above, 3.0)
        descend = {s: self.cartesian(s, above[s], grasp[s], q_above[s]) for s in grasp}
        self.stream_both(descend, 1.6)
        for g in self.grippers.values():
            g.close(block=False)
        for g in self.grippers.values():
            g.wait_for_motion(0.0, timeout=5.0)
        for s, g in self.grippers.items():
            self.assertTrue(g.gripping(), f"{s} gripper is not gripping (missed={g.missed()})")
        wait_for(lambda: self.truth["objects"][0]["status"] == "held", 2.0, description="the bar held")
        z0 = self.truth["objects"][0]["position"][2]
        up = {s: grasp[s].copy() for s in grasp}
        for s in up:
            up[s][2, 3] += 0.04
        lift = {s: self.cartesian(s, grasp[s], up[s], descend[s][-1]) for s in grasp}
        self.stream_both(lift, 1.0)
        rospy.sleep(0.2)
        obj = self.truth["objects"][0]
        self.assertEqual(obj["status"], "held")
        # the bar follows the left gripper's tip (IK to 0.1 mm): 40 mm up within 2 mm
        self.assertAlmostEqual(obj["position"][2] - z0, 0.04, delta=0.002)
        seen = self.check_image_matches_truth(self.image_after(rospy.Time.now()))  # rendered where it is
        self.assertIn(0, seen)  # the left end's marker, right under the camera
        lower = {s: lift[s][::-1] for s in lift}
        self.stream_both(lower, 1.0)
        for g in self.grippers.values():
            g.open(block=False)
        for g in self.grippers.values():
            g.wait_for_motion(100.0, timeout=5.0)
        retreat = {s: descend[s][::-1] for s in descend}
        self.stream_both(retreat, 1.6)
        verdict = json.loads(self.judge().message)
        self.assertTrue(verdict["sg"], verdict)
        self.assertTrue(verdict["rs"], verdict)
        # placed where it was grasped (the test launch sets ~place_offset 0): within 3 mm
        self.assertLess(verdict["position_error"], 0.003, verdict)
        rospy.loginfo("judge: %s", verdict)

    def test_d_the_operator_hand_leaves_when_the_robot_moves(self):
        scene, variant = rospy.get_param("/sim_world/scene"), rospy.get_param("/sim_world/variant", "")
        rospy.set_param("/sim_world/scene", str(package_file("config", "scenes", "table2_NL4.yaml")))
        rospy.set_param("/sim_world/variant", "")
        try:
            self.assertTrue(self.reset().success)
            wait_for(lambda: self.truth is not None and self.truth.get("hand"), 10.0, description="the hand's truth")
            u0, v0, u1, v1 = (int(round(x)) for x in self.truth["hand"]["box_px"])
            pointing = image_to_numpy(self.image_after(rospy.Time.now())).astype(float)
            left = self.limbs["left"]
            q0 = left.joint_positions()
            left.set_speed_ratio(1.0)
            left.move_to_positions(q0 + np.array([0.06, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), threshold=0.002, timeout=10.0)
            rospy.sleep(1.2)   # the operator's reaction time (dualgrasp.sim.operator.WITHDRAW_AFTER_S) has passed
            left.move_to_positions(q0, threshold=0.002, timeout=10.0)
            withdrawn = image_to_numpy(self.image_after(rospy.Time.now())).astype(float)
            diff = np.abs(pointing - withdrawn).mean(axis=2)
            inside = np.zeros(diff.shape, bool)
            inside[v0:v1 + 1, u0:u1 + 1] = True
            rospy.loginfo("operator hand: mean change %.1f DN inside its box, %.1f DN outside",
                          diff[inside].mean(), diff[~inside].mean())
            self.assertGreater(diff[inside].mean(), 15.0, "the hand did not leave the view")
            self.assertLess(diff[~inside].mean(), 0.2 * diff[inside].mean(), "the view changed outside the hand")
        finally:
            rospy.set_param("/sim_world/scene", scene)
            rospy.set_param("/sim_world/variant", variant)
            self.reset()


if __name__ == "__main__":
    rostest.rosrun("dualgrasp", "sim_world", SimWorldCheck)
