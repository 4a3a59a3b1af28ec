"""Renderer of the simulated hand camera: geometry against the truth, anti-aliasing, distortion,
photometry, determinism, the hand."""
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.ndimage import map_coordinates
from scipy.spatial.transform import Rotation

from dualgrasp.perception.markers import make_detector, marker_image
from dualgrasp.perception.pose import estimate_marker_pose
from dualgrasp.sim.render import SceneRenderer, table_texture
from dualgrasp.config import deep_merge
from dualgrasp.sim.scene import load_scene, scene_truth
from dualgrasp.transforms import compose

SCENES = Path(__file__).resolve().parents[3] / "config" / "scenes"
BASE = SCENES / "table1_base.yaml"
NOISE_FREE = {"camera": {"noise_sigma": 0.0, "blur_sigma": 0.0}}
# marker centres 0.50 m from the camera (table 0.54 m below it, bar 0.04 m high)
AT_50_CM = deep_merge(NOISE_FREE, {"table": {"below_camera": 0.54}})
# uniform light, no distortion, exact printed size: for area / centroid bookkeeping
FLAT = deep_merge(AT_50_CM, {
    "camera": {"true_intrinsics": {"fx": 400.0, "fy": 400.0, "cx": 640.3, "cy": 400.2, "D": [0, 0, 0, 0, 0]}},
    "lighting": {"gain": 1.0, "gradient": [0.0, 0.0], "vignetting": 0.0},
    "calibration_error": {"printed_size_pct": 0.0},
})


def _angle_deg(R1, R2):
    return math.degrees(Rotation.from_matrix(R1 @ R2.T).magnitude())


def _refine_corners(gray, corners, model):
    """Sub-pixel corners in the IDEAL (undistorted) image: along each edge of the black square,
    the edge position of 40 intensity profiles (integral of the normalised step, unbiased for
    area-sampled edges), undistorted with the true model, a straight line fitted, lines
    intersected: a check of the rendered edges that does not depend on the detector's."""
    lines = []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([d[1], -d[0]])  # outward: TL, TR, BR, BL run clockwise on screen
        s = np.arange(-2.5, 2.5001, 0.02)
        pts = []
        for t in np.linspace(0.12, 0.88, 40):
            q = (a + t * (b - a))[None, :] + s[:, None] * n[None, :]
            prof = map_coordinates(gray, [q[:, 1], q[:, 0]], order=1)
            lo, hi = prof[:10].mean(), prof[-10:].mean()
            e = s[0] + np.trapz(1.0 - (prof - lo) / (hi - lo), s)
            pts.append(a + t * (b - a) + e * n)
        pts = model.undistort_pixels(np.array(pts))
        c = pts.mean(0)
        lines.append((c, np.linalg.svd(pts - c)[2][0]))
    out = []
    for k in range(4):
        (c1, d1), (c2, d2) = lines[k - 1], lines[k]
        st = np.linalg.solve(np.column_stack([d1, -d2]), c2 - c1)
        out.append(c1 + st[0] * d1)
    return np.array(out)


@pytest.fixture(scope="module")
def detector():
    return make_detector({"backend": "apriltag"})


