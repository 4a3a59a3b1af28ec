#!/usr/bin/python3
"""rostest (safety_peers.test, issue 17): one controller stalls or dies while both grippers hold
the bar, in the simulated workcell; the other stops its arm before the bar is torn, the goal
fails with that reason, and ``release`` puts the bar down onto the table.

1. The auxiliary stalls (SIGSTOP) in the place phase, as in the issue: the left arm goes on
   alone until the gripper distance changed by the hold tolerance (2 mm); the main stops it.
   Measured: the time from the divergence's onset to the left arm standing still, and the
   largest change of the gripper distance (within the tolerance + one sample; the world's
   pull-out limit is 4 mm). The stalled
   auxiliary is then killed (SIGKILL: a resumed one must not move anyway; roslaunch restarts it).
2. The auxiliary is killed (SIGKILL) during the lift: the main stops the left arm at once.
3. The main is killed (SIGKILL) during the place: the auxiliary stops the right arm (relative
   pose or the main's silent heartbeat); the restarted main says on dualgrasp/main/state that its
   predecessor died mid-goal (phase place) and releases the bar.
4. The main stalls (SIGSTOP) in the place for 1 s and resumes (SIGCONT): the auxiliary stops the
   right arm; the resumed main does not jump its left arm ahead to where its trajectory would
   be by now (its streaming loop stops after a gap over controller/max_command_gap).
Every test ends with release and move_to_start and asserts the invariants of
safety_test_utils (never torn, never let go above the table).
"""
import os
import signal
import time

import rospy
import rostest
from std_msgs.msg import String

from safety_test_utils import WorkcellTest, STATE_NAMES, assert_stopped_in_time, node_pid, sigkill
from dualgrasp.control.outcomes import Failure

# Divergence onset (0.5 mm) -> arm still: 1.5 mm more at the holding speed (<= 75 mm/s: 20 ms) to the
# 2 mm tolerance, + <= 1 sample to see it + the hold command + one mock step (10 ms each); 0.1 s for a
# loaded machine.
STOP_LATENCY_S = 0.1
# The place starts 0.3 s (start margin) after its feedback; its speed peaks ~0.6 s later.
INTO_PLACE_S = 0.3 + 0.5
RESUME_JUMP_RAD = 0.005
INTO_LIFT_S = 0.3 + 0.8


