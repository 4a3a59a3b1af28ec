"""Scene model: the shipped scene files, validation naming the key, calibration errors, truth."""
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dualgrasp.config import load_yaml
from dualgrasp.errors import ConfigError
from dualgrasp.robot.kinematics import load_urdf
from dualgrasp.sim.operator import WITHDRAW_AFTER_S, HandWithdrawal
from dualgrasp.sim.scene import (BAXTER_CAMERA_MODES, LIGHTING_PRESETS, check_scene_keys, deep_merge, load_scene,
                                 load_scene_mapping, marker_corners, parse_overrides, parse_scene, scene_truth)
from dualgrasp.transforms import invert_transform, make_transform, transform_points

SCENES = Path(__file__).resolve().parents[3] / "config" / "scenes"
BASE = SCENES / "table1_base.yaml"

# A small, complete scene with the camera placed by pose: 0.5 m above the table looking down.
POSE_SCENE = {
    "camera": {"pose": {"position": [0.6, 0.1, 0.3], "rpy": [math.pi, 0.0, -math.pi / 2]}},
    "table": {"z": -0.2},
    "objects": [{
        "name": "bar", "length": 0.3, "width": 0.08, "height": 0.04,
        "pose": {"x": 0.6, "y": 0.1, "yaw": -math.pi / 2},
        "ends": [{"marker": {"id": 0, "size": 0.05}}, {"marker": {"id": 1, "size": 0.05}}],
    }],
}


def scene_with(**changes):
    return parse_scene(deep_merge(POSE_SCENE, changes))


def test_every_shipped_scene_loads_and_sees_all_its_markers():
    files = sorted(SCENES.glob("*.yaml"))
    assert len(files) >= 14  # 10 Table 1 + base + 3 Table 2 + calibration
    for f in files:
        variants = [None] + sorted((yaml.safe_load(f.read_text()).get("variants") or {}))
        for v in variants:
            truth = scene_truth(load_scene(f, variant=v))
            # a scene's markers are in base, or on a gripper (arm_alignment.yaml: in view once the arm presents them)
            assert truth["markers"] or truth["gripper_markers"], f"{f.name}:{v} has no markers"
            for m in truth["markers"]:
                assert m["in_image"], f"{f.name}:{v}: marker {m['id']} not fully in the image"