@pytest.mark.parametrize("variant", ["p1_straight", "p2_deflected", "p3_straight", "p4_deflected", "p5_straight"])
def test_detected_markers_give_their_true_pose(variant, detector):
    """The project's detector and estimate_marker_pose (TRUE calibration) on a noise-free
    render recover every marker's pose from the truth file at 50 cm."""
    scene = load_scene(BASE, variant=variant, overrides=AT_50_CM)
    truth = {m["id"]: m for m in scene_truth(scene)["markers"]}
    found = detector.detect(SceneRenderer(scene).render())
    assert sorted(d.id for d in found) == sorted(truth)
    for d in found:
        t = truth[d.id]
        assert t["depth"] == pytest.approx(0.50, abs=1e-4)
        # corner order as printed, on the projected truth (measured <= 0.035 px at 50 cm)
        np.testing.assert_allclose(d.corners, t["corners_px"], atol=0.1)
        pose = estimate_marker_pose(d.corners, t["printed_size"], scene.camera.true_model)
        R_true = Rotation.from_quat(t["pose_camera"]["orientation_xyzw"]).as_matrix()
        # the brief's tolerance: 1 mm and 0.3 deg (measured over the ten Fig. 7(a) variants:
        # <= 0.26 mm, <= 0.20 deg; the tilt of a fronto-parallel 43 px marker moves its corners
        # by only ~0.02 px per 0.3 deg, so the rotation is the tight part)
        assert np.linalg.norm(pose.t - t["pose_camera"]["position"]) < 1e-3
        assert _angle_deg(pose.R, R_true) < 0.3


@pytest.mark.parametrize("variant", ["p1_straight", "p3_deflected"])
def test_marker_edges_lie_on_the_projected_truth(variant, detector):
    """Independent of the detector: an edge-profile fit of the black square's sides gives
    corners within 0.05 px of the truth's (measured <= 0.021 px at 50 cm), and the pose from
    them is within 1 mm / 0.3 deg (measured <= 0.22 mm, <= 0.15 deg)."""
    scene = load_scene(BASE, variant=variant, overrides=AT_50_CM)
    truth = {m["id"]: m for m in scene_truth(scene)["markers"]}
    img = SceneRenderer(scene).render()
    model = scene.camera.true_model
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(float)
    for d in detector.detect(img):
        t = truth[d.id]
        ideal = _refine_corners(gray, np.asarray(d.corners, float), model)
        np.testing.assert_allclose(ideal, model.undistort_pixels(np.array(t["corners_px"])), atol=0.05)
        pose = estimate_marker_pose(ideal, t["printed_size"], model.without_distortion())
        R_true = Rotation.from_quat(t["pose_camera"]["orientation_xyzw"]).as_matrix()
        assert np.linalg.norm(pose.t - t["pose_camera"]["position"]) < 1e-3
        assert _angle_deg(pose.R, R_true) < 0.3


def test_marker_area_and_centroid_are_exact():
    """Supersampling + area filtering conserve the black area (0.2 %) and put its centroid on
    the projected one (0.02 px): no aliasing bias on the edges."""
    scene = load_scene(BASE, overrides=FLAT)
    gray = SceneRenderer(scene).render()[:, :, 1].astype(float)
    f = scene.camera.true_model.fx
    for m in scene_truth(scene)["markers"]:
        code = marker_image(m["family"], m["id"], cell_px=1, quiet_zone_cells=0)
        black = code == 0
        cell = m["printed_size"] * f / m["depth"] / code.shape[0]   # px per code cell
        rows, cols = np.nonzero(black)
        # marker x right = image u, marker y up = image -v: the camera looks straight down
        c = np.array(m["center_px"])
        expected_centroid = c + cell * (np.array([cols.mean(), rows.mean()]) - (code.shape[0] - 1) / 2)
        half = cell * code.shape[0] / 2 + 2.0  # black square plus 2 px of the white quiet zone
        u, v = np.meshgrid(np.arange(gray.shape[1]), np.arange(gray.shape[0]))
        inside = (np.abs(u - c[0]) < half) & (np.abs(v - c[1]) < half)
        darkness = (255.0 - gray) / 255.0 * inside
        assert darkness.sum() == pytest.approx(black.sum() * cell ** 2, rel=2e-3)
        centroid = np.array([(darkness * u).sum(), (darkness * v).sum()]) / darkness.sum()
        np.testing.assert_allclose(centroid, expected_centroid, atol=0.02)


