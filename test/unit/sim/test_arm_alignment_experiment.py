"""sim.arm_alignment_experiment: the simulated arm alignment judged by the grasp. Quick cases (a
perfect hand camera calibration, 8 views, renders at supersample 2): on an ideal robot the
alignment leaves the grasps as they are (nothing to correct, within 0.3 mm); on a baxter robot it
reduces the grasp strain; the rigid fit and the correction difference against ground truth."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualgrasp.config import shipped_config_path
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.sim.arm_alignment_experiment import (ALIGNMENT_SCENE, GraspBench, correction_difference,
                                                    fit_rigid_points, floor_run, grasp_geometries,
                                                    perfect_hand_camera, run_alignment, simulate_alignment_session)
from dualgrasp.sim.errors import TrueRobot, load_profile
from dualgrasp.sim.scene import load_scene
from dualgrasp.transforms import make_transform

VIEWS = 8
#: two tables and two bar positions keep the test quick
GEOMETRIES = grasp_geometries(("scenes/table1_NL_d1.yaml", "scenes/table1_NL_d3.yaml"), (0.52, 0.62))


@pytest.fixture(scope="module")
def nominal():
    return load_urdf()


def _experiment(profile, seed, nominal):
    robot = TrueRobot(nominal, load_profile(profile, seed=seed))
    camera = perfect_hand_camera(robot, load_scene(shipped_config_path(ALIGNMENT_SCENE)).camera.true_model)
    session = simulate_alignment_session(profile, seed, VIEWS, camera=camera, robot=robot, nominal=nominal,
                                         supersample=2)
    bench = GraspBench(robot, camera, GEOMETRIES)
    floor = floor_run(bench)
    return session, bench, floor, bench.evaluate(nominal), run_alignment(session, VIEWS, bench, floor["Z"])


def test_ideal_robot_is_left_as_it_is(nominal):
    session, bench, floor, before, raw = _experiment("ideal", 0, nominal)
    flat = run_alignment(session, VIEWS, bench, floor["Z"], undistorted=True)
    assert len(session.subset(VIEWS)) == len(session.subset(VIEWS, undistorted=True)) == VIEWS   # all tags found
    for figures in (before, floor["figures"], flat.figures):
        assert np.max(figures.right_mm) < 0.3 and np.max(np.abs(figures.strain_mm)) < 0.3
        assert np.max(figures.left_mm) < 0.05
    assert flat.gates == "pass" and flat.z_error["mm"] < 0.3
    # corners of the raw (distorted) image: the detectors' straight edges bias them (up to ~0.4 px on
    # near tags off the image centre), which 8 views turn into ~0.3 mm at the lowest grasps
    assert raw.gates == "pass" and np.max(raw.figures.right_mm) < 0.6 and raw.z_error["mm"] < 0.6


def test_baxter_robot_strains_less_after_the_alignment(nominal):
    _, bench, floor, before, after = _experiment("baxter", 0, nominal)
    b, a = before.summary(), after.figures.summary()
    assert b["strain_abs_med"] > 2.0                                # the test bites: mm of strain
    assert a["strain_abs_med"] < b["strain_abs_med"]
    assert floor["figures"].summary()["strain_abs_med"] < b["strain_abs_med"]
    assert len(bench.geometries) == len(GEOMETRIES) and not bench.unreachable


def test_fit_rigid_points_recovers_a_transform():
    rng = np.random.default_rng(3)
    T = make_transform(Rotation.from_rotvec([0.01, -0.02, 0.03]).as_matrix(), [0.004, -0.002, 0.001])
    A = rng.uniform(-0.5, 0.5, (15, 3))
    B = A @ T[:3, :3].T + T[:3, 3]
    assert np.allclose(fit_rigid_points(A, B), T, atol=1e-12)


def test_correction_difference_at_the_points():
    Z = make_transform(Rotation.from_rotvec([0.0, 0.0, np.radians(0.1)]).as_matrix(), [0.001, 0.0, 0.0])
    d = correction_difference(Z, np.eye(4), [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    # at the origin 1 mm; 1 m out along x the rotation adds 1.745 mm along y
    assert d["mm"] == pytest.approx(np.hypot(1.0, 1e3 * np.sin(np.radians(0.1))), abs=2e-3)
    assert d["deg"] == pytest.approx(0.1, abs=1e-9)


def test_a_hand_camera_with_joint_offsets_places_the_camera_and_plans_the_left_arm_with_them(nominal):
    from dualgrasp.sim.arm_alignment_experiment import HandCamera

    camera_model = load_scene(shipped_config_path(ALIGNMENT_SCENE)).camera.true_model
    d = np.radians([0.0, 0.1, -0.2, 0.15, 0.1, -0.1, 0.0])
    X = np.eye(4)
    with_d, without = HandCamera(X, camera_model, "test", joint_offsets=d), HandCamera(X, camera_model, "test")
    q = np.array([-0.6, -1.0, -0.3, 1.5, 0.2, 1.1, -0.4])
    np.testing.assert_allclose(with_d.camera_in_base(nominal, q), nominal.fk("left", q + d, tip="hand"), atol=1e-12)
    np.testing.assert_allclose(without.camera_in_base(nominal, q), nominal.fk("left", q, tip="hand"), atol=1e-12)
    assert without.left_model(nominal) is nominal
    np.testing.assert_array_equal(with_d.left_model(nominal).joint_offsets("left"), d)
