"""ros.hand_camera_calibration without a master: the live session's logic driven by a simulated
robot (the true robot of an error profile with an injected camera offset, the board rendered at
the true camera pose) recovers the offset and writes the files; refusals write nothing."""
import dataclasses
import math

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from dualgrasp.errors import WaitTimeout
from dualgrasp.perception.camera import CameraModel
from dualgrasp.perception.hand_eye import load_board, load_camera_calibration, load_hand_eye_settings, pose_error
from dualgrasp.perception.markers import make_detector
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.robot.view_poses import ViewPose, load_view_settings
from dualgrasp.ros.hand_camera_calibration import (EXIT_REFUSED, Capture, CaptureSession, nominal_camera_in_hand,
                                                   run_live, sensor_camera, usable_image)
from dualgrasp.sim.errors import TrueRobot, load_profile, sample_robot_errors
from dualgrasp.sim.hand_eye_experiment import SEED_Q, board_scene, default_calibration_error
from dualgrasp.sim.render import SceneRenderer
from dualgrasp.transforms import invert_transform

OFFSET_XYZ = np.array([0.003, -0.002, 0.0015])          # injected: the true camera in the URDF's camera frame
OFFSET_RPY = np.radians([0.8, -0.6, 1.2])


class SimulatedArm:
    """move_to / capture / clock of a robot whose hand camera is off by the injected offset."""

    def __init__(self, profile="ideal"):
        prof = load_profile(profile, seed=4)
        sample = sample_robot_errors(prof)
        sample = dataclasses.replace(sample, camera_xyz_m={"left": OFFSET_XYZ, "right": np.zeros(3)},
                                     camera_rpy_rad={"left": OFFSET_RPY, "right": np.zeros(3)})
        self.nominal = load_urdf()
        self.robot = TrueRobot(self.nominal, prof, sample)
        self.q = SEED_Q.copy()
        self.t = 100.0
        board, self.detector_config = load_board()
        self.board = board
        self.scene = board_scene(board, self.robot.pose("left", self.q, tip="hand_camera"),
                                 default_calibration_error())
        self.renderer = SceneRenderer(self.scene)
        self.moves = 0

    def move_to(self, q):
        self.q = np.asarray(q, float) + self.robot.steady_state_error("left", q)
        self.moves += 1

    def clock(self):
        self.t += 0.5
        return self.t

    def capture(self, after_s):
        T_cam = self.robot.pose("left", self.q, tip="hand_camera")
        img = cv2.cvtColor(self.renderer.render(T_base_camera=T_cam, frame_index=self.moves), cv2.COLOR_BGR2GRAY)
        return Capture(img, self.robot.nominal_pose("left", self.q, tip="hand"), after_s + 0.01,
                       self.scene.camera.nominal_model)

    def true_camera_in_hand(self):
        T_base_hand = self.robot.pose("left", self.q, tip="hand")
        return invert_transform(T_base_hand) @ self.robot.pose("left", self.q, tip="hand_camera")


@pytest.fixture(scope="module")
def arm():
    return SimulatedArm()