def test_marker_edges_are_antialiased():
    scene = load_scene(BASE, variant="p3_deflected", overrides=AT_50_CM)
    gray = cv2.cvtColor(SceneRenderer(scene).render(), cv2.COLOR_BGR2GRAY)
    m = scene_truth(scene)["markers"][0]
    x0, y0 = np.floor(np.min(m["corners_px"], axis=0)).astype(int)
    x1, y1 = np.ceil(np.max(m["corners_px"], axis=0)).astype(int)
    roi = gray[y0:y1, x0:x1]
    lo, hi = np.percentile(roi, 5), np.percentile(roi, 95)
    mid = (roi > lo + 0.15 * (hi - lo)) & (roi < hi - 0.15 * (hi - lo))
    # a binary (aliased) render would have no intermediate levels; edges of a 43 px marker
    # with 8x8 cells cover a few hundred pixels
    assert mid.sum() > 200


def test_same_seed_same_image_other_seed_or_frame_differs():
    scene = load_scene(BASE)
    a = SceneRenderer(scene).render(frame_index=3, seed=11)
    b = SceneRenderer(scene).render(frame_index=3, seed=11)
    assert np.array_equal(a, b)
    r = SceneRenderer(scene)
    assert not np.array_equal(a, r.render(frame_index=3, seed=12))
    assert not np.array_equal(a, r.render(frame_index=4, seed=11))


def test_noise_has_the_configured_sigma():
    sigma = 3.0
    scene = load_scene(BASE, overrides={"camera": {"noise_sigma": sigma, "blur_sigma": 0.0}})
    clean = load_scene(BASE, overrides=NOISE_FREE)
    diff = SceneRenderer(scene).render(frame_index=1).astype(float) - SceneRenderer(clean).render().astype(float)
    # rounding to integers adds 1/12 DN^2 of variance; 3 M samples: the std is known to ~1 %
    assert np.std(diff) == pytest.approx(math.sqrt(sigma ** 2 + 1.0 / 12.0), rel=0.03)
    assert abs(np.mean(diff)) < 0.05


def test_lighting_preset_is_brighter_and_has_a_gradient():
    natural = SceneRenderer(load_scene(SCENES / "table1_NL_d3.yaml", overrides=NOISE_FREE)).render()
    extra = SceneRenderer(load_scene(SCENES / "table1_EL_d3.yaml", overrides=NOISE_FREE)).render()
    assert extra.mean() > natural.mean() + 20
    g = natural.astype(float).mean(axis=(0, 2))
    # natural light: +12 % gain towards the right edge
    assert g[-200:].mean() > g[:200].mean() * 1.1


def test_table_texture_is_seeded_and_not_flat():
    s = load_scene(BASE)
    t1, t2 = table_texture(s.table), table_texture(s.table)
    assert np.array_equal(t1, t2) and t1.std() > 5
    other = load_scene(BASE, overrides={"table": {"texture": {"seed": 8, "kind": "noise"}}})
    assert not np.array_equal(t1, table_texture(other.table))


def test_hand_is_pasted_at_its_truth(detector):
    scene = load_scene(SCENES / "table2_NL4.yaml", overrides=NOISE_FREE)
    r = SceneRenderer(scene)
    with_hand = r.render()
    no_hand = SceneRenderer(load_scene(SCENES / "table2_NL4.yaml",
                                       overrides=deep_merge(NOISE_FREE, {"hand": None}))).render()
    h = r.hand_truth
    u0, v0, u1, v1 = (int(x) for x in h["box_px"])
    cu, cv_ = (int(round(x)) for x in h["center_px"])
    assert u0 < cu < u1 and v0 < cv_ < v1
    changed = np.any(with_hand != no_hand, axis=2)
    ys, xs = np.nonzero(changed)
    # everything the hand changed lies in its truth box (1 px of anti-aliased rim)
    assert xs.min() >= u0 - 1 and xs.max() <= u1 + 1 and ys.min() >= v0 - 1 and ys.max() <= v1 + 1
    assert changed[cv_, cu]
    # the hand lies over bar_b: its centre falls between bar_b's markers (ids 2, 3)
    truth = {m["id"]: m for m in scene_truth(scene)["markers"]}
    assert truth[2]["center_px"][0] < h["center_px"][0] < truth[3]["center_px"][0]
    # and it does not hide any marker
    assert sorted(d.id for d in detector.detect(with_hand)) == [0, 1, 2, 3]
    # a frame after the operator withdrew it (dualgrasp.sim.operator) is the handless scene's
    assert np.array_equal(r.render(hand=False), no_hand)


