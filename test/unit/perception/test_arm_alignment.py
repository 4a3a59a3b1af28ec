"""perception.arm_alignment against ground truth: synthetic views of a tag on the right gripper under
the left hand camera (Baxter's 1280x800 model with its distortion), 0.1 px corner noise.

Truth: Z (the right arm's correction) 3 mm / 0.4 deg off the identity, X (the tag on the gripper)
2 mm / 1 deg off the nominal mount the fit starts from. Accuracy of Z is measured where it is used:
the largest distance between Z_est @ p and Z_true @ p over grasp-like points p of the right gripper's
workspace under the camera (a 0.3 x 0.4 x 0.2 m box around the views).
"""
import dataclasses
import math
import time

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from dualgrasp.errors import ConfigError
from dualgrasp.perception import arm_alignment as aa
from dualgrasp.perception.camera import BAXTER_LEFT_HAND_1280x800
from dualgrasp.perception.hand_eye import CalibrationRefused, pose_error
from dualgrasp.perception.markers import make_detector, marker_image
from dualgrasp.robot.view_poses import REFERENCE_CAMERA_ROTATION
from dualgrasp.transforms import invert_transform, make_transform

CAMERA = BAXTER_LEFT_HAND_1280x800
SETTINGS = aa.load_arm_alignment_settings()
TAG = SETTINGS.tag
X_NOMINAL = SETTINGS.T_gripper_tag_nominal
#: the left hand camera straight down over the right arm's side of the table (the start pose's)
T_BASE_CAMERA = make_transform(REFERENCE_CAMERA_ROTATION, [0.62, 0.12, 0.30])
#: the right gripper pointing down (its z = base -z), fingers' line along base y
R_GRIPPER_DOWN = Rotation.from_euler("x", math.pi).as_matrix()
NOISE_PX = 0.1


def _perturbation(mm, deg, seed):
    rng = np.random.default_rng(seed)
    axis_t, axis_r = rng.normal(size=3), rng.normal(size=3)
    return make_transform(Rotation.from_rotvec(math.radians(deg) * axis_r / np.linalg.norm(axis_r)).as_matrix(),
                          1e-3 * mm * axis_t / np.linalg.norm(axis_t))


# the right arm's correction about its mount (near base (0.06, -0.26, 0.4)), 3 mm / 0.4 deg
Z_TRUE = make_transform(np.eye(3), [0.06, -0.26, 0.4]) @ _perturbation(3.0, 0.4, 1) \
    @ make_transform(np.eye(3), [-0.06, 0.26, -0.4])
X_TRUE = X_NOMINAL @ _perturbation(2.0, 1.0, 2)
WORKSPACE = np.array([[x, y, z] for x in np.linspace(0.47, 0.77, 4) for y in np.linspace(-0.08, 0.32, 5)
                      for z in np.linspace(-0.15, 0.05, 3)])


def _gripper_poses(n=15, seed=3, max_yaw_deg=45.0, max_tilt_deg=20.0, tilt=True, yaw=True):
    """Gripper poses that put the tag under the camera: yaw about the gripper's z, tilts about its
    x and y, the tag 0.15-0.35 m below the camera and up to 0.08 m off its axis."""
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(n):
        ux, uy, uz = rng.uniform(-1, 1, 3)
        angles = [math.radians(max_tilt_deg) * ux * tilt, math.radians(max_tilt_deg) * uy * tilt,
                  math.radians(max_yaw_deg) * uz * yaw]
        R = R_GRIPPER_DOWN @ Rotation.from_euler("xyz", angles).as_matrix()
        tag_at = T_BASE_CAMERA[:3, 3] + np.array([*rng.uniform(-0.08, 0.08, 2), -rng.uniform(0.15, 0.35)])
        poses.append(make_transform(R, tag_at - R @ X_NOMINAL[:3, 3]))
    return poses


def _corners(T_base_gripper, Z=Z_TRUE, X=X_TRUE, camera=CAMERA):
    T = invert_transform(T_BASE_CAMERA) @ Z @ T_base_gripper @ X
    return camera.project(TAG.object_points() @ T[:3, :3].T + T[:3, 3])


