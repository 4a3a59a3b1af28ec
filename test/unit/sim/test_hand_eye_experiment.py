"""sim.hand_eye_experiment: the simulated calibration recovers the camera and its place on the
hand (rendered views, the true robot of an error profile), down to the floor of the arm's errors."""
import numpy as np
import pytest

from dualgrasp.perception.hand_eye import Refusal, load_hand_eye_settings
from dualgrasp.sim.hand_eye_experiment import (calibrate_session, camera_pose_floor, default_calibration_error,
                                               simulate_session)


@pytest.fixture(scope="module")
def ideal():
    return simulate_session("ideal", 3, 10)


@pytest.fixture(scope="module")
def baxter():
    return simulate_session("baxter", 2, 10)


def test_default_calibration_error_is_the_scene_defaults():
    assert default_calibration_error() == {"focal_pct": 1.0, "principal_point_px": [2.0, -1.5],
                                           "distortion_scale": 0.9}


def test_ideal_robot_recovers_the_camera(ideal):
    r = calibrate_session(ideal, 10)
    assert r.refusal == "" and r.calibration is not None
    assert r.before["pp_px"] == pytest.approx(2.5) and r.before["focal_pct"] == pytest.approx(1.0)
    assert r.before["xyz_mm"] == 0 and r.floor["xyz_mm"] < 1e-6 and r.floor["rot_deg"] < 1e-6
    # the targets under the ideal profile (at 15 views; 10 here): 0.3 mm / 0.05 deg, 0.5 px, 0.1 %
    assert r.after["xyz_mm"] < 0.3 and r.after["rot_deg"] < 0.05
    assert r.after["pp_px"] < 0.5 and r.after["focal_pct"] < 0.1
    assert min(r.extras["tags_per_view"]) >= 30
    assert r.extras["board_plane_error_mm"] < 0.3


def test_baxter_robot_reaches_the_floor(baxter):
    r = calibrate_session(baxter, 10)
    assert r.calibration is not None
    assert r.before["xyz_mm"] > 0.3 and r.before["rot_deg"] > 0.1            # the URDF's camera pose is off
    assert r.floor["xyz_mm"] > 0.01                                          # the arm's errors leave a floor
    assert r.after["xyz_mm"] <= 1.5 * r.floor["xyz_mm"] + 0.1
    assert r.after["rot_deg"] <= 1.5 * r.floor["rot_deg"] + 0.01
    assert r.after["rot_deg"] < r.before["rot_deg"]
    assert r.after["pp_px"] < 0.5 and r.after["focal_pct"] < 0.1
    assert set(r.extras["per_method"]) == {"TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS"}


def test_floor_of_the_ideal_arm_is_zero_and_subsets_are_prefixes(ideal, baxter):
    images, truth = ideal.subset(5)
    assert len(images) == 5 and len(truth.T_base_hand_tf) == 5
    assert camera_pose_floor(truth, ideal.board, ("TSAI",))["xyz_mm"] < 1e-6
    _, t = baxter.subset(10)
    assert np.allclose(t.T_hand_camera_nominal[:3, 3], [0.03825, 0.012, 0.015355])
    with pytest.raises(ValueError, match="n_views"):
        baxter.subset(11)


def test_shipped_gates_refuse_five_views(ideal):
    r = calibrate_session(ideal, 5, load_hand_eye_settings())
    assert r.calibration is None and r.refusal.startswith(Refusal.TOO_FEW_VIEWS.value)
    assert calibrate_session(ideal, 5, load_hand_eye_settings().with_gates_off()).calibration is not None


def test_the_left_joint_zeros_are_recovered_and_the_camera_no_longer_moves_with_the_arm(baxter):
    """Under the baxter profile the joint zeros are off by tenths of a degree: estimated with the
    camera (five joints, 10 views) they come back within 0.01 deg, and the camera's error in base no
    longer changes with the arm's pose (spread), where the plain calibration leaves a millimetre."""
    import dataclasses

    free = ("left_s1", "left_e0", "left_e1", "left_w0", "left_w1")
    plain = calibrate_session(baxter, 10)
    with_zeros = calibrate_session(baxter, 10, dataclasses.replace(load_hand_eye_settings(), joint_offsets=free))
    rec = with_zeros.extras["joint_offsets"]
    assert rec["joints"] == list(free)
    np.testing.assert_allclose(rec["estimated_deg"], rec["true_deg"], atol=0.01)
    assert max(abs(v) for v in rec["true_deg"]) > 0.05                       # the test bites
    assert with_zeros.after["spread_mm"] < 0.3 < plain.after["spread_mm"]
    assert with_zeros.after["spread_deg"] < 0.5 * plain.after["spread_deg"]
    # the chains ride along with the subsets
    _, truth = baxter.subset(5)
    every_joint = tuple(f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    assert len(truth.chains) == 5 and truth.chains[0].joints == every_joint