def test_moved_object_moves_its_markers(detector):
    scene = load_scene(BASE, overrides=AT_50_CM)
    obj = scene.objects[0]
    shift = np.eye(4)
    shift[:3, 3] = [0.05, -0.03, 0.0]
    img = SceneRenderer(scene).render(object_poses={"bar": shift @ obj.T_base_object})
    T_cam_base = np.linalg.inv(scene.camera.T_base_camera)
    found = {d.id: d for d in detector.detect(img)}
    for m in obj.markers:
        p_cam = compose(T_cam_base, shift @ m.T_base_marker)[:3, 3]
        expected = scene.camera.true_model.project(p_cam)[0]
        assert np.linalg.norm(found[m.id].center - expected) < 0.3
    with pytest.raises(ValueError, match="unknown object"):
        SceneRenderer(scene).render(object_poses={"nothing": np.eye(4)})


def test_bad_arguments_are_rejected():
    scene = load_scene(BASE)
    with pytest.raises(ValueError, match="supersample"):
        SceneRenderer(scene, supersample=0)
    with pytest.raises(ValueError, match="T_base_camera"):
        SceneRenderer(scene).render(T_base_camera=np.zeros((4, 4)))


# ------------------------------------------------------------------------------ image formation
# Issue 18 item 5 (what makes real images' corner bias) and issue 15 (auto-exposure, motion blur).
# A flat grey table under uniform light: every effect can be checked against its formula.
GREY = deep_merge(FLAT, {"table": {"texture": {"contrast": 0.0, "color": [100, 100, 100]}}, "objects": []})


def _render(overrides, **kwargs):
    scene = load_scene(BASE, overrides=deep_merge(GREY, overrides))
    return SceneRenderer(scene).render(**kwargs), scene


def test_new_keys_at_their_defaults_render_as_before():
    explicit = {"camera": {"focus_distance": None, "aperture": 0.001, "read_noise": 0.0, "shot_noise": 0.0,
                           "gamma": 1.0, "exposure": 1.0, "exposure_time": 0.01, "jpeg_quality": None}}
    for name in ("table1_NL_d3.yaml", "table1_EL_d5.yaml"):
        a = SceneRenderer(load_scene(SCENES / name)).render(frame_index=2)
        b = SceneRenderer(load_scene(SCENES / name, overrides=explicit)).render(frame_index=2, camera_twist=[0] * 6)
        assert np.array_equal(a, b), name


def test_sensor_noise_variance_follows_read_and_shot_noise_per_channel():
    read, shot = 1.5, 0.4     # [DN], [DN per DN]
    stds = {}
    for level in (40, 160):
        img, _ = _render({"table": {"texture": {"color": [level, level, level]}},
                          "camera": {"read_noise": read, "shot_noise": shot, "noise_sigma": 0.0}})
        patch = img[300:500, 500:800].astype(float)
        stds[level] = patch.reshape(-1, 3).std(axis=0)
        expected = math.sqrt(read ** 2 + shot * level + 1.0 / 12.0)
        assert np.allclose(stds[level], expected, rtol=0.04), (level, stds[level], expected)
        # the channels are independent
        c = np.corrcoef(patch.reshape(-1, 3).T)
        assert np.all(np.abs(c[np.triu_indices(3, 1)]) < 0.03)