def _views(n=15, seed=3, noise_px=NOISE_PX, **kwargs):
    rng = np.random.default_rng(100 + seed)
    views = []
    for i, G in enumerate(_gripper_poses(n, seed, **kwargs)):
        uv = _corners(G) + rng.normal(0.0, noise_px, (4, 2))
        assert CAMERA.in_image(uv, 5.0).all()
        views.append(aa.TagView(uv, T_BASE_CAMERA, G, CAMERA, f"view{i:02d}"))
    return views


def _z_error_mm(Z):
    a = WORKSPACE @ Z[:3, :3].T + Z[:3, 3]
    b = WORKSPACE @ Z_TRUE[:3, :3].T + Z_TRUE[:3, 3]
    return 1e3 * float(np.max(np.linalg.norm(a - b, axis=1)))


def _solve(views, settings=SETTINGS):
    return aa.solve_arm_alignment(views, TAG.size, X_NOMINAL, settings)


# ============================================================================ settings
def test_shipped_settings():
    s = SETTINGS
    assert (s.tag.family, s.tag.id, s.tag.size) == ("tag36h11", 100, 0.05)
    np.testing.assert_allclose(s.T_gripper_tag_nominal[:3, 3], [0.0, 0.07, -0.12])
    # the tag's normal along the gripper's -z
    np.testing.assert_allclose(s.T_gripper_tag_nominal[:3, 2], [0.0, 0.0, -1.0], atol=1e-8)
    assert s.min_views == 8 and s.max_correction_mm == 20.0 and s.max_correction_deg == 3.0


def test_settings_partial_mapping_is_laid_over_the_shipped_file():
    s = aa.load_arm_alignment_settings(mapping={"gates": {"min_views": 10}, "tag": {"id": 7},
                                                "views": {"count": 3}})
    assert s.min_views == 10 and s.tag.id == 7 and s.tag.size == 0.05
    assert s.max_reprojection_rms_px == SETTINGS.max_reprojection_rms_px


@pytest.mark.parametrize("mapping,key", [
    ({"gatez": {}}, "gatez"),
    ({"gates": {"min_view": 3}}, "gates.min_view"),
    ({"estimation": {"f_scale": 1.0}}, "estimation.f_scale"),
    ({"tag": {"sizes": 0.05}}, "tag.sizes"),
    ({"tag_in_gripper": {"quat": [0, 0, 0, 1]}}, "tag_in_gripper.quat"),
])
def test_settings_refuse_unknown_keys(mapping, key):
    with pytest.raises(ConfigError) as info:
        aa.load_arm_alignment_settings(mapping=mapping)
    assert info.value.key == key and key.split(".")[-1] in str(info.value)


@pytest.mark.parametrize("mapping", [
    {"gates": {"min_views": 2}}, {"estimation": {"loss": "l2"}}, {"tag": {"family": "tag99"}},
    {"tag": {"size": 0.0}}, {"tag_in_gripper": {"xyz": [0.0, float("nan"), 0.0]}}, {"gates": "strict"},
])
def test_settings_refuse_bad_values(mapping):
    with pytest.raises(ConfigError):
        aa.load_arm_alignment_settings(mapping=mapping)


def test_settings_file_names_the_file(tmp_path):
    bad = tmp_path / "mine.yaml"
    bad.write_text(yaml.safe_dump({"estimation": {"no_such": 1}}))
    with pytest.raises(ConfigError) as info:
        aa.load_arm_alignment_settings(bad)
    assert "mine.yaml" in str(info.value) and "estimation.no_such" in str(info.value)


# ============================================================================ the fit
def test_recovers_the_correction_and_the_tag_mount():
    views = _views()
    t0 = time.perf_counter()
    result = _solve(views)
    elapsed = time.perf_counter() - t0
    z_err = _z_error_mm(result.T_seen_urdf)
    z_ang = math.degrees(pose_error(Z_TRUE, result.T_seen_urdf)[1])
    x_mm, x_rad = pose_error(X_TRUE, result.T_gripper_tag)
    print(f"\nZ {z_err:.3f} mm (workspace max) {z_ang:.4f} deg; X {1e3 * x_mm:.3f} mm {math.degrees(x_rad):.3f} deg; "
          f"rms {result.residuals.rms_px:.3f} px; {elapsed:.2f} s; sd {result.uncertainty}; {result.cross_check}")
    assert z_err < 0.5
    assert z_ang < 0.05
    assert 1e3 * x_mm < 1.0
    assert math.degrees(x_rad) < 0.2
    # the residuals are the noise's: 0.1 px per coordinate = 0.14 px per corner
    assert 0.08 < result.residuals.rms_px < 0.2
    assert len(result.residuals.per_view_rms_px) == 15 and result.residuals.max_px < 0.6
    assert result.views == 15 and result.side == "right" and result.gripper_frame == "right_gripper"
    # the true correction moves the views' gripper positions by about 3-4 mm
    assert 2.0 < result.correction_mm < 6.0
    spread = result.rotation_spread_deg
    assert spread[2] > 60.0 and spread[0] > 25.0 and spread[1] > 25.0
    assert elapsed < 10.0