def test_live_session_recovers_an_injected_camera_offset(arm, tmp_path):
    logs, slept = [], []
    code = run_live(arm.nominal, arm.board, make_detector(arm.detector_config), load_hand_eye_settings(),
                    load_view_settings(count=10), arm.move_to, arm.capture, SEED_Q, tmp_path, 0.25, (1280, 800),
                    clock=arm.clock, log=lambda fmt, *a: logs.append(fmt % a), sleep=slept.append)
    assert code == 0, logs
    assert slept == [0.25] * 10    # the settling after each view's move, on the sleep given (the robot's clock)
    assert arm.moves == 11 and np.allclose(arm.q, SEED_Q)            # 10 views, then back where it started
    data = yaml.safe_load((tmp_path / "camera_to_hand.yaml").read_text())
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", data["rpy"]).as_matrix()
    T[:3, 3] = data["xyz"]
    truth = arm.true_camera_in_hand()
    before_t, before_r = pose_error(nominal_camera_in_hand(arm.nominal), truth)
    assert before_t > 0.003 and math.degrees(before_r) > 1.0          # the offset is there ...
    dt, dr = pose_error(T, truth)
    assert dt < 3e-4 and math.degrees(dr) < 0.05, (dt, math.degrees(dr))   # ... and recovered (ideal arm)
    cal = load_camera_calibration(tmp_path / "camera_calibration.yaml")
    true_cam = arm.scene.camera.true_model
    assert math.hypot(cal.camera.cx - true_cam.cx, cal.camera.cy - true_cam.cy) < 0.5
    assert abs(cal.camera.fx / true_cam.fx - 1) < 1e-3
    assert cal.provenance["views_used"] == 10 and (tmp_path / "reprojection_errors.png").is_file()
    assert any("calibrated:" in m for m in logs)


def test_too_few_views_are_refused_and_nothing_is_written(arm, tmp_path):
    logs = []
    code = run_live(arm.nominal, arm.board, make_detector(arm.detector_config), load_hand_eye_settings(),
                    load_view_settings(count=5), arm.move_to, arm.capture, SEED_Q, tmp_path / "out", 0.0, (1280, 800),
                    clock=arm.clock, log=lambda fmt, *a: logs.append(fmt % a))
    assert code == EXIT_REFUSED and not (tmp_path / "out").exists()
    assert any("too_few_views" in m for m in logs)


def test_dry_run_does_not_move(arm, tmp_path):
    moves = arm.moves
    assert run_live(arm.nominal, arm.board, make_detector(arm.detector_config), load_hand_eye_settings(),
                    load_view_settings(count=4, candidates=50), arm.move_to, arm.capture, SEED_Q, tmp_path, 0.0,
                    (1280, 800), clock=arm.clock, log=lambda *a: None, dry_run=True) == 0
    assert arm.moves == moves and not any(tmp_path.iterdir())


def test_capture_session_skips_views_without_an_image():
    view = ViewPose(np.zeros(7), np.eye(4), np.zeros(2), 0.0, 0.4, np.zeros(3))
    calls, logs = [], []

    def capture(after):
        calls.append(after)
        if len(calls) == 2:
            raise WaitTimeout("no image")
        return "capture"

    session = CaptureSession(lambda q: None, capture, 0.5, clock=lambda: 7.0, sleep=lambda s: logs.append(s),
                             log=lambda fmt, *a: logs.append(fmt % a))
    assert session.record([view, view, view]) == ["capture", "capture"]
    assert calls == [7.0] * 3 and any("view 1 skipped" in str(m) for m in logs) and logs.count(0.5) == 3


def test_sensor_camera_shifts_a_window_back():
    cam = CameraModel.from_intrinsics(403.0, 404.0, 331.3, 205.8, width=640, height=400)
    full = sensor_camera(cam, (320, 200, 640, 400), (1280, 800))
    assert (full.cx, full.cy, full.fx, full.width, full.height) == (651.3, 405.8, 403.0, 1280, 800)
    assert sensor_camera(cam, (0, 0, 0, 0), (1280, 800)) is cam


def test_an_image_is_used_only_after_the_settling_and_with_tf_at_its_stamp():
    from types import SimpleNamespace

    def pair(t):
        return (SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(to_sec=lambda: t))), "info")

    tf_from = 10.0                       # the listener's tf history starts here
    has_tf = lambda stamp: stamp.to_sec() >= tf_from  # noqa: E731
    assert usable_image(None, 5.0, has_tf) is None
    assert usable_image(pair(5.0), 5.0, has_tf) is None          # not after the settling
    assert usable_image(pair(9.99), 5.0, has_tf) is None         # older than tf's history: wait for the next
    latest = pair(10.5)
    assert usable_image(latest, 5.0, has_tf) is latest
