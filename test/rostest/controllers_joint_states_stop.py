#!/usr/bin/python3
"""Joint states stop mid-grasp (mock joint_states_stop_after_s): the running phase is stopped
with a 'joint states' reason, and a new goal is refused at once (no motion on stale data)."""
import time
import unittest

import rospy
import rostest

from controller_test_utils import ControllerClient, JointWatch, target_array


class TestJointStatesStop(unittest.TestCase):
    def test_stop_and_refuse(self):
        ctl = ControllerClient()
        joints = JointWatch()
        ctl.move_to_start()  # may or may not finish before the joint states stop
        ctl.publish(target_array())
        result = ctl.grasp(timeout=90.0)
        self.assertFalse(result.success)
        self.assertIn("joint states", result.reason)
        self.assertGreater(time.monotonic() - joints.received, 0.2, "joint states still arriving?")
        t0 = time.monotonic()
        ctl.publish(target_array())
        again = ctl.grasp(timeout=30.0)
        self.assertFalse(again.success)
        self.assertIn("stale", again.reason)
        self.assertEqual(len(again.phase_names), 0)
        self.assertLess(time.monotonic() - t0, 5.0)


if __name__ == "__main__":
    rospy.init_node("controllers_joint_states_stop_test")
    rostest.rosrun("dualgrasp", "controllers_joint_states_stop", TestJointStatesStop)