def test_uncertainty_matches_the_scatter():
    """The reported sd against the scatter of the correction over noise draws (within a factor 2)."""
    errors, sds = [], []
    for seed in range(6):
        rng_views = _views(seed=3, noise_px=0.0)
        rng = np.random.default_rng(seed)
        noisy = [aa.TagView(v.corners_px + rng.normal(0, NOISE_PX, (4, 2)), v.T_base_camera, v.T_base_gripper,
                            v.camera) for v in rng_views]
        r = _solve(noisy, SETTINGS.with_gates_off())
        centre = np.mean([v.T_base_gripper[:3, 3] for v in noisy], axis=0)
        errors.append(1e3 * ((r.T_seen_urdf[:3, :3] @ centre + r.T_seen_urdf[:3, 3])
                             - (Z_TRUE[:3, :3] @ centre + Z_TRUE[:3, 3])))
        sds.append(r.uncertainty.correction_position_sd_mm)
    scatter = np.sqrt(np.mean(np.square(errors), axis=0))
    sd = np.mean(sds, axis=0)
    assert np.all(sd > 0.0)
    assert np.all(scatter < 2.5 * sd + 0.02), (scatter, sd)
    assert np.all(sd < 2.5 * scatter + 0.02), (scatter, sd)


def test_robust_loss_bounds_an_outlier_corner():
    """One corner 5 px off (a finger over it): the soft_l1 fit stays within 0.25 mm where a plain
    least-squares fit moves 3x as far."""
    views = _views()
    c = views[4].corners_px.copy()
    c[2] += [4.0, -3.0]
    views[4] = aa.TagView(c, views[4].T_base_camera, views[4].T_base_gripper, CAMERA)
    robust = _z_error_mm(_solve(views).T_seen_urdf)
    plain = _z_error_mm(_solve(views, dataclasses.replace(SETTINGS, loss="linear")).T_seen_urdf)
    assert robust < 0.25 and plain > 2.0 * robust, (robust, plain)


def test_cross_check_agrees():
    result = _solve(_views())
    c = result.cross_check
    assert c is not None and not c.error, c
    # an algebraic method on per-view PnP poses, whose tilts 0.1 px of corner noise already turns by
    # tenths of a degree: a coarse check only (exact without noise: test_noise_free_views_fit_exactly)
    assert c.correction_difference_mm < 10.0 and c.tag_difference_mm < 10.0 and c.correction_difference_deg < 1.5
    off = _solve(_views(), dataclasses.replace(SETTINGS, cross_check=False))
    assert off.cross_check is None


def test_noise_free_views_fit_exactly():
    result = _solve(_views(noise_px=0.0))
    assert result.residuals.rms_px < 1e-4
    assert result.cross_check.correction_difference_mm < 1e-6 and result.cross_check.tag_difference_mm < 1e-6
    assert _z_error_mm(result.T_seen_urdf) < 1e-3
    assert 1e3 * pose_error(X_TRUE, result.T_gripper_tag)[0] < 1e-3


def test_corrections_and_summary():
    result = _solve(_views())
    corr = result.corrections()
    assert list(corr) == ["right"]
    np.testing.assert_array_equal(corr["right"], result.T_seen_urdf)
    s = result.summary()
    assert s["views"] == 15 and s["side"] == "right"
    assert len(s["residuals"]["per_view_rms_px"]) == 15
    yaml.safe_dump(s)     # plain types only


# ============================================================================ refusals
def _refusal(views, settings=SETTINGS):
    with pytest.raises(aa.AlignmentRefused) as info:
        _solve(views, settings)
    assert isinstance(info.value, CalibrationRefused)
    return info.value


