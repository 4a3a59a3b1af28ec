#!/usr/bin/python3
"""rostest: arm motion of mock_baxter seen through dualgrasp.robot.client (see mock_baxter_motion.test)."""
import threading
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros

from dualgrasp.robot.client import JointStateRecorder, Limb, RobotEnable, departure_time
from dualgrasp.errors import Aborted, NotEnabled, WaitTimeout
from dualgrasp.robot.kinematics import NEUTRAL_Q as NEUTRAL, load_urdf
from dualgrasp.robot.messages import matrix_from_transform
from dualgrasp.waiting import wait_for

# The mock takes a new speed ratio when its message arrives; nothing reports it back, so give
# it this long (ample on one machine) before measuring speeds.
SETTLE_S = 0.2


class MockMotion(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_mock_motion")
        cls.model = load_urdf()
        cls.left, cls.right = Limb("left"), Limb("right")
        cls.robot = RobotEnable()
        cls.robot.enable()
        cls.lower, cls.upper, cls.vel = cls.model.joint_limits("left")

    def setUp(self):
        self.robot.enable()
        for limb in (self.left, self.right):
            limb.set_speed_ratio(1.0)
            limb.set_command_timeout(0.2)
        rospy.sleep(SETTLE_S)
        self.left.move_to_positions(NEUTRAL, timeout=10.0)

    def test_a_move_reaches_target_at_limited_speed(self):
        ratio = 0.5
        self.left.set_speed_ratio(ratio)
        rospy.sleep(SETTLE_S)
        target = NEUTRAL + np.array([0.4, -0.3, 0.3, 0.3, 0.6, -0.5, 0.8])
        rec = JointStateRecorder(self.left.joint_names())
        rec.start()
        reached = self.left.move_to_positions(target, threshold=0.005, timeout=5.0)
        times, q = rec.stop()
        np.testing.assert_allclose(reached, target, atol=0.005)
        speed = np.max(np.abs(np.diff(q, axis=0)) / np.diff(times)[:, None], axis=0)
        limit = self.vel * ratio
        # Brief: measured speed <= limit x ratio + 5 % (stamps and steps share one clock).
        self.assertTrue(np.all(speed <= limit * 1.05), f"speed {speed} > limit {limit}")
        # ... and the joints really run at the limit (s0 needs 0.53 s, far longer than a tick).
        self.assertGreater(speed[0], 0.95 * limit[0])
        rospy.loginfo("measured peak speed / (limit x ratio) per joint: %s", np.round(speed / limit, 4))

    def test_b_command_timeout_holds_arm(self):
        bare = Limb("left", keep_commands=False)  # a JointCommand publisher alone, as the SDK's limb.py
        self.left.stop_keeping()  # its own kept command (the setUp's move) would be re-sent over bare's
        q0 = self.left.joint_positions()
        target = q0.copy()
        target[0] += 1.0  # 0.67 s away at 1.5 rad/s: the 0.2 s timeout must stop it first
        bare.command_positions(target)
        rospy.sleep(0.6)
        q_mid = self.left.joint_positions()
        rospy.sleep(0.3)
        q_end = self.left.joint_positions()
        moved = q_end[0] - q0[0]
        # 0.2 s at 1.5 rad/s = 0.3 rad; +-2 steps of 10 ms for message latency and tick phase.
        self.assertAlmostEqual(moved, 0.3, delta=0.03)
        np.testing.assert_allclose(q_mid, q_end, atol=1e-9)

    def test_b2_a_kept_command_outlives_the_timeout_and_an_abort_ends_only_a_stream(self):
        q0 = self.left.joint_positions()
        target = q0.copy()
        target[0] += 1.0  # 0.67 s away at 1.5 rad/s: the limb re-sends the command on the way
        self.left.command_positions(target)
        rospy.sleep(1.2)
        self.assertAlmostEqual(self.left.joint_positions()[0], target[0], delta=1e-6)
        np.testing.assert_allclose(self.left.kept_command(), target)
        self.left.abort()  # no stream: a hold (this command) stays kept
        np.testing.assert_allclose(self.left.kept_command(), target)
        times = np.array([0.0, 1.0])
        start = rospy.Time.now() + rospy.Duration(0.1)
        aborted = []

        def stream():
            try:
                self.left.stream_trajectory(times, np.array([target, q0]), start)
            except Aborted:
                aborted.append(True)

        thread = threading.Thread(target=stream)
        thread.start()
        rospy.sleep(0.5)   # 0.4 s on the way back
        self.left.abort()  # the stream's last point is forgotten: the robot's timeout stops the arm
        thread.join(2.0)
        self.assertEqual(aborted, [True])
        self.assertIsNone(self.left.kept_command())
        rospy.sleep(0.6)
        q_mid = self.left.joint_positions()
        rospy.sleep(0.3)
        np.testing.assert_allclose(self.left.joint_positions(), q_mid, atol=1e-9)
        self.assertGreater(q_mid[0] - q0[0], 0.3)  # stopped well before q0 (0.4-0.6 rad there)

    def test_c_streams_start_together_at_the_stamp(self):
        self.right.move_to_positions(NEUTRAL, timeout=10.0)
        times = np.linspace(0.0, 1.0, 11)
        path = NEUTRAL + np.outer(times, [0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5])
        start = rospy.Time.now() + rospy.Duration(0.4)
        rec = JointStateRecorder()
        rec.start()
        results = {}

        def run(limb):
            results[limb.side] = limb.stream_trajectory(times, path, start)

        threads = [threading.Thread(target=run, args=(limb,)) for limb in (self.left, self.right)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(5.0)
        for limb in (self.left, self.right):
            limb.wait_until_reached(path[-1], threshold=0.01, timeout=3.0, resend=True)
        stamps, q = rec.stop()
        for side, (first, last) in results.items():
            # The first command leaves within one 100 Hz period of the stamp (+ 20 ms for thread
            # scheduling on a loaded 2-core CI machine).
            self.assertLess(abs((first - start).to_sec()), 0.03, side)
            self.assertGreaterEqual((last - start).to_sec(), 1.0)
        t_left = departure_time(stamps, q[:, :7], threshold=0.005)
        t_right = departure_time(stamps, q[:, 7:], threshold=0.005)
        self.assertGreaterEqual(t_left, start.to_sec())
        # Skew measured from joint states: both arms leave within 3 samples (10 ms each).
        self.assertLess(abs(t_left - t_right), 0.035)
        rospy.loginfo("start skew measured from joint states: %.1f ms", 1e3 * abs(t_left - t_right))

    def test_d_abort_stops_stream(self):
        times = np.array([0.0, 5.0])
        path = np.vstack([NEUTRAL, NEUTRAL + 0.3])
        errors = []

        def run():
            try:
                self.left.stream_trajectory(times, path, rospy.Time.now())
            except Aborted as exc:
                errors.append(exc)

        thread = threading.Thread(target=run)
        thread.start()
        rospy.sleep(0.3)
        self.left.abort()
        thread.join(1.0)
        self.assertFalse(thread.is_alive())
        self.assertEqual(len(errors), 1)
        self.assertIsNotNone(errors[0].start)

    def test_e_wait_until_reached_times_out_with_error(self):
        target = NEUTRAL.copy()
        target[2] += 0.5
        with self.assertRaisesRegex(WaitTimeout, r"largest error 0\.5 rad on left_e0"):
            self.left.wait_until_reached(target, timeout=0.3)

    def test_f_out_of_limit_command_is_clipped(self):
        over = NEUTRAL.copy()
        over[3] = 3.5  # e1 upper limit 2.618
        wait_for(lambda: abs(self.left.joint_positions()[3] - self.upper[3]) < 1e-6, 5.0,
                 description="e1 at its upper limit", on_wait=lambda: self.left.command_positions(over))
        rospy.sleep(0.1)
        self.assertLessEqual(self.left.joint_positions()[3], self.upper[3] + 1e-9)

    def test_g_disabled_robot_ignores_commands(self):
        self.robot.disable()
        q0 = self.left.joint_positions()
        target = q0 + 0.2
        with self.assertRaisesRegex(NotEnabled, "disabled"):
            self.left.wait_until_reached(target, timeout=3.0, resend=True)
        np.testing.assert_allclose(self.left.joint_positions(), q0, atol=1e-9)
        self.robot.enable()
        self.left.move_to_positions(target, timeout=5.0)

    def test_h_endpoint_state_and_tf_equal_fk(self):
        # move_to_positions returns within its threshold; the last command still carries the arm
        # the rest of the way, so wait for the exact rest pose before comparing.
        q = self.left.wait_until_reached(NEUTRAL, threshold=1e-9, timeout=2.0)
        T_fk = self.model.fk("left", q)
        wait_for(lambda: np.allclose(self.left.endpoint_pose(), T_fk, atol=1e-6), 2.0,
                 description="endpoint_state of the resting arm")
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        tf = buf.lookup_transform("base", "left_gripper", rospy.Time(0), rospy.Duration(3.0))
        np.testing.assert_allclose(matrix_from_transform(tf), T_fk, atol=1e-5)


if __name__ == "__main__":
    rostest.rosrun("dualgrasp", "mock_baxter_motion", MockMotion)