def test_tone_curve_and_exposure_clip_at_the_sensor_white():
    img, _ = _render({"table": {"texture": {"color": [64, 64, 64]}}, "camera": {"noise_sigma": 0.0, "gamma": 2.2}})
    assert img[400, 640, 0] == round(255 * (64 / 255) ** (1 / 2.2))
    img, _ = _render({"table": {"texture": {"color": [64, 64, 64]}},
                      "camera": {"noise_sigma": 0.0, "gamma": 2.2, "exposure": 5.0}})
    assert img[400, 640, 0] == 255                                       # 320 DN clips at the sensor's white
    img, _ = _render({"table": {"texture": {"color": [40, 40, 40]}}, "camera": {"noise_sigma": 0.0, "exposure": 1.5}})
    assert img[400, 640, 0] == 60                                        # linear: exposure multiplies


def test_defocus_blur_grows_away_from_the_focus_distance(detector):
    # FLAT: the markers 0.50 m from the camera on the bar, the table 0.54 m below it
    base = deep_merge(FLAT, {"camera": {"noise_sigma": 0.0, "blur_sigma": 0.3, "aperture": 0.004}})
    scenes = {focus: load_scene(BASE, overrides=deep_merge(base, {"camera": {"focus_distance": focus}}))
              for focus in (0.50, 0.25)}
    renderer = SceneRenderer(scenes[0.25])
    depth = renderer.depth_map()
    truth = scene_truth(scenes[0.25])["markers"][0]
    u, v = np.round(truth["center_px"]).astype(int)
    assert depth[v, u] == pytest.approx(truth["depth"], abs=2e-3)        # the bar's top, where the marker is
    assert depth[30, 30] == pytest.approx(0.54, abs=0.02)                # the table (seen off-axis)
    sigma = {f: SceneRenderer(sc).former.defocus_sigma(np.array([truth["depth"]]))[0] for f, sc in scenes.items()}
    assert sigma[0.50] == pytest.approx(0.3, abs=1e-3)                   # in focus: the lens blur only
    # disc 400 px * 4 mm * |1/0.5 - 1/0.25| = 3.2 px, sigma a quarter of it, 0.3 px in quadrature
    assert sigma[0.25] == pytest.approx(math.hypot(0.3, 0.25 * 400 * 0.004 * abs(1 / truth["depth"] - 4)), rel=1e-3)
    widths = {}
    for focus, sc in scenes.items():
        gray = cv2.cvtColor(SceneRenderer(sc).render(), cv2.COLOR_BGR2GRAY)
        c = np.asarray(truth["corners_px"])
        # across the marker's left edge (TL -> BL) at half height: quiet zone (white) -> black square
        mid = 0.5 * (c[0] + c[3])
        row = int(round(mid[1]))
        # the quiet zone and the border are one code cell (5 px) wide each: +-4 px around the edge
        x0 = int(round(mid[0])) - 4
        prof = gray[row, x0:x0 + 9].astype(float)
        x = np.maximum.accumulate((prof.max() - prof) / (prof.max() - prof.min()))   # rising into the black
        widths[focus] = float(np.interp(0.9, x, np.arange(9.0)) - np.interp(0.1, x, np.arange(9.0)))
    # 10-90 % of a Gaussian edge: 2.563 sigma (the in-focus one adds the pixel's own width)
    assert widths[0.25] == pytest.approx(2.563 * sigma[0.25], rel=0.15)
    assert widths[0.50] < 0.6 * widths[0.25]


