"""perception.hand_eye against ground truth: synthetic board views (exact projections of a known
camera, camera-in-hand and board), with and without pixel noise; the quality gates; the files."""
import math

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from dualgrasp.errors import ConfigError
from dualgrasp.perception.camera import BAXTER_LEFT_HAND_1280x800, CameraModel
from dualgrasp.perception.hand_eye import (HAND_EYE_METHODS, BoardView, CalibrationRefused, CameraMount, Refusal,
                                           board_image, camera_mount_for,
                                           board_consistency, board_plane, calibrate_hand_camera,
                                           calibrate_intrinsics, check_quality, detect_board, drop_outlier_tags,
                                           load_board, load_camera_calibration, load_hand_eye_settings,
                                           plot_reprojection_errors, pose_error, refine_jointly, rotation_spread_deg,
                                           solve_hand_eye, write_board_image, write_camera_calibration,
                                           write_camera_to_hand)
from dualgrasp.perception.markers import make_detector
from dualgrasp.transforms import invert_transform, make_transform

TRUE = BAXTER_LEFT_HAND_1280x800
#: the URDF's left_hand -> left_hand_camera, moved by 1.5 mm and 0.6 deg (a robot's true camera)
X_TRUE = make_transform(Rotation.from_euler("xyz", [0.004, -0.008, -1.5708 + 0.006]).as_matrix(),
                        [0.03825 + 0.001, 0.012 - 0.0008, 0.015355 + 0.0006])
BOARD_IN_BASE = make_transform(Rotation.from_euler("z", 0.2).as_matrix(), [0.65, 0.12, -0.10])
REFERENCE = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])   # camera looking down


def nominal_camera():
    """The robot's camera_info: focal +1 %, principal point (+2, -1.5) px, D x 0.9."""
    return CameraModel.from_intrinsics(TRUE.fx * 1.01, TRUE.fy * 1.01, TRUE.cx + 2.0, TRUE.cy - 1.5, D=TRUE.D * 0.9)


def camera_poses(n, rng, tilt_deg=30.0, roll_deg=45.0):
    """n camera poses 0.4 m from the board centre looking at points near it, turned about all axes."""
    out = []
    for k in range(n):
        angles = np.radians(rng.uniform(-1, 1, 3) * [tilt_deg, tilt_deg, roll_deg]) if k else np.zeros(3)
        R = REFERENCE @ Rotation.from_euler("XYZ", angles).as_matrix()
        aim = BOARD_IN_BASE[:3, 3] + np.r_[rng.uniform(-0.08, 0.08, 2), 0.0]
        out.append(make_transform(R, aim - 0.4 * rng.uniform(0.85, 1.15) * R[:, 2]))
    return out


def synthetic_views(board, n=15, noise_px=0.0, seed=0, hand_error=None, **pose_args):
    """Board views of the TRUE camera at poses whose tf hand pose is ``T_base_camera @ inv(X_TRUE)``
    (times ``hand_error(k)`` if given: an arm error), corners projected exactly (+ noise)."""
    rng = np.random.default_rng(seed)
    ids = np.array(board.ids)
    obj = np.vstack([board.tag_corners(i) for i in ids])
    views = []
    for k, T_base_cam in enumerate(camera_poses(n, rng, **pose_args)):
        T_cam_board = invert_transform(T_base_cam) @ BOARD_IN_BASE
        P = obj @ T_cam_board[:3, :3].T + T_cam_board[:3, 3]
        uv = TRUE.project(P) + rng.normal(0.0, noise_px, (len(P), 2))
        inside = TRUE.in_image(uv, margin=5.0)
        keep = np.repeat([inside[4 * j:4 * j + 4].all() for j in range(len(ids))], 4)
        H = T_base_cam @ invert_transform(X_TRUE)
        if hand_error is not None:
            H = H @ hand_error(k)
        views.append(BoardView(uv[keep], obj[keep], np.repeat(ids, 4)[keep], H, f"view{k:02d}"))
    return views


@pytest.fixture(scope="module")
def board():
    return load_board()[0]


@pytest.fixture(scope="module")
def settings():
    return load_hand_eye_settings()