def test_refuses_too_few_views():
    err = _refusal(_views(5))
    assert err.reason is aa.AlignmentRefusal.TOO_FEW_VIEWS and "5 views" in str(err)


def test_refuses_views_without_rotation_spread():
    err = _refusal(_views(tilt=False, yaw=False))
    assert err.reason is aa.AlignmentRefusal.ROTATION_SPREAD


def test_refuses_views_turned_about_one_axis_only():
    err = _refusal(_views(tilt=False))
    assert err.reason is aa.AlignmentRefusal.ROTATION_SPREAD and "x 0.0, y 0.0, z" in str(err)


def test_why_two_axes_are_needed():
    """Turned about its z only, the tag's height on the gripper and the correction's translation along
    the gripper's axis trade off exactly: the fit is not determined, which its sd says."""
    result = _solve(_views(tilt=False), SETTINGS.with_gates_off())
    print(f"\nyaw only: Z off by {_z_error_mm(result.T_seen_urdf):.2f} mm, sd {result.uncertainty}")
    assert max(result.uncertainty.correction_position_sd_mm) > 1.0


def test_refuses_a_corrupted_view_set():
    """tf's gripper poses of other images (shuffled): nothing rigid explains the corners."""
    views = _views()
    rng = np.random.default_rng(5)
    order = rng.permutation(len(views))
    shuffled = [aa.TagView(v.corners_px, v.T_base_camera, views[j].T_base_gripper, v.camera)
                for v, j in zip(views, order)]
    err = _refusal(shuffled)
    assert err.reason is aa.AlignmentRefusal.REPROJECTION and "RMS" in str(err)


def test_refuses_an_implausible_correction():
    """The right arm 50 mm off where the URDF puts it: fitted (the corners are consistent), refused."""
    Z_far = make_transform(np.eye(3), [0.03, -0.04, 0.0])
    views = [aa.TagView(_corners(G, Z=Z_far), T_BASE_CAMERA, G, CAMERA) for G in _gripper_poses()]
    err = _refusal(views)
    assert err.reason is aa.AlignmentRefusal.IMPLAUSIBLE_CORRECTION and "50.0 mm" in str(err)
    # the fit itself found it: with the gates off
    result = _solve(views, SETTINGS.with_gates_off())
    assert abs(result.correction_mm - 50.0) < 0.1


def test_bad_arguments():
    views = _views()
    with pytest.raises(ValueError):
        aa.solve_arm_alignment(views, 0.0, X_NOMINAL, SETTINGS)
    with pytest.raises(ValueError):
        aa.solve_arm_alignment(views + ["view"], TAG.size, X_NOMINAL, SETTINGS)
    with pytest.raises(ValueError):
        aa.TagView(np.zeros((3, 2)), T_BASE_CAMERA, np.eye(4), CAMERA)


# ============================================================================ files
def test_file_round_trip(tmp_path):
    result = _solve(_views())
    path = aa.write_arm_alignment(tmp_path / "sub" / "arm_alignment.yaml", result, source="unit test")
    text = path.read_text()
    assert text.startswith("# Arm alignment written by dualgrasp")
    assert "arm_alignment_file" in text and "FK' = Z @ FK" in text
    assert not [p for p in path.parent.iterdir() if p.name != path.name]     # no temporary file left
    back = aa.load_arm_alignment(path)
    np.testing.assert_allclose(back.T_seen_urdf, result.T_seen_urdf, atol=1e-9, rtol=0)
    np.testing.assert_allclose(back.T_gripper_tag, result.T_gripper_tag, atol=1e-9, rtol=0)
    assert back.tag == result.tag and back.views == result.views and back.side == "right"
    assert back.residuals == result.residuals and back.uncertainty == result.uncertainty
    assert back.camera_frame == "left_hand_camera" and back.gripper_frame == "right_gripper"
    np.testing.assert_allclose(back.rotation_spread_deg, result.rotation_spread_deg, atol=1e-9)
    assert back.cross_check == result.cross_check and back.created == result.created
    assert back.correction_mm == result.correction_mm
    data = yaml.safe_load(text)["arm_alignment"]
    assert set(data["correction"]) == {"xyz", "rpy"} and data["source"] == "unit test"


