"""robot.presentation_poses: the right gripper's presentations of its tag below the left hand
camera are reachable on the nominal model, keep the tag where the settings say (height, offset,
yaw, tilt), honour the visibility predicate, spread over the ranges and are ordered for short moves."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualgrasp.errors import ConfigError, KinematicsError
from dualgrasp.robot.kinematics import load_urdf, pose_errors
from dualgrasp.robot.presentation_poses import (PresentationSettings, generate_presentation_poses,
                                                load_presentation_settings, presented_tag_pose)
from dualgrasp.transforms import make_transform

START_LEFT = np.array([-0.598, -1.320, -0.390, 1.445, 0.095, 1.464, -0.202])    # grasp.yaml plan.start_left
START_RIGHT = np.array([0.179, -1.338, 0.247, 1.457, -0.057, 1.458, -0.359])    # grasp.yaml plan.start_right
#: the nominal tag mount: on the gripper's side at hand level, facing up when the gripper points down
X_NOMINAL = make_transform(Rotation.from_euler("xyz", [math.pi, 0.0, 0.0]).as_matrix(), [0.0, 0.07, -0.12])
SETTINGS = PresentationSettings(count=12, center_offset_m=(0.0, -0.15), aim_spread_m=0.10, height_range_m=(0.20, 0.45),
                                max_yaw_deg=45.0, max_tilt_deg=20.0, candidates=300)


@pytest.fixture(scope="module")
def model():
    return load_urdf()


@pytest.fixture(scope="module")
def camera(model):
    return model.fk("left", START_LEFT, tip="hand_camera")


@pytest.fixture(scope="module")
def poses(model, camera):
    return generate_presentation_poses(model, camera, X_NOMINAL, SETTINGS, START_RIGHT)


def test_presented_tag_pose_faces_up_below_the_camera(camera):
    T = presented_tag_pose(camera, [0.02, -0.1], 0.3, 0.0, 0.0, 0.0)
    assert np.allclose(T[:3, 3], camera[:3, 3] + [0.02, -0.1, -0.3])
    assert np.allclose(T[:3, :3], np.eye(3))
    T = presented_tag_pose(camera, [0.0, 0.0], 0.3, math.radians(30), math.radians(10), math.radians(-5))
    assert math.degrees(math.acos(T[2, 2])) == pytest.approx(math.hypot(10, 5), abs=0.1)   # tilt off base +z
    assert math.degrees(math.atan2(T[1, 0], T[0, 0])) == pytest.approx(30.0, abs=1.0)        # yaw (x axis in xy)


def test_presentations_are_reachable_and_carry_the_tag(model, poses):
    lower, upper, _ = model.joint_limits("right")
    assert len(poses) == SETTINGS.count and sorted(p.rank for p in poses) == list(range(SETTINGS.count))
    for p in poses:
        pos, rot = pose_errors(p.T_base_gripper, model.fk("right", p.q))
        assert pos < 2e-4 and rot < 2e-3
        assert np.all(p.q >= lower - 1e-9) and np.all(p.q <= upper + 1e-9)
        assert np.allclose(p.T_base_gripper @ X_NOMINAL, p.T_base_tag, atol=1e-12)


def test_presentations_stay_in_the_ranges_and_spread_over_them(camera, poses):
    heights = np.array([p.height_m for p in poses])
    assert np.all(heights >= 0.20 - 1e-12) and np.all(heights <= 0.45 + 1e-12)
    assert heights.max() - heights.min() > 0.5 * 0.25                       # near and far
    assert np.allclose([camera[2, 3] - p.T_base_tag[2, 3] for p in poses], heights)
    offsets = np.array([p.T_base_tag[:2, 3] - camera[:2, 3] for p in poses])
    assert np.all(np.abs(offsets - [0.0, -0.15]) <= 0.10 + 1e-12)
    yaws = np.array([p.yaw_deg for p in poses])
    tilts = np.array([p.tilt_deg for p in poses])
    assert np.all(np.abs(yaws) <= 45 + 1e-9) and np.all(np.abs(tilts) <= 20 + 1e-9)
    assert yaws.max() - yaws.min() > 60 and np.all(tilts.max(0) - tilts.min(0) > 25)   # rotations about 3 axes


def test_presentations_are_ordered_for_short_moves(poses):
    steps = [float(np.max(np.abs(b.q - a.q))) for a, b in zip(poses, poses[1:])]
    assert max(steps) < 1.5


def test_the_visibility_predicate_is_honoured(model, camera):
    left_half = lambda T: T[1, 3] > camera[1, 3] - 0.15   # noqa: E731 (only tags left of the middle offset)
    six = PresentationSettings(**{**SETTINGS.__dict__, "count": 6})
    poses = generate_presentation_poses(model, camera, X_NOMINAL, six, START_RIGHT, visible=left_half)
    assert len(poses) == 6 and all(left_half(p.T_base_tag) for p in poses)
    with pytest.raises(KinematicsError, match="reachable and in view"):
        generate_presentation_poses(model, camera, X_NOMINAL, SETTINGS, START_RIGHT, visible=lambda T: False)


@pytest.mark.parametrize("change, match", [({"count": 0}, "count"), ({"candidates": 5}, "candidates"),
                                           ({"height_range_m": (0.3, 0.2)}, "height_range_m"),
                                           ({"height_range_m": (0.0, 0.2)}, "height_range_m"),
                                           ({"center_offset_m": (0.0,)}, "center_offset_m"),
                                           ({"max_tilt_deg": 70.0}, "max_tilt_deg"),
                                           ({"max_yaw_deg": -1.0}, "max_yaw_deg")])
def test_bad_settings_are_refused(change, match):
    with pytest.raises(ValueError, match=match):
        PresentationSettings(**{**SETTINGS.__dict__, **change})


def test_the_shipped_views_load_and_refuse_unknown_keys(tmp_path):
    shipped = load_presentation_settings()
    assert shipped.count == 15 and shipped.height_range_m == (0.20, 0.45)
    assert load_presentation_settings(count=8).count == 8
    f = tmp_path / "mine.yaml"
    f.write_text("views:\n  count: 9\n  heigth_range_m: [0.2, 0.3]\n")
    with pytest.raises(ConfigError, match="views.heigth_range_m"):
        load_presentation_settings(f)
    f.write_text("views:\n  count: 9\n")
    assert load_presentation_settings(f).count == 9