# ---------------------------------------------------------------------------- board
def test_board_corners_ids_and_outline(board):
    assert board.ids == list(range(48)) and board.rows == 6 and board.cols == 8
    assert board.pitch_m == pytest.approx(0.065)
    c = board.tag_corners(0)             # bottom-left tag: TL, TR, BR, BL as printed (x right, y up)
    assert np.allclose(c[0] - c[3], [0, 0.05, 0]) and np.allclose(c[1] - c[0], [0.05, 0, 0])
    assert np.allclose(board.tag_center(0), [-3.5 * 0.065, -2.5 * 0.065, 0])
    assert np.allclose(board.tag_center(9) - board.tag_center(0), [0.065, 0.065, 0])  # row 1, column 1
    assert np.allclose(np.abs(board.outline()).max(axis=0), [board.extent_m[0] / 2, board.extent_m[1] / 2, 0])
    with pytest.raises(ValueError, match="not on the board"):
        board.tag_center(48)


def test_board_file_is_strict_and_sets_the_detector(tmp_path):
    bad = tmp_path / "board.yaml"
    bad.write_text("board: {colums: 5}\n")
    with pytest.raises(ConfigError, match=r"board\.colums.*board\.yaml|board\.yaml.*board\.colums"):
        load_board(bad)
    kalibr = tmp_path / "kalibr.yaml"
    kalibr.write_text("board: {rows: 6, cols: 6, tag_size_m: 0.088, border_bits: 2}\ndetector: {tag_decimate: 1.0}\n")
    b, det = load_board(kalibr)
    assert (b.rows, b.cols, b.tag_size_m, b.tag_spacing) == (6, 6, 0.088, 0.3)   # the rest from the shipped file
    assert det.backend == "aruco" and det.marker_border_bits == 2 and det.aruco_dictionary == "DICT_APRILTAG_36h11"
    with pytest.raises(ConfigError, match="backend"):
        load_board(mapping={"detector": {"backend": "aruco"}})
    assert load_board()[1].backend == "apriltag"