SHIPPED = sorted(SCENES.glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_scene_file_loads_with_every_variant_and_only_known_keys(path):
    own = load_yaml(path)
    check_scene_keys(own, str(path))  # the file itself, its variants included
    assert load_scene_mapping(path)  # and the files it extends
    variants = sorted(own.get("variants") or {})  # inherited variants are the parent's (other objects)
    for v in [None] + variants:
        scene = load_scene(path, variant=v)
        assert scene.objects or scene.free_markers or scene.gripper_markers, f"{path.name}:{v} has no markers"


def test_an_unknown_key_names_the_key_and_the_file_that_holds_it(tmp_path):
    parent = tmp_path / "parent.yaml"
    parent.write_text(f"extends: {BASE}\ncamera: {{noise_sgima: 1.0}}\n")
    child = tmp_path / "child.yaml"
    child.write_text("extends: parent.yaml\ntable: {below_camera: 0.42}\n")
    with pytest.raises(ConfigError) as err:
        load_scene(child)
    assert err.value.key == "camera.noise_sgima" and err.value.source == str(parent)
    assert "did you mean 'camera.noise_sigma'" in str(err.value) and str(parent) in str(err.value)


@pytest.mark.parametrize("text, key", [
    ("objects:\n  - {name: bar, length: 0.3, width: 0.08, height: 0.04, colour: [1, 2, 3],\n"
     "     pose: {x: 0.62, y: 0.12}, ends: [{}, {}]}\n", "objects[0].colour"),
    ("objects:\n  - {name: bar, length: 0.3, width: 0.08, height: 0.04, pose: {x: 0.62, y: 0.12},\n"
     "     ends: [{marker: {id: 0, sise: 0.05}}, {}]}\n", "objects[0].ends[0].marker.sise"),
    ("free_markers: [{id: 7, size: 0.05, pose: {x: 0.5, y: 0.1, z: 0.0}}]\n", "free_markers[0].pose.z"),
    ("variants: {high: {table: {below_camera: 0.3, hieght: 1}}}\n", "variants.high.table.hieght"),
    ("lighting: {preset: natural, spot: {u: 0.5, v: 0.5, radius: 0.1, strenght: 0.2}}\n", "lighting.spot.strenght"),
    ("hand: {pixel: [10, 10], scael: 2.0}\n", "hand.scael"),
    ("sed: 3\n", "sed"),
])
def test_unknown_keys_are_refused_with_their_dotted_path(tmp_path, text, key):
    path = tmp_path / "scene.yaml"
    path.write_text(f"extends: {BASE}\n" + text)
    with pytest.raises(ConfigError) as err:
        load_scene(path)
    assert err.value.key == key and err.value.source == str(path), str(err.value)


def test_unknown_keys_of_overrides_and_mappings_are_refused():
    with pytest.raises(ConfigError) as err:
        load_scene(BASE, overrides={"camera": {"noise": 0.0}})
    assert err.value.key == "camera.noise" and err.value.source == "overrides"
    with pytest.raises(ConfigError) as err:
        parse_scene(deep_merge(POSE_SCENE, {"table": {"colour": [1, 2, 3]}}), name="mine")
    assert err.value.key == "table.colour" and err.value.source == "mine"


def test_table1_heights_span_30_to_70_cm_with_both_lights():
    heights = {}
    for light, preset in (("NL", "natural"), ("EL", "lighting")):
        for i in range(1, 6):
            s = load_scene(SCENES / f"table1_{light}_d{i}.yaml")
            assert s.lighting.preset == preset
            heights.setdefault(light, []).append(scene_truth(s)["camera"]["height_above_table"])
    for light in ("NL", "EL"):
        # the camera is placed by FK; the table follows it exactly (below_camera)
        np.testing.assert_allclose(heights[light], [0.30, 0.40, 0.50, 0.60, 0.70], atol=1e-9)


def test_table2_scenes_have_interference_marker_and_hand():
    nl3 = load_scene(SCENES / "table2_NL3.yaml")
    assert len(nl3.objects) == 1 and len(nl3.free_markers) == 1 and len(nl3.markers) == 3
    for name in ("table2_NL4.yaml", "table2_EL4.yaml"):
        s = load_scene(SCENES / name)
        assert sorted(m.id for m in s.markers) == [0, 1, 2, 3]
        assert s.hand is not None and s.hand.over_object == "bar_b"
        # the operator steps back when the robot moves (dualgrasp.sim.operator's defaults)
        assert s.hand.withdraw is HandWithdrawal.ON_MOTION and s.hand.withdraw_after_s == WITHDRAW_AFTER_S
    assert load_scene(SCENES / "table2_EL4.yaml").lighting.preset == "lighting"
    kept = load_scene(SCENES / "table2_NL4.yaml", overrides={"hand": {"withdraw": "never", "withdraw_after_s": 2.5}})
    assert kept.hand.withdraw is HandWithdrawal.NEVER and kept.hand.withdraw_after_s == 2.5
    with pytest.raises(ValueError, match="hand.withdraw"):
        load_scene(SCENES / "table2_NL4.yaml", overrides={"hand": {"withdraw": "later"}})
    with pytest.raises(ValueError, match="withdraw_after_s"):
        load_scene(SCENES / "table2_NL4.yaml", overrides={"hand": {"withdraw_after_s": -1.0}})


def test_camera_from_joint_angles_is_the_urdf_fk():
    s = load_scene(BASE)
    q = [s.camera.joint_positions[f"left_{j}"] for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    np.testing.assert_allclose(s.camera.T_base_camera, load_urdf().fk("left", q, tip="hand_camera"), atol=1e-12)
    # the chosen pose looks straight down (within 0.1 deg) with image right = robot's right
    assert s.camera.T_base_camera[2, 2] < -math.cos(math.radians(0.1))
    assert s.camera.T_base_camera[1, 0] < -0.999


def test_marker_depth_is_camera_height_minus_bar_height():
    for d in (0.3, 0.5, 0.7):
        s = load_scene(BASE, overrides={"table": {"below_camera": d}})
        for m in scene_truth(s)["markers"]:
            # the camera looks down within 0.1 deg, so Z equals the height to 1e-5 m
            assert m["depth"] == pytest.approx(d - 0.04, abs=1e-5)


def test_calibration_errors_make_the_nominal_model():
    s = scene_with(calibration_error={"focal_pct": 2.0, "principal_point_px": [3.0, -4.0],
                                      "distortion_scale": 0.5, "printed_size_pct": -1.0})
    t, n = s.camera.true_model, s.camera.nominal_model
    assert n.fx == pytest.approx(t.fx * 1.02) and n.fy == pytest.approx(t.fy * 1.02)
    assert (n.cx - t.cx, n.cy - t.cy) == pytest.approx((3.0, -4.0))
    np.testing.assert_allclose(n.D, 0.5 * t.D)
    for m in s.markers:
        assert m.size == 0.05 and m.printed_size == pytest.approx(0.05 * 0.99)


def test_other_camera_modes_are_centred_windows_of_the_sensor():
    # as the real robot at 640x400: the focal length of the full sensor, the principal point
    # moved by the centred window (320, 200), camera_info K of the full sensor, P shifted, roi set
    full = scene_with().camera
    s = scene_with(camera={"mode": [640, 400]})
    t, n = s.camera.true_model, s.camera.nominal_model
    assert (t.width, t.height) == (640, 400) and (n.width, n.height) == (640, 400)
    assert t.fx == pytest.approx(403.1498765559809) and t.fy == pytest.approx(403.9409358133219)
    assert (t.cx, t.cy) == pytest.approx((651.3100088479307 - 320, 405.82095914289783 - 200))
    assert (n.cx - full.nominal_model.cx, n.cy - full.nominal_model.cy) == pytest.approx((-320, -200))
    np.testing.assert_array_equal(t.D, full.true_model.D)
    w = s.camera.window
    assert (w.x_offset, w.y_offset, w.width, w.height) == (320, 200, 640, 400)
    f = s.camera.camera_info_fields()
    np.testing.assert_allclose(f["K"], full.nominal_model.K.reshape(-1))           # K of the full sensor
    assert (f["P"][2], f["P"][6]) == pytest.approx((n.cx, n.cy))                    # P of the window
    assert f["roi"] == {"x_offset": 320, "y_offset": 200, "width": 640, "height": 400, "do_rectify": False}
    assert (f["width"], f["height"], f["binning_x"], f["binning_y"]) == (640, 400, 1, 1)
    truth = scene_truth(s)["camera"]
    assert truth["window"]["x_offset"] == 320 and truth["true_calibration"]["width"] == 640
    assert truth["true_calibration"]["K"][2] == pytest.approx(t.cx)
    # the full mode: roi = the whole sensor, K = P
    f = full.camera_info_fields()
    assert f["roi"]["width"] == 1280 and f["K"][2] == f["P"][2] == full.nominal_model.cx


def test_every_baxter_mode_is_a_window_and_the_window_can_move():
    for mode in BAXTER_CAMERA_MODES:
        cam = scene_with(camera={"mode": list(mode)}).camera
        assert (cam.window.width, cam.window.height) == mode
        assert (cam.window.x_offset, cam.window.y_offset) == ((1280 - mode[0]) // 2, (800 - mode[1]) // 2)
        assert cam.true_model.fx == pytest.approx(403.1498765559809)
    moved = scene_with(camera={"mode": [640, 400], "window": [0, 100]}).camera
    assert (moved.true_model.cx, moved.true_model.cy) == pytest.approx((651.3100088479307, 305.82095914289783))
    _key_error("camera.window", deep_merge(POSE_SCENE, {"camera": {"mode": [640, 400], "window": [641, 0]}}))
    _key_error("camera.window", deep_merge(POSE_SCENE, {"camera": {"mode": [640, 400], "window": [0]}}))


def test_lighting_presets_and_overrides():
    assert scene_with().lighting.preset == "natural"
    s = scene_with(lighting={"preset": "lighting", "gain": 1.3})
    assert s.lighting.gain == 1.3 and s.lighting.offset == LIGHTING_PRESETS["lighting"]["offset"]


def test_marker_truth_geometry():
    s = scene_with()
    truth = scene_truth(s)
    for m, t in zip(s.markers, truth["markers"]):
        c = np.array(t["corners_base"])
        edges = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)
        np.testing.assert_allclose(edges, m.printed_size, atol=1e-12)
        local = transform_points(invert_transform(m.T_base_marker), c)
        # TL, TR, BR, BL as printed: x right, y up in the marker frame
        np.testing.assert_allclose(np.sign(local[:, :2]), [[-1, 1], [1, 1], [1, -1], [-1, -1]])
        assert c[:, 2] == pytest.approx(-0.2 + 0.04)  # on the bar's top face


@settings(max_examples=30, deadline=None)
@given(x=st.floats(0.45, 0.8), y=st.floats(-0.1, 0.3), yaw=st.floats(-math.pi, math.pi),
       inset=st.floats(0.0, 0.1))
def test_markers_stay_on_their_bar_anywhere(x, y, yaw, inset):
    s = scene_with(objects=[deep_merge(POSE_SCENE["objects"][0], {
        "pose": {"x": x, "y": y, "yaw": yaw},
        "ends": [{"marker": {"id": 0, "size": 0.05, "offset": [inset, 0.0]}},
                 {"marker": {"id": 1, "size": 0.05, "offset": [inset, 0.0]}}]})])
    obj = s.objects[0]
    for m in obj.markers:
        local = transform_points(invert_transform(obj.T_base_object), marker_corners(m, outer=True))
        assert np.all(np.abs(local[:, 0]) <= obj.length / 2 + 1e-9)
        assert np.all(np.abs(local[:, 1]) <= obj.width / 2 + 1e-9)
        assert np.allclose(local[:, 2], 0.0, atol=1e-12)
    # end 0 is at -x of the bar, end 1 at +x; their distance is fixed by the inset
    c0, c1 = (transform_points(invert_transform(obj.T_base_object), m.T_base_marker[:3, 3]) for m in obj.markers)
    assert c0[0] < 0 < c1[0]
    assert c1[0] - c0[0] == pytest.approx(0.3 - obj.markers[0].outer_size - 2 * inset, abs=1e-9)


def _key_error(match_key, raw):
    with pytest.raises(ValueError, match=re.escape(f"'{match_key}'")):
        parse_scene(raw)


@pytest.mark.parametrize("path, key", [
    (("table",), "table"),
    (("camera",), "camera"),
    (("objects", 0, "length"), "objects[0].length"),
    (("objects", 0, "pose"), "objects[0].pose"),
    (("objects", 0, "ends", 1, "marker", "id"), "objects[0].ends[1].marker.id"),
    (("objects", 0, "ends", 0, "marker", "size"), "objects[0].ends[0].marker.size"),
])
def test_missing_keys_are_named(path, key):
    raw = deep_merge(POSE_SCENE, {})
    node = raw
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]
    _key_error(key, raw)


def test_marker_outside_the_bar_is_rejected():
    raw = deep_merge(POSE_SCENE, {})
    raw["objects"][0]["ends"][1]["marker"]["offset"] = [-0.01, 0.0]   # 1 cm past the end
    _key_error("objects[0].ends[1].marker.offset", raw)
    raw["objects"][0]["ends"][1]["marker"]["offset"] = [0.0, 0.02]    # sideways off the width
    _key_error("objects[0].ends[1].marker.offset", raw)


def test_object_off_the_table_is_rejected():
    raw = deep_merge(POSE_SCENE, {})
    raw["objects"][0]["pose"]["x"] = 1.5   # the default table spans x 0.0 .. 1.4
    _key_error("objects[0].pose", raw)


def test_camera_below_the_table_is_rejected():
    _key_error("camera", deep_merge(POSE_SCENE, {"table": {"z": 0.5}}))


@pytest.mark.parametrize("changes, key", [
    ({"camera": {"pose": {"position": [0.6, 0.1, 0.3], "rpy": [0.0, 0.0, 0.0]}}}, "camera.pose.rpy"),
    ({"camera": {"mode": [1000, 700]}}, "camera.mode"),
    ({"lighting": {"preset": "moonlight"}}, "lighting.preset"),
    ({"table": {"texture": {"kind": "marble"}}}, "table.texture.kind"),
    ({"free_markers": [{"id": 0, "size": 0.05, "pose": {"x": 0.5, "y": 0.3}}]}, "free_markers[0].id"),
    ({"free_markers": [{"id": 5, "size": 0.05, "pose": {"x": 3.0, "y": 0.3}}]}, "free_markers[0].pose"),
    ({"hand": {"over_object": "nothing"}}, "hand.over_object"),
    ({"camera": {"exposure": "manual"}}, "camera.exposure"),
    ({"camera": {"exposure": 0.0}}, "camera.exposure"),
    ({"camera": {"gamma": -1.0}}, "camera.gamma"),
    ({"camera": {"jpeg_quality": 101}}, "camera.jpeg_quality"),
    ({"camera": {"jpeg_quality": 0}}, "camera.jpeg_quality"),
    ({"camera": {"focus_distance": 0.0}}, "camera.focus_distance"),
    ({"camera": {"read_noise": -1.0}}, "camera.read_noise"),
    ({"camera": {"auto_exposure": {"min_gain": 2.0, "max_gain": 1.0}}}, "camera.auto_exposure"),
    ({"objects": [deep_merge(POSE_SCENE["objects"][0], {"ends": [{"marker": {"id": 999999, "size": 0.05}}, {}]})]},
     "objects[0].ends[0].marker.id"),
])
def test_bad_values_are_named(changes, key):
    _key_error(key, deep_merge(POSE_SCENE, changes))


def test_camera_needs_exactly_one_placement():
    raw = deep_merge(POSE_SCENE, {"camera": {"joint_angles": [0.0] * 7}})
    _key_error("camera", raw)


def test_table_needs_exactly_one_height():
    _key_error("table", deep_merge(POSE_SCENE, {"table": {"below_camera": 0.5}}))


def test_unknown_variant_and_bad_file(tmp_path):
    with pytest.raises(ValueError, match="variants"):
        load_scene(BASE, variant="p9_upside_down")
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera: [unclosed")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_scene(bad)
    with pytest.raises(ValueError, match="cannot read"):
        load_scene(tmp_path / "missing.yaml")


def test_extends_merges_and_own_variants_replace(tmp_path):
    child = tmp_path / "child.yaml"
    child.write_text(f"extends: {BASE}\ntable: {{below_camera: 0.42}}\nvariants: {{only: {{seed: 3}}}}\n")
    s = load_scene(child)
    assert scene_truth(s)["camera"]["height_above_table"] == pytest.approx(0.42)
    assert load_scene(child, variant="only").seed == 3
    with pytest.raises(ValueError, match="p1_straight"):
        load_scene(child, variant="p1_straight")  # the base's variants are replaced


def test_truth_is_yaml_safe():
    truth = scene_truth(load_scene(SCENES / "table2_NL4.yaml"))
    again = yaml.safe_load(yaml.safe_dump(truth))
    assert again["markers"][0]["pose_base"] == truth["markers"][0]["pose_base"]


def test_parse_overrides_merges_in_order_and_refuses_bad_ones():
    merged = parse_overrides(["{camera: {noise_sigma: 0}}", "{camera: {blur_sigma: 0.2}, seed: 4}",
                              "{seed: 5}"])
    assert merged == {"camera": {"noise_sigma": 0, "blur_sigma": 0.2}, "seed": 5}
    assert parse_overrides([]) == {}
    with pytest.raises(ValueError, match="must be a YAML mapping"):
        parse_overrides(["[1, 2]"])
    with pytest.raises(ValueError, match="not valid YAML"):
        parse_overrides(["{unclosed"])
    with pytest.raises(ConfigError) as err:
        parse_overrides(["{lighting: {preset: natural}}", "{lighting: {presett: natural}}"])
    assert err.value.key == "lighting.presett" and err.value.source == "--override"


def test_image_formation_keys_and_their_defaults():
    default = load_scene(BASE).camera.formation
    assert (default.focus_distance, default.read_noise, default.shot_noise, default.gamma, default.exposure,
            default.jpeg_quality) == (None, 0.0, 0.0, 1.0, 1.0, None) and not default.sensor_model
    f = load_scene(BASE, overrides={"camera": {"focus_distance": 0.45, "aperture": 0.002, "read_noise": 1.0,
                                               "shot_noise": 0.2, "gamma": 2.2, "exposure": "auto",
                                               "auto_exposure": {"target_mean": 90.0}, "jpeg_quality": 80,
                                               "exposure_time": 0.02}}).camera.formation
    assert (f.focus_distance, f.aperture, f.read_noise, f.shot_noise, f.gamma, f.exposure, f.jpeg_quality,
            f.exposure_time) == (0.45, 0.002, 1.0, 0.2, 2.2, None, 80, 0.02) and f.sensor_model
    assert f.auto_exposure.target_mean == 90.0 and f.auto_exposure.rate == 0.5      # the rest default
    with pytest.raises(ConfigError, match="camera.auto_exposure.targetmean"):
        load_scene(BASE, overrides={"camera": {"auto_exposure": {"targetmean": 90.0}}})


# ------------------------------------------------------------------------------ gripper markers
TAG = {"side": "right", "marker": {"id": 100, "size": 0.05},
       "pose_in_gripper": {"xyz": [0.001, 0.071, -0.118], "rpy": [3.1416, 0.01, -0.015]}}


def test_a_scene_without_gripper_markers_has_none():
    assert scene_with().gripper_markers == ()
    assert scene_truth(scene_with())["gripper_markers"] == []
    assert load_scene(BASE).gripper_markers == ()


def test_gripper_marker_is_parsed_with_its_pose_in_the_gripper_frame():
    s = scene_with(gripper_markers=[TAG], calibration_error={"printed_size_pct": 0.5})
    (g,) = s.gripper_markers
    assert (g.side, g.family, g.id, g.size, g.quiet_zone_cells) == ("right", "tag36h11", 100, 0.05, 1)
    assert g.printed_size == pytest.approx(0.05 * 1.005)       # the scene's printed-size error applies
    R = Rotation.from_euler("xyz", [3.1416, 0.01, -0.015]).as_matrix()
    np.testing.assert_allclose(g.T_gripper_marker[:3, :3], R, atol=1e-12)
    np.testing.assert_allclose(g.T_gripper_marker[:3, 3], [0.001, 0.071, -0.118], atol=1e-12)
    # a gripper marker is not one of the markers fixed in base
    assert [m.id for m in s.markers] == [0, 1]
    # placed: T_base_gripper @ T_gripper_marker, the corners of the printed square around it
    T_base_gripper = make_transform(Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix(), [0.6, -0.1, 0.05])
    m = g.placed(T_base_gripper)
    np.testing.assert_allclose(m.T_base_marker, T_base_gripper @ g.T_gripper_marker, atol=1e-12)
    corners = marker_corners(m)
    truth = scene_truth(s)["gripper_markers"][0]
    np.testing.assert_allclose(corners, transform_points(T_base_gripper, np.array(truth["corners_in_gripper"])),
                               atol=1e-12)
    # TL, TR, BR, BL: x right, y up as printed, z out of the face
    local = transform_points(invert_transform(m.T_base_marker), corners)
    h = g.printed_size / 2
    np.testing.assert_allclose(local, [[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], atol=1e-12)
    assert truth["side"] == "right" and truth["id"] == 100 and truth["pose_in_gripper"]["position"] == \
        pytest.approx([0.001, 0.071, -0.118])


def test_gripper_marker_rpy_defaults_to_zero_and_the_face_looks_up_with_the_gripper_down():
    s = scene_with(gripper_markers=[deep_merge(TAG, {"pose_in_gripper": {"rpy": None}})])
    np.testing.assert_allclose(s.gripper_markers[0].T_gripper_marker[:3, :3], np.eye(3))
    s = scene_with(gripper_markers=[TAG])
    gripper_down = make_transform(Rotation.from_euler("x", math.pi).as_matrix(), [0.6, 0.1, 0.1])  # z along -z base
    face = s.gripper_markers[0].placed(gripper_down).T_base_marker[:3, 2]
    assert face[2] > 0.99


@pytest.mark.parametrize("change, key", [
    ({"side": "middle"}, "gripper_markers[0].side"),
    ({"side": None}, "gripper_markers[0].side"),
    ({"marker": None}, "gripper_markers[0].marker"),
    ({"marker": {"size": -0.05}}, "gripper_markers[0].marker.size"),
    ({"marker": {"id": 9999}}, "gripper_markers[0].marker.id"),
    ({"marker": {"family": "tag99h1"}}, "gripper_markers[0].marker.family"),
    ({"pose_in_gripper": None}, "gripper_markers[0].pose_in_gripper"),
    ({"pose_in_gripper": {"xyz": [0.0, 0.07]}}, "gripper_markers[0].pose_in_gripper.xyz"),
    ({"pose_in_gripper": {"xyz": None}}, "gripper_markers[0].pose_in_gripper.xyz"),
    ({"pose_in_gripper": {"rpy": [0.0, "a", 0.0]}}, "gripper_markers[0].pose_in_gripper.rpy"),
    ({"pose_in_gripper": [0.0, 0.07, -0.12]}, "gripper_markers[0].pose_in_gripper"),
])
def test_a_malformed_gripper_marker_is_refused_naming_its_key(change, key):
    with pytest.raises(ValueError) as err:
        scene_with(gripper_markers=[deep_merge(TAG, change)])
    assert f"'{key}'" in str(err.value)


def test_gripper_markers_must_be_a_list_of_mappings():
    with pytest.raises(ValueError, match="'gripper_markers'"):
        scene_with(gripper_markers=TAG)
    with pytest.raises(ValueError, match=re.escape("'gripper_markers[0]'")):
        scene_with(gripper_markers=[3])


@pytest.mark.parametrize("text, key", [
    ("gripper_markers: [{side: right, colour: 1}]\n", "gripper_markers[0].colour"),
    ("gripper_markers: [{side: right, marker: {id: 100, size: 0.05, yaw: 0.1}}]\n", "gripper_markers[0].marker.yaw"),
    ("gripper_markers: [{side: right, marker: {id: 100, size: 0.05, offset: [0, 0]}}]\n",
     "gripper_markers[0].marker.offset"),
    ("gripper_markers: [{side: right, pose_in_gripper: {xyz: [0, 0, 0], rpy: [0, 0, 0], quat: 1}}]\n",
     "gripper_markers[0].pose_in_gripper.quat"),
])
def test_unknown_gripper_marker_keys_are_refused(tmp_path, text, key):
    f = tmp_path / "s.yaml"
    f.write_text(f"extends: {BASE}\n{text}")
    with pytest.raises(ConfigError) as err:
        load_scene(f)
    assert err.value.key == key and err.value.source == str(f)


def test_gripper_marker_ids_must_not_clash_with_the_scenes_other_markers():
    with pytest.raises(ValueError, match=re.escape("'gripper_markers[0].marker.id'") + ".*appears twice"):
        scene_with(gripper_markers=[deep_merge(TAG, {"marker": {"id": 1}})])            # a bar's
    with pytest.raises(ValueError, match=re.escape("'gripper_markers[0].marker.id'")):
        scene_with(free_markers=[{"id": 100, "size": 0.05, "pose": {"x": 0.7, "y": 0.3}}], gripper_markers=[TAG])
    with pytest.raises(ValueError, match=re.escape("'gripper_markers[1].marker.id'")):
        scene_with(gripper_markers=[TAG, deep_merge(TAG, {"side": "left"})])
    other_family = deep_merge(TAG, {"marker": {"id": 1, "family": "tag25h9"}})          # another family: no clash
    assert scene_with(gripper_markers=[other_family]).gripper_markers[0].family == "tag25h9"


def test_arm_alignment_scene_has_the_true_tag_on_the_right_gripper_and_no_bar():
    s = load_scene(SCENES / "arm_alignment.yaml")
    assert s.objects == () and s.free_markers == () and s.hand is None
    (g,) = s.gripper_markers
    assert (g.side, g.family, g.id, g.size) == ("right", "tag36h11", 100, 0.05)
    assert s.table.z == pytest.approx(s.camera.T_base_camera[2, 3] - 0.50)
    np.testing.assert_allclose(s.camera.T_base_camera[:3, 3], [0.62, 0.12, 0.30], atol=0.01)
    assert s.lighting.preset == "natural"
    # the TRUE mount: 1-2 mm and about 1 deg from the nominal one ([0, 0.07, -0.12], [pi, 0, 0])
    nominal = make_transform(Rotation.from_euler("xyz", [math.pi, 0, 0]).as_matrix(), [0.0, 0.07, -0.12])
    d = invert_transform(nominal) @ g.T_gripper_marker
    assert 1e-3 < np.linalg.norm(d[:3, 3]) < 3e-3
    assert 0.5 < math.degrees(Rotation.from_matrix(d[:3, :3]).magnitude()) < 1.5
    assert load_yaml(SCENES / "arm_alignment.yaml")["variants"] == {}   # none of table1_base's bar positions