class TestPeers(WorkcellTest):
    def _fault_in(self, phase, delay, fault):
        """Grasp, wait ``delay`` s into ``phase``, run ``fault()``; returns (the ROS time of the
        lift's feedback: the grasp reference, the fault's ROS time)."""
        cell = self.cell
        cell.recorder.start()
        cell.send_goal()
        t_lift = cell.wait_phase("lift")
        cell.wait_phase(phase)
        time.sleep(delay)
        t_fault = rospy.get_time()
        fault()
        return t_lift, t_fault

    def _log_stop(self, what, analysis, verdict):
        rospy.loginfo("%s: divergence onset -> stop %s s, max gripper distance change %.2f mm, max relative "
                      "displacement %.2f mm (allowed %.1f mm); judge max stretch %.2f mm, squeeze %.2f mm, "
                      "rotation %.3f rad", what,
                      None if analysis["onset_to_stop_s"] is None else round(analysis["onset_to_stop_s"], 3),
                      1000 * analysis["max_distance_change_m"], 1000 * analysis["max_displacement_m"],
                      1000 * analysis["displacement_allowed_m"], 1000 * verdict["max_stretch"],
                      1000 * verdict["max_squeeze"], verdict["max_hold_rotation"])

    def test_1_aux_stalls_in_the_place(self):
        cell = self.cell
        pid = node_pid("/aux_controller")
        try:
            t_ref, t_fault = self._fault_in("place", INTO_PLACE_S, lambda: os.kill(pid, signal.SIGSTOP))
            state, result = cell.result(timeout=15.0)
            time.sleep(0.3)
            times, Q = cell.recorder.stop()
        finally:
            sigkill(pid)  # a stalled controller never resumes its trajectory; roslaunch restarts it
        rospy.loginfo("aux stalled: %s %s", STATE_NAMES[state], result.reason)
        self.assertEqual(STATE_NAMES[state], "ABORTED")
        self.assertIn(result.failure, (Failure.HOLD_BREACH, Failure.PEER_SILENT), result.reason)
        self.assertIn("phase place", result.reason)
        self.assertIn("while holding the object", result.reason)
        analysis = cell.recorder.stop_analysis(times, Q, t_ref, t_fault, moving_side="left")
        verdict = cell.judge()
        self._log_stop("aux stalled in the place", analysis, verdict)
        cell.assert_safe(self, verdict)
        self.assertIsNotNone(analysis["onset_to_stop_s"], f"the grips did not diverge: {analysis}")
        self.assertLess(analysis["onset_to_stop_s"], STOP_LATENCY_S, analysis)
        assert_stopped_in_time(self, analysis)
        cell.wait_controller("/aux_controller")
        verdict = cell.recover(self)
        rospy.loginfo("after the aux stall + release: judge %s", verdict)

    def test_2_aux_killed_in_the_lift(self):
        cell = self.cell
        pid = node_pid("/aux_controller")
        t_ref, t_fault = self._fault_in("lift", INTO_LIFT_S, lambda: sigkill(pid))
        state, result = cell.result(timeout=15.0)
        time.sleep(0.3)
        times, Q = cell.recorder.stop()
        rospy.loginfo("aux killed: %s %s", STATE_NAMES[state], result.reason)
        self.assertEqual(STATE_NAMES[state], "ABORTED")
        self.assertIn("auxiliary", result.reason)
        self.assertIn("phase lift", result.reason)
        self.assertLess(cell.arms_still(), 1e-4, "an arm still moves")
        analysis = cell.recorder.stop_analysis(times, Q, t_ref, t_fault, moving_side="left")
        verdict = cell.judge()
        self._log_stop("aux killed in the lift", analysis, verdict)
        cell.assert_safe(self, verdict)
        assert_stopped_in_time(self, analysis)
        cell.wait_controller("/aux_controller")
        cell.recover(self)

    def test_3_main_killed_in_the_place(self):
        cell = self.cell
        pid = node_pid("/main_controller")
        t_ref, t_fault = self._fault_in("place", INTO_PLACE_S, lambda: sigkill(pid))
        time.sleep(1.5)  # the auxiliary's watch has done its work long before
        times, Q = cell.recorder.stop()
        self.assertLess(cell.arms_still(), 1e-4, "an arm still moves after the main died")
        analysis = cell.recorder.stop_analysis(times, Q, t_ref, t_fault, moving_side="right")
        verdict = cell.judge()
        self._log_stop("main killed in the place", analysis, verdict)
        cell.assert_safe(self, verdict)
        self.assertIsNone(verdict["release_lift"], "a gripper let go after the main died")
        assert_stopped_in_time(self, analysis)
        if analysis["onset_to_stop_s"] is not None:  # the right arm diverged before the aux stopped it
            self.assertLess(analysis["onset_to_stop_s"], STOP_LATENCY_S, analysis)
        cell.wait_controller("/main_controller")
        # the restarted main says that its predecessor died mid-goal (the auxiliary's heartbeat told it)
        state = rospy.wait_for_message("dualgrasp/main/state", String, timeout=30.0).data
        rospy.loginfo("the restarted main's state: %s", state)
        self.assertIn("the previous main controller died mid-goal", state)
        self.assertIn("phase place", state)
        verdict = cell.recover(self)
        rospy.loginfo("after the main kill + release by the restarted main: judge %s", verdict)

    def test_4_main_stalls_in_the_place_and_resumes(self):
        cell = self.cell
        pid = node_pid("/main_controller")
        try:
            t_ref, t_fault = self._fault_in("place", INTO_PLACE_S, lambda: os.kill(pid, signal.SIGSTOP))
            time.sleep(1.0)
            q_stalled = cell.recorder.latest().copy()
        finally:
            os.kill(pid, signal.SIGCONT)
        state, result = cell.result(timeout=15.0)
        time.sleep(0.5)
        times, Q = cell.recorder.stop()
        rospy.loginfo("main stalled 1 s: %s %s", STATE_NAMES[state], result.reason)
        self.assertEqual(STATE_NAMES[state], "ABORTED")
        self.assertIn("phase place", result.reason)
        jump = float(abs(Q[-1][:7] - q_stalled[:7]).max())
        rospy.loginfo("left arm after the resume: %.4f rad from where it stood", jump)
        # the rest of the place would move it centimetres (several 0.01 rad); at most a hold on the
        # angles of a sample or two before the stall is allowed
        self.assertLess(jump, RESUME_JUMP_RAD, "the resumed main moved its arm on")
        analysis = cell.recorder.stop_analysis(times, Q, t_ref, t_fault, moving_side="right")
        verdict = cell.judge()
        self._log_stop("main stalled in the place", analysis, verdict)
        cell.assert_safe(self, verdict)
        assert_stopped_in_time(self, analysis)
        cell.recover(self)


if __name__ == "__main__":
    rospy.init_node("safety_test")
    # SAFETY_ONLY=<module>.<class>.<method> runs one test (to repeat one while debugging)
    rostest.rosrun("dualgrasp", "safety_peers", os.environ.get("SAFETY_ONLY") or TestPeers)
