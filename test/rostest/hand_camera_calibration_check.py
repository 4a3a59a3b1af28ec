#!/usr/bin/python3
"""rostest (hand_camera_calibration.test): calibrate_hand_camera in the simulated workcell recovers
an injected camera offset (issue 16).

The workcell's only errors are the left hand camera's pose on the hand and five left joint zeros
(the test's error profile), which the tool is asked to estimate too (the test's settings file);
the board lies on the table under the camera (the test's scene) and camera_info is off by the
bench's amounts. This node is the judge: it reads the simulated truth (the mock's sampled errors on
dualgrasp/sim/robot_errors, its true camera on dualgrasp/sim/robot_truth, the scene's true lens),
runs ``roslaunch dualgrasp calibrate_hand_camera.launch out:=DIR views:=N`` as a user would, and
checks what the tool wrote:

- DIR/camera_to_hand.yaml: its xyz + quaternion (and its URDF rpy) give the true camera in
  ``left_hand`` within :data:`XYZ_TOL_MM` / :data:`ROT_TOL_DEG`; the injected offset itself is
  larger than :data:`MIN_INJECTED_MM` / :data:`MIN_INJECTED_DEG` (the test bites);
- DIR/camera_calibration.yaml: loadable by the perception side
  (:func:`dualgrasp.perception.hand_eye.camera_calibration_for`, what marker_detector uses for
  perception.yaml ``camera_calibration_file``); its model of the 1280x800 image has the true
  principal point within :data:`PP_TOL_PX` and the true focal lengths within :data:`FOCAL_TOL_PCT`;
- DIR/reprojection_errors.png exists;
- the calibration file's joint offsets (``dualgrasp.joint_offsets``, what the localizer places the
  camera with and the controllers plan the left arm with) are the injected zeros within
  :data:`ZEROS_TOL_DEG`, which are larger than :data:`MIN_ZERO_DEG` (the test bites).

The refusal of poor data (exit code 2, nothing written) is not run here: another start of the tool
costs ~45 s of the suite's time on a loaded machine; test/unit/ros/test_hand_camera_calibration.py
drives it (run_live with too few views).

Tolerances: with no arm error the floor of bench/results/hand_camera_calibration.md is zero, and
the bench's ``ideal`` rows at 10 views reach 0.015 (worst 0.023) mm / 0.001 (0.002) deg, principal
point 0.007 (0.012) px, focal 0.0036 (0.0046) %; the tolerances are the issue's targets for that
case (0.3 mm / 0.05 deg, 0.5 px, 0.1 %), more than 10x the bench's worst. The figures are printed
(``hand_camera_calibration: ...``).
"""
import json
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
import yaml
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Image
from std_msgs.msg import String

from dualgrasp.perception.hand_eye import camera_calibration_for, load_board, pose_error
from dualgrasp.robot.joint_chain import chain_links, sample_from_base_poses
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.robot.messages import matrix_from_transform
from dualgrasp.robot.spec import hand_camera_image_topic
from dualgrasp.ros.hand_camera_calibration import nominal_camera_in_hand
from dualgrasp.ros.truth import ERRORS_TOPIC, TruthBuffer
from dualgrasp.sim.scene import load_scene
from dualgrasp.transforms import invert_transform, make_transform
from dualgrasp.waiting import wait_for
from tool_run_utils import run_tool, tool_summary

XYZ_TOL_MM, ROT_TOL_DEG = 0.3, 0.05       # camera-to-hand after calibration [mm], [deg]
PP_TOL_PX, FOCAL_TOL_PCT = 0.5, 0.1       # principal point distance [px], larger of fx, fy [%]
MIN_INJECTED_MM, MIN_INJECTED_DEG = 3.0, 0.5   # the injected offset is at least this large
TRUTH_AGREEMENT_MM = 0.05                 # the errors document vs the truth channel
ZEROS_TOL_DEG = 0.02                      # each estimated joint zero vs the injected one [deg]
MIN_ZERO_DEG = 0.2                        # the largest injected zero is at least this large
FREE = ("left_s1", "left_e0", "left_e1", "left_w0", "left_w1")   # the joints the settings file names
CALIBRATION_TIMEOUT_S = 200.0             # wall seconds for the whole tool run
SENSOR = (1280, 800)