def test_jpeg_compression_is_deterministic_and_follows_the_quality():
    scene = load_scene(SCENES / "table1_NL_d3.yaml", overrides={"camera": {"jpeg_quality": 30}})
    a = SceneRenderer(scene).render(frame_index=1)
    assert np.array_equal(a, SceneRenderer(scene).render(frame_index=1))
    raw = SceneRenderer(load_scene(SCENES / "table1_NL_d3.yaml")).render(frame_index=1)
    fine = SceneRenderer(load_scene(SCENES / "table1_NL_d3.yaml", overrides={"camera": {"jpeg_quality": 95}}))
    err30 = np.abs(a.astype(float) - raw).mean()
    err95 = np.abs(fine.render(frame_index=1).astype(float) - raw).mean()
    assert 0 < err95 < err30
    ok, buf = cv2.imencode(".jpg", raw, [cv2.IMWRITE_JPEG_QUALITY, 30])
    assert np.array_equal(a, cv2.imdecode(buf, cv2.IMREAD_UNCHANGED))


def test_auto_exposure_drifts_towards_its_target_and_a_fixed_gain_does_not():
    auto = {"camera": {"noise_sigma": 0.0, "exposure": "auto",
                       "auto_exposure": {"target_mean": 150.0, "rate": 0.5, "jitter": 0.01}}}
    scene = load_scene(BASE, overrides=deep_merge(GREY, auto))
    renderer = SceneRenderer(scene)
    means = [renderer.render(frame_index=k).mean() for k in range(12)]
    assert means[0] < 110 and abs(means[-1] - 150) < 4          # starts at gain 1 (table 100 DN), converges
    assert np.all(np.diff(means[:5]) > 0)                         # drifts frame by frame
    again = SceneRenderer(scene)
    assert [again.render(frame_index=k).mean() for k in range(12)] == means    # seeded
    state = renderer.exposure_state(seed=5)                       # a state the caller carries
    first = renderer.render(exposure=state)
    assert state.gain > 1.0 and first.mean() == pytest.approx(means[0], abs=0.5)
    fixed = SceneRenderer(load_scene(BASE, overrides=deep_merge(GREY, deep_merge(auto, {"camera": {"exposure": 1.2}}))))
    assert len({fixed.render(frame_index=k).mean() for k in range(4)}) == 1


def test_motion_blur_smears_along_the_image_motion():
    scene = load_scene(BASE, overrides=deep_merge(AT_50_CM, {"camera": {"exposure_time": 0.02}}))
    renderer = SceneRenderer(scene)
    still = renderer.render()
    assert np.array_equal(still, renderer.render(camera_twist=[0, 0, 0, 0, 0, 0]))
    vx = 0.25                                     # [m/s] along the image's x
    moving = renderer.render(camera_twist=[vx, 0, 0, 0, 0, 0])
    depth = renderer.depth_map()
    motion = renderer.former.formation.exposure_time * renderer.model.fx * vx / depth[400, 640]  # ~4 px
    gs, gm = cv2.cvtColor(still, cv2.COLOR_BGR2GRAY), cv2.cvtColor(moving, cv2.COLOR_BGR2GRAY)
    dets = make_detector({}).detect(still)
    assert dets
    c = np.round(dets[0].center).astype(int)
    # the marker's vertical edges widen by the motion length along x; horizontal edges stay sharp
    box = np.s_[c[1] - 30:c[1] + 30, c[0] - 30:c[0] + 30]
    win_s, win_m = gs[box].astype(float), gm[box].astype(float)
    gx_s, gx_m = np.abs(np.diff(win_s, axis=1)).max(), np.abs(np.diff(win_m, axis=1)).max()
    gy_s, gy_m = np.abs(np.diff(win_s, axis=0)).max(), np.abs(np.diff(win_m, axis=0)).max()
    assert gx_m < gx_s / (0.6 * motion) and gy_m > 0.7 * gy_s
    with pytest.raises(ValueError, match="camera_twist"):
        renderer.render(camera_twist=[0, 0, 0])


