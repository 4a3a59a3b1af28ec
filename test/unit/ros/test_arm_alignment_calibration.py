"""ros.arm_alignment_calibration without a master: the live procedure's logic driven by a simulated
robot (the true robot of an error profile whose arm mounts are off, the tag rendered on the TRUE
right gripper at its true mount) recovers the correction the left camera sees and writes the
file the controllers load; refusals write nothing; the dry run moves only the left arm."""
import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from dualgrasp.perception.arm_alignment import load_arm_alignment, load_arm_alignment_settings
from dualgrasp.perception.hand_eye import pose_error
from dualgrasp.perception.markers import make_detector
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.robot.presentation_poses import load_presentation_settings
from dualgrasp.ros.arm_alignment_calibration import (EXIT_REFUSED, camera_setup, run_live, tag_visibility)
from dualgrasp.ros.hand_camera_calibration import Capture
from dualgrasp.sim.errors import TrueRobot, load_profile, sample_robot_errors
from dualgrasp.sim.render import SceneRenderer
from dualgrasp.sim.scene import load_scene
from dualgrasp.transforms import invert_transform

SCENE = Path(__file__).resolve().parents[2] / "rostest" / "config" / "arm_alignment_scene.yaml"

START_LEFT = np.array([-0.598, -1.320, -0.390, 1.445, 0.095, 1.464, -0.202])    # grasp.yaml plan.start_left
START_RIGHT = np.array([0.179, -1.338, 0.247, 1.457, -0.057, 1.458, -0.359])
MOUNT_XYZ = {"left": np.array([0.0015, -0.001, 0.002]), "right": np.array([-0.002, 0.0025, -0.001])}
MOUNT_RPY = {"left": np.radians([0.2, -0.15, 0.3]), "right": np.radians([-0.25, 0.2, -0.35])}
GRID = np.array([[x, y, z] for x in (0.5, 0.62, 0.75) for y in (-0.05, 0.05, 0.15) for z in (-0.35, -0.1, 0.1)])


class SimulatedArms:
    """Both arms of a robot whose mounts are off (no other error): moves, captures and a clock."""

    def __init__(self):
        prof = load_profile("ideal", seed=0)
        sample = dataclasses.replace(sample_robot_errors(prof), mount_xyz_m=MOUNT_XYZ, mount_rpy_rad=MOUNT_RPY)
        self.nominal = load_urdf()
        self.robot = TrueRobot(self.nominal, prof, sample)
        self.q = {"left": np.array([-0.3, -0.9, 0.0, 1.2, 0.0, 1.0, 0.0]), "right": START_RIGHT.copy()}
        self.start = {s: q.copy() for s, q in self.q.items()}
        # the rostest's scene: config/scenes/arm_alignment.yaml with camera_info true (no hand camera
        # calibration here: the check isolates the alignment)
        self.scene = load_scene(SCENE)
        self.renderer = SceneRenderer(self.scene, supersample=2)
        self.t, self.frames, self.moves = 100.0, 0, {"left": 0, "right": 0}
        self.X_true = self.scene.gripper_markers[0].T_gripper_marker

    def mover(self, side):
        def move(q):
            self.q[side] = np.asarray(q, float).copy()
            self.moves[side] += 1
        return move

    def clock(self):
        self.t += 0.5
        return self.t

    def capture(self, after_s):
        T_cam = self.robot.pose("left", self.q["left"], tip="hand_camera")
        gripper = self.robot.pose("right", self.q["right"])
        self.frames += 1
        img = cv2.cvtColor(self.renderer.render(T_base_camera=T_cam, frame_index=self.frames,
                                                gripper_poses={"right": gripper}), cv2.COLOR_BGR2GRAY)
        return Capture(img, self.robot.nominal_pose("left", self.q["left"], tip="hand"), after_s + 0.01,
                       self.scene.camera.nominal_model, (0, 0, 0, 0),
                       {"right_gripper": self.robot.nominal_pose("right", self.q["right"])})

    def true_correction(self):
        """inv(M_left) @ M_right: the right arm as the left camera sees it (mount errors only)."""
        M = {s: self.robot.pose(s, self.q[s]) @ invert_transform(self.robot.nominal_pose(s, self.q[s]))
             for s in ("left", "right")}
        return invert_transform(M["left"]) @ M["right"]


def _run(arms, out, count=10, **kwargs):
    model = arms.nominal
    camera_mount, camera_for = camera_setup(model, None, log=lambda *a: None)
    settings = kwargs.pop("settings", load_arm_alignment_settings())
    return run_live(model, settings, load_presentation_settings(count=count),
                    make_detector(settings.tag.detector_config()), arms.mover("left"), arms.mover("right"),
                    arms.capture, START_LEFT, arms.start["left"], arms.start["right"], camera_mount, camera_for,
                    out, 0.5, clock=arms.clock, sleep=lambda s: None, log=lambda *a: None, **kwargs)


@pytest.fixture(scope="module")
def arms():
    return SimulatedArms()


def test_live_procedure_recovers_the_arms_mount_errors(arms, tmp_path):
    out = tmp_path / "arm_alignment.yaml"
    assert _run(arms, out) == 0
    alignment = load_arm_alignment(out)
    Z_true = arms.true_correction()
    Z = alignment.corrections()["right"]
    moved = lambda T: GRID @ T[:3, :3].T + T[:3, 3]   # noqa: E731
    injected_mm = 1e3 * np.max(np.linalg.norm(moved(Z_true) - GRID, axis=1))
    error_mm = 1e3 * np.max(np.linalg.norm(moved(Z) - moved(Z_true), axis=1))
    assert injected_mm > 5.0                          # the test bites
    assert error_mm < 0.6                             # arm_alignment.test's tolerance
    assert np.degrees(pose_error(Z, Z_true)[1]) < 0.06
    x_m, x_rad = pose_error(alignment.T_gripper_tag, arms.X_true)
    assert 1e3 * x_m < 1.5 and np.degrees(x_rad) < 0.5
    assert alignment.describe().startswith("right arm corrected by")
    # both arms are back where they started
    assert np.allclose(arms.q["left"], arms.start["left"]) and np.allclose(arms.q["right"], arms.start["right"])


def test_poor_data_are_refused_and_nothing_is_written(arms, tmp_path):
    out = tmp_path / "arm_alignment.yaml"
    assert _run(arms, out, count=5) == EXIT_REFUSED     # the gate wants 8 views
    assert not out.exists()


def test_dry_run_moves_only_the_left_arm_and_brings_it_back(arms, tmp_path):
    before = dict(arms.moves)
    out = tmp_path / "arm_alignment.yaml"
    assert _run(arms, out, dry_run=True) == 0
    assert arms.moves["right"] == before["right"] and arms.moves["left"] == before["left"] + 2
    assert not out.exists() and np.allclose(arms.q["left"], arms.start["left"])


def test_tag_visibility_wants_the_whole_tag_facing_the_camera(arms):
    model = arms.nominal
    T_cam = model.fk("left", START_LEFT, tip="hand_camera")
    camera = arms.scene.camera.true_model
    visible = tag_visibility(camera, T_cam, 0.05, 5.0)
    below = np.eye(4)
    below[:3, 3] = T_cam[:3, 3] + [0.0, 0.0, -0.3]
    assert visible(below)
    upside_down = below.copy()
    upside_down[:3, :3] = np.diag([1.0, -1.0, -1.0])     # its face towards the floor
    assert not visible(upside_down)
    far_off = below.copy()
    far_off[:3, 3] += [0.0, -1.0, 0.0]                   # outside the image
    assert not visible(far_off)