def test_settings_file_is_strict(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("gates: {min_view: 3}\n")
    with pytest.raises(ConfigError, match=r"gates\.min_view"):
        load_hand_eye_settings(f)
    s = load_hand_eye_settings(mapping={"estimation": {"methods": ["tsai"]}})
    assert s.methods == ("TSAI",) and s.min_views == load_hand_eye_settings().min_views


# ---------------------------------------------------------------------------- estimation
def test_noise_free_views_give_the_exact_answer(board, settings):
    views = synthetic_views(board, n=12)
    res = calibrate_hand_camera(views, board, nominal_camera(), settings)
    assert np.allclose(res.camera.K, TRUE.K, atol=1e-3)                # px
    assert np.allclose(res.camera.D, TRUE.D, atol=1e-6)
    assert res.intrinsics.rms_px < 1e-3
    for s in res.solutions:                                           # every method is exact on exact data
        dt, dr = pose_error(s.T_hand_camera, X_TRUE)
        assert dt < 1e-5 and dr < 1e-5, (s.method, dt, dr)
    assert {s.method for s in res.solutions} == set(HAND_EYE_METHODS)
    assert res.residual.point_rms_mm < 1e-3
    dt, dr = pose_error(res.T_base_board, BOARD_IN_BASE)
    assert dt < 1e-5 and dr < 1e-5
    assert res.plane.table_z_m == pytest.approx(-0.10, abs=1e-6) and res.plane.tilt_deg < 1e-3


def test_noisy_views_within_stated_tolerances(board, settings):
    """0.05 px corner noise (the detector's on renders: 0.02-0.05 px): camera-in-hand within
    0.1 mm / 0.01 deg, principal point within 0.05 px, focal within 0.01 %."""
    res = calibrate_hand_camera(synthetic_views(board, n=15, noise_px=0.05, seed=3), board, nominal_camera(), settings)
    dt, dr = pose_error(res.T_hand_camera, X_TRUE)
    assert dt < 1e-4 and math.degrees(dr) < 0.01, (dt, math.degrees(dr))
    assert math.hypot(res.camera.cx - TRUE.cx, res.camera.cy - TRUE.cy) < 0.05
    assert abs(res.camera.fx / TRUE.fx - 1) < 1e-4 and abs(res.camera.fy / TRUE.fy - 1) < 1e-4
    assert res.intrinsics.rms_px == pytest.approx(0.05 * math.sqrt(2), rel=0.2)
    assert res.summary()["hand_eye_method"] == res.method


def test_methods_are_ranked_by_board_consistency(board):
    views = synthetic_views(board, n=10, noise_px=0.05, seed=1)
    intr = calibrate_intrinsics(views, nominal_camera())
    sols = solve_hand_eye([v.T_base_hand for v in views], intr.T_camera_board, board.outline())
    spreads = [s.residual.point_rms_mm for s in sols]
    assert spreads == sorted(spreads)
    # the residual is what board_consistency says of that answer, and the truth is more consistent than a wrong one
    hands = [v.T_base_hand for v in views]
    wrong = X_TRUE @ make_transform(Rotation.from_euler("x", 0.01).as_matrix(), [0.002, 0, 0])
    assert (board_consistency(hands, wrong, intr.T_camera_board, board.outline()).point_rms_mm
            > board_consistency(hands, X_TRUE, intr.T_camera_board, board.outline()).point_rms_mm + 0.5)


def test_joint_refinement_recovers_from_a_perturbed_start(board):
    views = synthetic_views(board, n=8)
    start = X_TRUE @ make_transform(Rotation.from_euler("y", 0.005).as_matrix(), [0.001, -0.001, 0.0])
    ref = refine_jointly(views, nominal_camera(), start, BOARD_IN_BASE @ make_transform(np.eye(3), [0.002, 0, 0]))
    dt, dr = pose_error(ref.T_hand_camera, X_TRUE)
    assert dt < 1e-6 and dr < 1e-6 and ref.rms_after_px < 1e-4 < ref.rms_before_px
    assert np.allclose(ref.camera.K, TRUE.K, atol=1e-3)


def test_outlier_tags_are_dropped(board, settings):
    views = synthetic_views(board, n=10, noise_px=0.03, seed=2)
    bad = views[4]
    pts = bad.image_points.copy()
    pts[bad.ids == bad.ids[0]] += 6.0                   # one tag's corners 8.5 px off
    views[4] = BoardView(pts, bad.object_points, bad.ids, bad.T_base_hand, bad.name)
    intr = calibrate_intrinsics(views, nominal_camera())
    cleaned, n = drop_outlier_tags(views, intr.residuals, 1.0)
    assert 1 <= n <= 3 and bad.ids[0] not in cleaned[4].ids   # its pull on the view pose may push a neighbour over
    res = calibrate_hand_camera(views, board, nominal_camera(), settings)
    assert res.intrinsics.rms_px < 0.06 and math.hypot(res.camera.cx - TRUE.cx, res.camera.cy - TRUE.cy) < 0.1


def test_board_plane_of_a_tilted_thick_board():
    T = make_transform(Rotation.from_euler("x", math.radians(2.0)).as_matrix(), [0.6, 0.1, -0.095])
    p = board_plane(T, thickness_m=0.005)
    assert p.tilt_deg == pytest.approx(2.0) and p.normal @ T[:3, 3] == pytest.approx(p.offset_m)
    assert p.table_z_m == pytest.approx(-0.095 - 0.005 * math.cos(math.radians(2.0)))


# ---------------------------------------------------------------------------- quality gates
def test_gate_too_few_views(board, settings):
    with pytest.raises(CalibrationRefused, match="only 5 usable views") as err:
        calibrate_hand_camera(synthetic_views(board, n=5), board, nominal_camera(), settings)
    assert err.value.reason is Refusal.TOO_FEW_VIEWS


def test_gate_rotation_spread(board, settings):
    views = synthetic_views(board, n=12, tilt_deg=3.0, roll_deg=45.0)    # the hand turns about one axis only
    spread = rotation_spread_deg([v.T_base_hand for v in views])
    assert spread.max() > 40 and np.sort(spread)[1] < 10
    with pytest.raises(CalibrationRefused, match="turns too little") as err:
        calibrate_hand_camera(views, board, nominal_camera(), settings)
    assert err.value.reason is Refusal.ROTATION_SPREAD


def test_gate_reprojection(board, settings):
    with pytest.raises(CalibrationRefused, match="reprojection RMS") as err:
        calibrate_hand_camera(synthetic_views(board, n=12, noise_px=0.8), board, nominal_camera(), settings)
    assert err.value.reason is Refusal.REPROJECTION


def test_gate_hand_eye_residual(board, settings):
    rng = np.random.default_rng(5)
    errors = [make_transform(Rotation.from_rotvec(rng.normal(0, 0.004, 3)).as_matrix(), rng.normal(0, 0.003, 3))
              for _ in range(12)]                                      # tf wrong by ~3 mm and 0.4 deg per view
    views = synthetic_views(board, n=12, hand_error=lambda k: errors[k])
    with pytest.raises(CalibrationRefused, match="hand-eye residual") as err:
        calibrate_hand_camera(views, board, nominal_camera(), settings)
    assert err.value.reason is Refusal.HAND_EYE_RESIDUAL


def test_check_quality_passes_good_figures(settings):
    check_quality(15, settings, spread_deg=np.array([60.0, 50.0, 80.0]), reprojection_rms_px=0.05, board_spread_mm=1.0)
    off = settings.with_gates_off()
    check_quality(3, off, spread_deg=np.zeros(3), reprojection_rms_px=5.0, board_spread_mm=100.0)


# ---------------------------------------------------------------------------- files
def test_camera_calibration_file_round_trip_and_windows(tmp_path):
    cam = CameraModel.from_intrinsics(403.2, 404.0, 650.9, 405.5, D=[0.03, -0.08, -0.001, 0.0025, 0.03])
    path = write_camera_calibration(tmp_path / "cal.yaml", cam, provenance={"views": 15, "rms_px": 0.03})
    data = yaml.safe_load(path.read_text())
    assert data["camera_matrix"]["data"][2] == pytest.approx(650.9) and data["distortion_model"] == "plumb_bob"
    assert data["image_width"] == 1280 and len(data["projection_matrix"]["data"]) == 12
    cal = load_camera_calibration(path)
    assert np.allclose(cal.camera.K, cam.K) and np.allclose(cal.camera.D, cam.D)
    assert cal.provenance["views"] == 15 and cal.provenance["kind"] == "hand_camera_calibration"
    full = cal.image_model(1280, 800)
    assert np.allclose(full.K, cam.K)
    # Baxter at 640x400: the centred window (roi 320, 200); a calibration of the sensor applies by the offsets
    win = cal.image_model(640, 400, roi=(320, 200, 640, 400))
    assert (win.width, win.height) == (640, 400)
    assert win.cx == pytest.approx(650.9 - 320) and win.cy == pytest.approx(405.5 - 200) and win.fx == 403.2
    assert np.allclose(win.D, cam.D)
    with pytest.raises(ValueError, match="without a roi"):
        cal.image_model(640, 400)
    text = path.read_text().replace("camera_name:", "camera_nam:")
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(ConfigError, match="camera_nam"):
        load_camera_calibration(tmp_path / "bad.yaml")


def test_camera_to_hand_file(tmp_path):
    nominal = make_transform(Rotation.from_euler("z", -1.57079633).as_matrix(), [0.03825, 0.012, 0.015355])
    path = write_camera_to_hand(tmp_path / "x.yaml", X_TRUE, nominal=nominal, provenance={"method": "TSAI"})
    data = yaml.safe_load(path.read_text())
    T = make_transform(Rotation.from_euler("xyz", data["rpy"]).as_matrix(), data["xyz"])
    assert np.allclose(T, X_TRUE, atol=1e-9)
    q = Rotation.from_quat(data["quaternion_xyzw"]).as_matrix()
    assert np.allclose(q, X_TRUE[:3, :3])
    args = data["static_transform_publisher"].split()
    assert args[-2:] == ["left_hand", "left_hand_camera"] and len(args) == 9
    assert 'joint name="left_hand_camera"' in data["urdf_joint"] and '<parent link="left_hand"/>' in data["urdf_joint"]
    assert data["nominal"]["difference_mm"] == pytest.approx(1e3 * pose_error(nominal, X_TRUE)[0])


def test_the_calibration_file_carries_the_camera_mount_for_the_localizer(tmp_path):
    """One file from calibrate_hand_camera: the intrinsics for marker_detector and the camera's pose on
    the hand for target_localizer, which composes it with tf's base -> left_hand (improved mode)."""
    from dualgrasp.perception.settings import PerceptionSettings

    cam = CameraModel.from_intrinsics(403.2, 404.0, 650.9, 405.5)
    mount = CameraMount("left_hand", "left_hand_camera", X_TRUE)
    path = write_camera_calibration(tmp_path / "cal.yaml", cam, camera_mount=mount)
    back = load_camera_calibration(path).camera_mount(str(path))
    assert (back.parent_frame, back.child_frame) == ("left_hand", "left_hand_camera")
    assert np.allclose(back.T_parent_child, X_TRUE, atol=1e-12)
    T_base_hand = make_transform(Rotation.from_euler("xyz", [3.0, 0.1, -0.4]).as_matrix(), [0.6, 0.2, 0.1])
    assert np.allclose(back.camera_in_base(T_base_hand), T_base_hand @ X_TRUE) and back.joint_offsets is None
    logged = []
    improved = PerceptionSettings.from_mapping({"mode": "improved", "camera_calibration_file": str(path)})
    assert np.allclose(camera_mount_for(improved, log=lambda *a: logged.append(a)).T_parent_child, X_TRUE)
    assert "instead of the URDF's" in logged[0][0]
    paper = PerceptionSettings.from_mapping({"mode": "paper", "camera_calibration_file": str(path)})
    assert camera_mount_for(paper) is None and camera_mount_for(PerceptionSettings.from_mapping({})) is None
    # a file without a mount (another tool's, or older) leaves the URDF's, and says so
    plain = write_camera_calibration(tmp_path / "plain.yaml", cam)
    logged.clear()
    settings = PerceptionSettings.from_mapping({"mode": "improved", "camera_calibration_file": str(plain)})
    assert camera_mount_for(settings, log=lambda *a: logged.append(a)) is None and "URDF" in logged[0][0]


@pytest.mark.parametrize("change, match", [
    ({"quaternion_xyzw": [0.0, 0.0, 0.0, 2.0]}, "unit quaternion"),
    ({"xyz": [0.0, float("nan"), 0.0]}, "finite"),
    ({"child_frame": ""}, "frame names"),
    ({"parent": "left_hand"}, "parent"),
])
def test_a_malformed_camera_mount_is_refused(change, match):
    mapping = dict(CameraMount("left_hand", "left_hand_camera", X_TRUE).to_mapping(), **change)
    with pytest.raises(ConfigError, match=match):
        CameraMount.from_mapping(mapping, "cal.yaml")


def test_reprojection_png(tmp_path, board, settings):
    res = calibrate_hand_camera(synthetic_views(board, n=9, noise_px=0.05), board, nominal_camera(), settings)
    png = plot_reprojection_errors(tmp_path / "errors.png", res)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10000


def _photograph(image, px_per_m, T_cam_board, camera, s=4):
    """The printed board seen by a distortion-free ``camera`` at ``T_cam_board`` (s x s supersampled)."""
    H, W = image.shape
    M = np.array([[1 / px_per_m, 0, (0.5 - W / 2) / px_per_m], [0, -1 / px_per_m, (H / 2 - 0.5) / px_per_m], [0, 0, 1]])
    Hm = camera.K @ np.column_stack([T_cam_board[:3, 0], T_cam_board[:3, 1], T_cam_board[:3, 3]]) @ M
    A = np.array([[s, 0, 0.5 * s - 0.5], [0, s, 0.5 * s - 0.5], [0, 0, 1.0]])
    hi = cv2.warpPerspective(image, A @ Hm, (camera.width * s, camera.height * s), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=128)
    return cv2.resize(hi, (camera.width, camera.height), interpolation=cv2.INTER_AREA)


@pytest.mark.parametrize("border_bits", [1, 2])
def test_printed_board_is_detected_at_its_geometry(border_bits):
    """board_image (what the user prints) photographed: every tag found, each corner where the
    board geometry puts it (ids, corner order, board frame), for ordinary and Kalibr-style tags."""
    board, det = load_board(mapping={"board": {"border_bits": border_bits}})
    image, px_per_m = board_image(board, cell_px=12)
    assert px_per_m == pytest.approx((6 + 2 * border_bits) * 12 / board.tag_size_m)   # tag36h11: 6 x 6 bits
    cam = TRUE.without_distortion()
    T_cam_board = make_transform(Rotation.from_euler("xyz", [2.9, 0.25, 0.4]).as_matrix(), [0.02, -0.01, 0.5])
    view = detect_board(_photograph(image, px_per_m, T_cam_board, cam), board, make_detector(det))
    assert view.n_tags == 48
    P = view.object_points @ T_cam_board[:3, :3].T + T_cam_board[:3, 3]
    err = np.linalg.norm(view.image_points - cam.project(P), axis=1)
    # a wrong id, corner order or board frame is off by tens of pixels; this is the detectors' accuracy
    assert np.median(err) < 0.2 and err.max() < 0.4, (np.median(err), err.max())


def test_write_board_image_for_a_printer(tmp_path):
    line = write_board_image(tmp_path / "board.png", dpi=300)
    image = cv2.imread(str(tmp_path / "board.png"), cv2.IMREAD_GRAYSCALE)
    assert image is not None and image.shape == (4796, 6335)      # 406 x 536 mm at 300 dpi: an A2 sheet
    assert "50.12 mm" in line and "measure" in line                 # 8 cells of 74 dots = 50.12 mm