def test_the_error_profiles_true_camera_ideal_renders_as_today_baxter_exposes_automatically():
    """sim_world lays an error profile's camera section over the scene's camera: ``ideal`` sets
    nothing (today's frames, bit for bit), ``baxter`` exposes automatically (the gain moves
    between frames) and smears a moving camera's frames."""
    from dualgrasp.sim.errors import load_profile
    plain = SceneRenderer(load_scene(BASE, overrides=AT_50_CM))
    ideal = SceneRenderer(load_scene(BASE, overrides=deep_merge(
        AT_50_CM, {"camera": load_profile("ideal").camera.scene_overrides()})))
    for i in range(3):
        assert np.array_equal(plain.render(frame_index=i), ideal.render(frame_index=i))
    baxter = load_profile("baxter").camera
    renderer = SceneRenderer(load_scene(BASE, overrides=deep_merge(AT_50_CM, {"camera": baxter.scene_overrides()})))
    f = renderer.scene.camera.formation
    assert f.exposure is None and f.exposure_time == pytest.approx(0.02) and f.auto_exposure.rate == 0.5
    gains = [renderer.exposure.gain]
    for i in range(3):
        renderer.render(frame_index=i)
        gains.append(renderer.exposure.gain)
    assert len(set(gains)) == 4                                   # the gain moves after every frame
    renderer.exposure = renderer.exposure_state()                 # as sim_world at a reset: the same gains again
    again = [renderer.exposure.gain]
    for i in range(3):
        renderer.render(frame_index=i)
        again.append(renderer.exposure.gain)
    assert again == gains
    still = renderer.render(frame_index=9, exposure=renderer.exposure_state())
    moving = renderer.render(frame_index=9, exposure=renderer.exposure_state(), camera_twist=[0.2, 0, 0, 0, 0, 0])
    assert not np.array_equal(still, moving)


# ------------------------------------------------------------------------------ gripper markers
# The arm alignment tag (config/scenes/arm_alignment.yaml): on the TRUE right gripper, drawn at the
# gripper pose render() is given.
ARM = SCENES / "arm_alignment.yaml"
# tag poses in base (rpy [rad], centre [m]): level under the camera, and turned / tilted as the
# calibration presents it (the camera is at about (0.62, 0.12, 0.30) looking down)
TAG_POSES = [([0.0, 0.0, 0.0], [0.62, 0.12, 0.05]), ([0.2, -0.15, 0.4], [0.58, 0.08, 0.08]),
             ([-0.3, 0.25, -0.8], [0.66, 0.17, 0.0]), ([0.35, 0.1, 0.78], [0.55, 0.2, -0.05])]