def _written(tmp_path):
    path = aa.write_arm_alignment(tmp_path / "a.yaml", _solve(_views()))
    return path, yaml.safe_load(path.read_text())


@pytest.mark.parametrize("edit,key", [
    (lambda d: d["arm_alignment"].pop("correction"), "arm_alignment.correction"),
    (lambda d: d["arm_alignment"]["correction"].pop("rpy"), "arm_alignment.correction.rpy"),
    (lambda d: d["arm_alignment"]["correction"].__setitem__("xyz", [0.0, float("nan"), 0.0]),
     "arm_alignment.correction.xyz"),
    (lambda d: d["arm_alignment"]["tag_in_gripper"].__setitem__("rpy", [0.0, float("inf"), 0.0]),
     "arm_alignment.tag_in_gripper.rpy"),
    (lambda d: d["arm_alignment"]["correction"].__setitem__("xyz", [0.0, 1.0]), "arm_alignment.correction.xyz"),
    (lambda d: d["arm_alignment"]["correction"].__setitem__("quat", [0, 0, 0, 1]), "arm_alignment.correction.quat"),
    (lambda d: d["arm_alignment"].__setitem__("side", "middle"), "arm_alignment.side"),
    (lambda d: d["arm_alignment"].__setitem__("extra", 1), "arm_alignment.extra"),
    (lambda d: d["arm_alignment"]["tag"].__setitem__("size", -1.0), "arm_alignment.tag"),
    (lambda d: d["arm_alignment"]["residuals"].pop("rms_px"), "arm_alignment.residuals.rms_px"),
    (lambda d: d["arm_alignment"].__setitem__("views", "many"), "arm_alignment.views"),
    (lambda d: d.__setitem__("other", {}), "other"),
    (lambda d: d.pop("arm_alignment"), "arm_alignment"),
])
def test_bad_files_are_refused_naming_file_and_key(tmp_path, edit, key):
    path, data = _written(tmp_path)
    edit(data)
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as info:
        aa.load_arm_alignment(path)
    assert info.value.key == key, str(info.value)
    assert "a.yaml" in str(info.value)


def test_unreadable_file(tmp_path):
    with pytest.raises(ConfigError):
        aa.load_arm_alignment(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("arm_alignment: [1, 2")
    with pytest.raises(ConfigError):
        aa.load_arm_alignment(tmp_path / "bad.yaml")


# ============================================================================ detection
def _tag_image(corners, size=(1280, 800), cell_px=12):
    """The tag (id 100) drawn so that its black square's corners land on ``corners`` (4, 2) [px,
    pixel centres at integers], on a grey background."""
    img = marker_image(TAG.family, TAG.id, cell_px=cell_px, quiet_zone_cells=2)
    n = img.shape[0]
    lo, hi = 2 * cell_px - 0.5, n - 2 * cell_px - 0.5   # the black square's outer edges in the drawing
    src = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], np.float32)   # TL, TR, BR, BL as printed
    H = cv2.getPerspectiveTransform(src, np.asarray(corners, np.float32))
    return cv2.warpPerspective(img, H, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                               borderValue=128)


def test_detect_tag_view_finds_the_corners():
    corners = np.array([[600.3, 380.7], [690.1, 372.4], [698.6, 462.2], [607.9, 470.8]])
    image = _tag_image(corners)
    detector = make_detector(TAG.detector_config())
    G = _gripper_poses(1)[0]
    view = aa.detect_tag_view(image, CAMERA, TAG.id, detector, T_BASE_CAMERA, G, name="v0",
                              border_margin_px=SETTINGS.border_margin_px)
    assert view is not None and view.name == "v0"
    err = np.linalg.norm(view.corners_px - corners, axis=1)
    assert err.max() < 0.3, err
    np.testing.assert_array_equal(view.T_base_gripper, G)
    # another id, or a tag at the image's edge: no view
    assert aa.detect_tag_view(image, CAMERA, 5, detector, T_BASE_CAMERA, G) is None
    edge = corners - corners[:, 0].min() + 2.0
    assert aa.detect_tag_view(_tag_image(edge), CAMERA, TAG.id, detector, T_BASE_CAMERA, G,
                              border_margin_px=SETTINGS.border_margin_px) is None
    with pytest.raises(ValueError):
        aa.detect_tag_view(image[:400], CAMERA, TAG.id, detector, T_BASE_CAMERA, G)
