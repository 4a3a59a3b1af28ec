#!/usr/bin/python3
"""rostest (arm_alignment.test): calibrate_arm_alignment in the simulated workcell recovers the two
arms' injected mount errors as the left hand camera sees them (issue 16).

The workcell's only errors are the arms' mounts on the torso (the test's error profile); the tag
sits on the TRUE right gripper at the test scene's true mount (about 1-2 mm / 1 deg from the
nominal one of config/arm_alignment.yaml); camera_info is the true lens. This node is the judge:
it reads the truth (the true grippers on dualgrasp/sim/robot_truth beside tf's), runs
``roslaunch dualgrasp calibrate_arm_alignment.launch out:=FILE views:=N`` as a user would, and
checks the file the tool wrote:

- the correction Z: with only mount errors, the true right arm is M_right @ its URDF pose and the
  left camera sees the world through M_left (M = true pose @ inv(tf's) of a frame of that arm, the
  same at any joint angles), so what the left camera sees of the right arm is
  Z_true = inv(M_left) @ M_right @ the URDF's; the file's Z moves points of the right arm's
  workspace (a grid over the Table 1 grasp region) within :data:`Z_TOL_MM` of where Z_true moves
  them, and its rotation is within :data:`Z_TOL_DEG`; the injected Z itself moves them more than
  :data:`MIN_INJECTED_MM` (the test bites);
- the tag's mount in the gripper: within :data:`X_TOL_MM` / :data:`X_TOL_DEG` of the scene's truth;
- the file loads (dualgrasp.perception.arm_alignment.load_arm_alignment, what main_controller reads).

Tolerances: the tag's corners land within ~0.02 px of the truth in the renderer (0.034 px worst,
test/unit/sim/test_render.py); found in the undistorted image (the shipped
``estimation.undistorted_detection``) they give a reprojection RMS of 0.02 px, and this run recovers Z
to 0.014 mm / 0.0012 deg and the mount to < 0.01 mm / 0.005 deg (on the raw image: 0.40 mm / 0.044
deg, 0.08 mm / 0.06 deg). The tolerances are 10x the undistorted figures and below the raw-image
ones, so the test also guards the undistorted detection. The figures are printed (``arm_alignment: ...``).
"""
import math
import os
import shutil
import tempfile
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from sensor_msgs.msg import Image

from dualgrasp.perception.arm_alignment import load_arm_alignment
from dualgrasp.perception.hand_eye import pose_error
from dualgrasp.robot.messages import matrix_from_transform
from dualgrasp.robot.spec import hand_camera_image_topic
from dualgrasp.ros.truth import TruthBuffer
from dualgrasp.sim.scene import load_scene
from dualgrasp.transforms import invert_transform
from tool_run_utils import run_tool, tool_summary

Z_TOL_MM, Z_TOL_DEG = 0.2, 0.02      # the correction at the grasp region's points [mm], its rotation [deg]
X_TOL_MM, X_TOL_DEG = 0.5, 0.2       # the tag's mount on the gripper [mm], [deg]
MIN_INJECTED_MM = 2.0                # the injected correction moves the grasp region's points at least this
TOOL_TIMEOUT_S = 240.0               # wall seconds for the whole tool run
#: points of the right arm's workspace where Z is compared: the Table 1 grasp region (base, m)
GRID = np.array([[x, y, z] for x in (0.50, 0.62, 0.75) for y in (-0.05, 0.05, 0.15) for z in (-0.35, -0.1, 0.1)])


def moved(T, points):
    return points @ T[:3, :3].T + T[:3, 3]


class ArmAlignmentCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_arm_alignment")
        cls.scene = load_scene(rospy.get_param("~scene"))
        cls.Z_true = cls.true_correction()

    def test_recovers_injected_mount_errors(self):
        views = int(rospy.get_param("~views"))
        markers = [m for m in self.scene.gripper_markers if m.side == "right"]
        self.assertEqual(len(markers), 1, "the test scene must carry one tag on the right gripper")
        X_true = markers[0].T_gripper_marker
        injected = float(np.max(np.linalg.norm(moved(self.Z_true, GRID) - GRID, axis=1)))
        self.assertGreater(1e3 * injected, MIN_INJECTED_MM)

        out_dir = tempfile.mkdtemp(prefix="dualgrasp_arm_alignment_")
        self.addCleanup(shutil.rmtree, out_dir, True)
        out = os.path.join(out_dir, "arm_alignment.yaml")
        t0 = time.monotonic()
        code, log = run_tool(self, ["roslaunch", "dualgrasp", "calibrate_arm_alignment.launch", f"out:={out}",
                                    f"views:={views}"], TOOL_TIMEOUT_S)
        wall = time.monotonic() - t0
        self.assertTrue(os.path.isfile(out), f"{out} not written (exit {code}):\n{log}")
        alignment = load_arm_alignment(out)
        Z = alignment.corrections()["right"]
        z_mm = 1e3 * float(np.max(np.linalg.norm(moved(Z, GRID) - moved(self.Z_true, GRID), axis=1)))
        z_deg = math.degrees(pose_error(Z, self.Z_true)[1])
        x_m, x_rad = pose_error(alignment.T_gripper_tag, X_true)
        line = (f"arm_alignment: {views} views, tool {wall:.1f} s wall; correction at the grasp region "
                f"{1e3 * injected:.2f} mm (injected) -> {z_mm:.3f} mm off, rotation {z_deg:.4f} deg off; tag mount "
                f"{1e3 * x_m:.2f} mm / {math.degrees(x_rad):.3f} deg off; tool: {tool_summary(log, 'arm alignment:')}")
        rospy.loginfo(line)
        print(line, flush=True)
        self.assertLess(z_mm, Z_TOL_MM, line)
        self.assertLess(z_deg, Z_TOL_DEG, line)
        self.assertLess(1e3 * x_m, X_TOL_MM, line)
        self.assertLess(math.degrees(x_rad), X_TOL_DEG, line)

    # ------------------------------------------------------------------ helpers
    @classmethod
    def true_correction(cls):
        """``inv(M_left) @ M_right`` (4, 4) from the truth channel's grippers and tf's at one stamp."""
        truth = TruthBuffer("/dualgrasp/sim/robot_truth")
        tf = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        listener = tf2_ros.TransformListener(tf)
        rospy.wait_for_message(hand_camera_image_topic(), Image, timeout=60.0)   # the world runs
        M = {}
        for side in ("left", "right"):
            T_true, stamp = truth.pose(f"{side}_gripper", None)
            seen = tf.lookup_transform("base", f"{side}_gripper", stamp, rospy.Duration(10.0))
            M[side] = T_true @ invert_transform(matrix_from_transform(seen.transform))
        for sub in (truth._sub, listener):   # 100 Hz of truth and /tf: not for the rest of the test
            sub.unregister()
        return invert_transform(M["left"]) @ M["right"]


if __name__ == "__main__":
    rostest.rosrun("dualgrasp", "arm_alignment", ArmAlignmentCheck)
