#!/usr/bin/python3
"""rostest (sim_closed_loop.test): one full closed-loop grasp in the simulated workcell.

Rendered camera -> marker detector -> target localizer (depth, grasp points) -> main/auxiliary
controllers -> mock Baxter, with the world's grasp physics judging the outcome: the action
succeeds and the judge reports SG and RS, the bar placed near its intended pose.
"""
import json
import unittest

import actionlib
import rospy
import rostest
from geometry_msgs.msg import Vector3
from std_srvs.srv import Trigger

from dualgrasp.msg import GraspObjectAction, GraspObjectGoal, GraspTargetArray
from dualgrasp.waiting import wait_for

PLACE_OFFSET = (0.0, 0.05, 0.0)  # = the test launch's sim_world ~place_offset
# The localizer's grasp points are ~3-4 mm off on these renders (depth model + nominal
# calibration errors); the bar lands where the fingers centred it: allow 1 cm.
PLACE_TOL_M = 0.01


class SimClosedLoop(unittest.TestCase):
    def test_grasp_is_sg_and_rs(self):
        rospy.init_node("test_sim_closed_loop")
        targets = []
        rospy.Subscriber("/dualgrasp/targets", GraspTargetArray, lambda m: targets.append(m))
        wait_for(lambda: targets and targets[-1].targets, 60.0, description="grasp targets from perception")
        client = actionlib.SimpleActionClient("/dualgrasp/grasp", GraspObjectAction)
        self.assertTrue(client.wait_for_server(rospy.Duration(30.0)), "no grasp action server")
        goal = GraspObjectGoal(target_index=GraspObjectGoal.AUTO_SELECT, use_place_offset=True,
                               place_offset=Vector3(*PLACE_OFFSET))
        client.send_goal(goal)
        self.assertTrue(client.wait_for_result(rospy.Duration(120.0)), "no grasp result in 120 s")
        result = client.get_result()
        rospy.wait_for_service("/dualgrasp/sim/judge", timeout=5.0)
        verdict = json.loads(rospy.ServiceProxy("/dualgrasp/sim/judge", Trigger)().message)
        rospy.loginfo("grasp result: success=%s reason=%r; judge: %s", result.success, result.reason, verdict)
        self.assertTrue(result.success, result.reason)
        self.assertTrue(verdict["sg"], verdict["reason"])
        self.assertTrue(verdict["rs"], verdict["reason"])
        self.assertLess(verdict["position_error"], PLACE_TOL_M, verdict)


if __name__ == "__main__":
    rostest.rosrun("dualgrasp", "sim_closed_loop", SimClosedLoop)