def _gripper_pose(scene, rpy, centre):
    """T_base_gripper that puts the scene's (first) gripper marker at (rpy, centre) in base."""
    g = scene.gripper_markers[0]
    T_base_tag = np.eye(4)
    T_base_tag[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T_base_tag[:3, 3] = centre
    return T_base_tag @ np.linalg.inv(g.T_gripper_marker)


def _projected_corners(scene, marker):
    """The TRUE-calibration raw pixels of a placed marker's corners (TL, TR, BR, BL)."""
    from dualgrasp.sim.scene import marker_corners
    from dualgrasp.transforms import invert_transform, transform_points
    return scene.camera.true_model.project(transform_points(invert_transform(scene.camera.T_base_camera),
                                                            marker_corners(marker)))


@pytest.mark.parametrize("rpy, centre", TAG_POSES)
def test_gripper_marker_corners_lie_on_the_projected_truth(rpy, centre, detector):
    """The tag on the true right gripper: the detector's corners within 0.1 px of its projected
    corners (measured <= 0.034 px, 0.22-0.35 m from the camera), the edge-profile fit within
    0.05 px (measured <= 0.009 px)."""
    scene = load_scene(ARM, overrides=NOISE_FREE)
    T_base_gripper = _gripper_pose(scene, rpy, centre)
    img = SceneRenderer(scene).render(gripper_poses={"right": T_base_gripper})
    truth = _projected_corners(scene, scene.gripper_markers[0].placed(T_base_gripper))
    found = detector.detect(img)
    assert [d.id for d in found] == [100]
    np.testing.assert_allclose(found[0].corners, truth, atol=0.1)
    model = scene.camera.true_model
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(float)
    ideal = _refine_corners(gray, np.asarray(found[0].corners, float), model)
    np.testing.assert_allclose(ideal, model.undistort_pixels(truth), atol=0.05)


def test_without_gripper_poses_a_scene_renders_as_without_its_gripper_markers():
    """Bit for bit (noise, lighting and all): no gripper pose, or only the pose of a side that
    carries no marker, leaves the tag out; a scene without gripper markers ignores the poses."""
    plain = SceneRenderer(load_scene(ARM, overrides={"gripper_markers": []}))
    r = SceneRenderer(load_scene(ARM))
    T = _gripper_pose(r.scene, *TAG_POSES[1])
    for i in range(2):
        ref = plain.render(frame_index=i)
        assert np.array_equal(r.render(frame_index=i), ref)
        assert np.array_equal(r.render(frame_index=i, gripper_poses={"left": T}), ref)
    assert not np.array_equal(r.render(frame_index=0, gripper_poses={"right": T}), plain.render(frame_index=0))
    table = SceneRenderer(load_scene(SCENES / "table1_NL_d3.yaml"))
    assert np.array_equal(table.render(frame_index=1, gripper_poses={"right": T, "left": T}),
                          SceneRenderer(load_scene(SCENES / "table1_NL_d3.yaml")).render(frame_index=1))


def test_the_render_cache_follows_the_gripper_pose(detector):
    scene = load_scene(ARM, overrides=NOISE_FREE)
    r = SceneRenderer(scene)
    poses = [_gripper_pose(scene, *p) for p in TAG_POSES[:2]]
    first = r.render(gripper_poses={"right": poses[0]})
    second = r.render(gripper_poses={"right": poses[1]})
    assert not np.array_equal(first, second)
    assert np.array_equal(second, SceneRenderer(scene).render(gripper_poses={"right": poses[1]}))
    assert np.array_equal(r.render(gripper_poses={"right": poses[0]}), first)
    assert np.array_equal(r.render(), SceneRenderer(scene).render())              # the tag leaves with its pose
    # a 1 mm move of the gripper moves the tag's corners (the cache is not fooled by a small change)
    moved = poses[0].copy()
    moved[0, 3] += 1e-3
    shifted = detector.detect(r.render(gripper_poses={"right": moved}))[0].corners
    expected = _projected_corners(scene, scene.gripper_markers[0].placed(moved))
    np.testing.assert_allclose(shifted, expected, atol=0.1)
    assert np.abs(np.asarray(shifted) - detector.detect(first)[0].corners).max() > 1.0


def test_gripper_marker_depth_and_back_face_and_bad_poses():
    scene = load_scene(ARM, overrides=NOISE_FREE)
    r = SceneRenderer(scene)
    T = _gripper_pose(scene, *TAG_POSES[0])                    # level, 0.25 m below the camera, at its axis
    m = scene.gripper_markers[0].placed(T)
    u, v = np.round(_projected_corners(scene, m).mean(axis=0)).astype(int)
    depth = r.depth_map(gripper_poses={"right": T})
    assert depth[v, u] == pytest.approx(0.25, abs=1e-3)        # the tag's plate, not the table (0.50 m)
    assert r.depth_map()[v, u] == pytest.approx(0.50, abs=2e-3)
    # seen from behind (the gripper turned over): the plate's back is not drawn
    flipped = _gripper_pose(scene, [math.pi, 0.0, 0.0], [0.62, 0.12, 0.05])
    assert np.array_equal(r.render(gripper_poses={"right": flipped}), r.render())
    with pytest.raises(ValueError, match="unknown side"):
        r.render(gripper_poses={"middle": T})
    with pytest.raises(ValueError, match="gripper_poses"):
        r.render(gripper_poses={"right": np.zeros((4, 4))})