def _transform_from_file(doc):
    """(T from xyz + quaternion_xyzw, T from xyz + URDF rpy) of a camera_to_hand.yaml mapping."""
    xyz = np.asarray(doc["xyz"], float)
    T_q = make_transform(Rotation.from_quat(doc["quaternion_xyzw"]).as_matrix(), xyz)
    T_rpy = make_transform(Rotation.from_euler("xyz", doc["rpy"]).as_matrix(), xyz)
    return T_q, T_rpy


class HandCameraCalibrationCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_hand_camera_calibration")
        cls.scene = load_scene(rospy.get_param("~scene"))
        cls.T_true, cls.d_true = cls.true_camera_in_hand()

    def test_recovers_injected_camera_offset(self):
        views = int(rospy.get_param("~views"))
        scene, T_true = self.scene, self.T_true
        self.check_scene_holds_the_board(scene)
        T_nominal = nominal_camera_in_hand(load_urdf())
        inj_mm, inj_rad = pose_error(T_nominal, T_true)
        self.assertGreater(1e3 * inj_mm, MIN_INJECTED_MM)
        self.assertGreater(math.degrees(inj_rad), MIN_INJECTED_DEG)

        out = tempfile.mkdtemp(prefix="dualgrasp_hand_camera_")
        self.addCleanup(shutil.rmtree, out, True)
        t0 = time.monotonic()
        _, log = run_tool(self, ["roslaunch", "dualgrasp", "calibrate_hand_camera.launch", f"out:={out}",
                                 f"views:={views}", f"config:={rospy.get_param('~config')}"], CALIBRATION_TIMEOUT_S)
        wall = time.monotonic() - t0
        for name in ("camera_to_hand.yaml", "camera_calibration.yaml", "reprojection_errors.png"):
            self.assertTrue(os.path.isfile(os.path.join(out, name)), f"{name} not written:\n{log}")

        doc = yaml.safe_load(open(os.path.join(out, "camera_to_hand.yaml")))
        self.assertEqual((doc["parent_frame"], doc["child_frame"]), ("left_hand", "left_hand_camera"))
        T_q, T_rpy = _transform_from_file(doc)
        self.assertLess(1e3 * pose_error(T_q, T_rpy)[0] + math.degrees(pose_error(T_q, T_rpy)[1]), 1e-3,
                        "the file's quaternion and URDF rpy disagree")
        dt, dr = pose_error(T_q, T_true)

        calibration = camera_calibration_for({"mode": "improved",
                                              "camera_calibration_file": os.path.join(out, "camera_calibration.yaml")},
                                             source="hand_camera_calibration_check")
        self.assertIsNotNone(calibration)
        mount = calibration.camera_mount()  # what target_localizer composes with tf's base -> left_hand
        self.assertIsNotNone(mount, "camera_calibration.yaml holds no camera_to_hand for the localizer")
        self.assertEqual((mount.parent_frame, mount.child_frame), ("left_hand", "left_hand_camera"))
        self.assertLess(1e3 * pose_error(mount.T_parent_child, T_q)[0], 1e-3, "the two files' mounts disagree")
        offsets = calibration.joint_offsets()
        self.assertIsNotNone(offsets, "camera_calibration.yaml holds no joint offsets")
        self.assertEqual(offsets.joints, FREE)
        zeros_error = np.degrees(np.abs(offsets.arm_offsets() - self.d_true))
        camera = calibration.image_model(*SENSOR)
        true, nominal = scene.camera.true_model, scene.camera.nominal_model
        pp = math.hypot(camera.cx - true.cx, camera.cy - true.cy)
        focal = 100.0 * max(abs(camera.fx / true.fx - 1.0), abs(camera.fy / true.fy - 1.0))
        pp_before = math.hypot(nominal.cx - true.cx, nominal.cy - true.cy)
        focal_before = 100.0 * max(abs(nominal.fx / true.fx - 1.0), abs(nominal.fy / true.fy - 1.0))
        line = (f"hand_camera_calibration: {views} views, tool {wall:.1f} s wall; camera-to-hand error "
                f"{1e3 * inj_mm:.3f} mm / {math.degrees(inj_rad):.3f} deg (injected) -> {1e3 * dt:.3f} mm / "
                f"{math.degrees(dr):.4f} deg; principal point {pp_before:.2f} -> {pp:.3f} px; focal "
                f"{focal_before:.2f} -> {focal:.4f} %; joint zeros injected "
                f"{np.degrees(self.d_true).round(4).tolist()} deg, error {zeros_error.round(4).tolist()} deg; "
                f"tool summary: {tool_summary(log, 'calibrated:')}")
        rospy.loginfo(line)  # the test's log keeps the figures also when the test passes
        print(line, flush=True)
        self.assertLess(1e3 * dt, XYZ_TOL_MM, line)
        self.assertLess(math.degrees(dr), ROT_TOL_DEG, line)
        self.assertLess(pp, PP_TOL_PX, line)
        self.assertLess(focal, FOCAL_TOL_PCT, line)
        self.assertEqual((camera.width, camera.height), SENSOR)
        self.assertGreater(np.max(np.degrees(np.abs(self.d_true))), MIN_ZERO_DEG)
        self.assertLess(np.max(zeros_error), ZEROS_TOL_DEG, line)

    # ------------------------------------------------------------------ helpers
    def check_scene_holds_the_board(self, scene):
        """The test scene's free markers are the shipped board (config/calibration_board.yaml) laid
        out rigidly: tag centres at the board's distances from tag 0 (the scene file is written
        out; a changed board file must be carried over)."""
        board, _ = load_board()
        markers = {m.id: m for m in scene.free_markers}
        self.assertEqual(sorted(markers), sorted(board.ids))
        centres = {i: m.T_base_marker[:2, 3] for i, m in markers.items()}
        for i in board.ids:
            self.assertAlmostEqual(markers[i].size, board.tag_size_m)
            want = np.linalg.norm(board.tag_center(i)[:2] - board.tag_center(board.ids[0])[:2])
            self.assertAlmostEqual(np.linalg.norm(centres[i] - centres[board.ids[0]]), want, delta=1e-5)

    @classmethod
    def true_camera_in_hand(cls):
        """The true ``T_hand_camera`` (4, 4) and the left arm's joint zeros d (7,) [rad] (the URDF
        at q + d is the true arm: RobotModel.with_joint_offsets' convention): the URDF's camera moved
        by the mock's sampled camera error and the negated sampled zeros (its robot_errors document),
        checked against the truth channel's true camera and tf's links with the zeros moved."""
        docs = []
        errors_sub = rospy.Subscriber("/" + ERRORS_TOPIC, String, lambda m: docs.append(json.loads(m.data)))
        truth = TruthBuffer("/dualgrasp/sim/robot_truth")
        tf = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        listener = tf2_ros.TransformListener(tf)
        wait_for(lambda: docs and truth.received, 60.0, description="the mock's robot errors and truth")
        sample = docs[-1]["sample"]
        offset = make_transform(Rotation.from_euler("xyz", sample["camera_rpy_rad"]["left"]).as_matrix(),
                                sample["camera_xyz_m"]["left"])
        model = load_urdf()
        T_true = nominal_camera_in_hand(model) @ offset
        d_true = -np.asarray(sample["joint_zero_offsets_rad"]["left"], float)
        rospy.wait_for_message(hand_camera_image_topic(), Image, timeout=60.0)  # the world runs
        T_base_camera, stamp = truth.pose("left_hand_camera", None)
        links = chain_links(model, "left", model.arm_joint_names("left"), tip="hand")
        poses = {f: matrix_from_transform(tf.lookup_transform("base", f, stamp, rospy.Duration(10.0)).transform)
                 for f in links.frames}
        T_base_hand = sample_from_base_poses(links, poses).pose(d_true)
        T_seen = invert_transform(T_base_hand) @ T_base_camera
        for sub in (errors_sub, truth._sub, listener):   # 100 Hz of truth and /tf: not for the rest of the test
            sub.unregister()
        agreement_mm = 1e3 * pose_error(T_seen, T_true)[0]
        assert agreement_mm < TRUTH_AGREEMENT_MM, f"errors document and truth channel differ by {agreement_mm} mm"
        return T_true, d_true


if __name__ == "__main__":
    rostest.rosrun("dualgrasp", "hand_camera_calibration", HandCameraCalibrationCheck)
