"""Scene model of the simulated left hand camera: table, bars with marked ends, free markers,
lighting, camera placement and calibration errors, an optional hand, markers fixed on the
grippers; and the ground truth.

Frames and units (REP-103): metres, radians, frame ``base`` of Baxter (z up). The table is the
plane z = ``table.z`` in ``base``. An object (a rigid bar, "box") has its frame at the centre of its
top face: x along the length (from end 0 to end 1), y across, z up. A marker frame has x right
and y up as printed, z out of the printed face; its corners are listed top-left, top-right,
bottom-right, bottom-left as printed, its size is the edge of the black square (AprilTag and
ArUco convention). The camera frame ``left_hand_camera`` is the optical frame (x right, y down in
the image, z forward). ``T_a_b`` maps points of frame b into frame a (see transforms.py).
A gripper marker (``gripper_markers``) is given in the frame ``<side>_gripper`` (URDF: at the
fingertips, z along the fingers); it moves with the gripper, so its pose in base is known only
with the gripper's (:meth:`GripperMarker.placed`; the renderer is given the true gripper poses).

Scene files are YAML (config/scenes/*.yaml document every key and default). Two composition
keys keep the paper's many similar scenes short:

* ``extends: other.yaml`` (path relative to the file): the other file is loaded first and this
  file's keys are merged over it (mappings recursively, everything else replaced; a file's
  own ``variants`` replace the inherited ones);
* ``variants: {name: {...overrides...}}``: :func:`load_scene` ``(path, variant=name)`` merges
  one of them over the scene (e.g. the object positions of the paper's Fig. 7(a)).

Every problem (missing key, wrong type, marker outside its bar, object off the table, camera
below the table, ...) raises ``ValueError`` whose message names the key, e.g.
``scene key 'objects[0].ends[1].marker.offset': marker extends 4.0 mm past the bar's end``.
A key the format does not know (a typo such as ``objects[0].colour``) raises
:class:`~dualgrasp.errors.ConfigError` (a ``ValueError``) naming the dotted key and the file it
is in (each file of an ``extends`` chain, its variants and the overrides are checked on their own,
so the message names the file that holds the typo).
Pure module: no rospy.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from dualgrasp.perception.camera import BAXTER_LEFT_HAND_1280x800, CameraModel, SensorWindow
from dualgrasp.perception.camera import baxter_camera_info_fields
from dualgrasp.robot.spec import SIDES
from dualgrasp.transforms import compose, invert_transform, make_transform, transform_points
from dualgrasp.validation import check_finite_scalar
from dualgrasp.config import check_keys, deep_merge
from dualgrasp.sim.operator import WITHDRAW_AFTER_S, HandWithdrawal

__all__ = [
    "BAXTER_CAMERA_MODES",
    "LIGHTING_PRESETS",
    "MarkerSpec",
    "GripperMarker",
    "BarObject",
    "Table",
    "Lighting",
    "CameraSetup",
    "ImageFormation",
    "AutoExposure",
    "HandSpec",
    "Scene",
    "load_scene",
    "load_scene_mapping",
    "parse_overrides",
    "parse_scene",
    "check_scene_keys",
    "scene_truth",
    "marker_corners",
]


#: Baxter's camera modes (width, height) [px] (baxter_interface CameraController.MODES). Every
#: mode below 1280x800 is a window of the 1280x800 sensor (centred unless ``camera.window``
#: moves it), not a binned image: the robot keeps K of the full sensor (sdk_facts.md 1.4).
BAXTER_CAMERA_MODES = ((1280, 800), (960, 600), (640, 400), (480, 300), (384, 240), (320, 200))

#: Named lighting presets. gain: multiplies the scene radiance; offset: added [DN, 0-255];
#: gradient: (gx, gy) relative gain change from the image centre to the right / bottom edge;
#: vignetting: relative gain lost at the image corners; spot: a Gaussian highlight
#: (u, v as fractions of the image, radius as a fraction of the width, strength as relative gain).
#: "The image" is the full 1280x800 sensor: a windowed mode sees its part of the same field.
LIGHTING_PRESETS: Dict[str, Dict[str, Any]] = {
    # daylight from a window on one side: slightly dark, a sideways gradient, lens vignetting
    "natural": {"gain": 0.85, "offset": 0.0, "gradient": [0.12, -0.08], "vignetting": 0.15,
                "spot": None},
    # the paper's "lighting" (extra lamp): brighter, a lifted black level and a highlight
    "lighting": {"gain": 1.10, "offset": 8.0, "gradient": [-0.04, 0.05], "vignetting": 0.08,
                 "spot": {"u": 0.62, "v": 0.38, "radius": 0.25, "strength": 0.30}},
}
LIGHTING_PRESETS["extra_light"] = LIGHTING_PRESETS["lighting"]

_DEFAULT_RIGHT_ARM = {"right_s0": 0.0, "right_s1": -0.55, "right_e0": 0.0, "right_e1": 0.75,
                      "right_w0": 0.0, "right_w1": 1.26, "right_w2": 0.0}
_LEFT_ARM_JOINTS = ("left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2")
_MIN_CAMERA_HEIGHT_M = 0.05       # a camera closer to the table than this is a scene error
_MIN_DOWN_COMPONENT = 0.2         # the optical axis must point at least this much downwards
_REQUIRED = object()


# ---------------------------------------------------------------------------- key helpers
def _err(path: str, message: str) -> ValueError:
    return ValueError(f"scene key '{path}': {message}")


def _sub(path: str, key) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _mapping(value, path: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise _err(path, f"must be a mapping, got {type(value).__name__}")
    return value


def _get(d: Mapping, key: str, path: str, default=_REQUIRED):
    if key in d and d[key] is not None:
        return d[key]
    if default is _REQUIRED:
        raise _err(_sub(path, key), "missing")
    return default


def _num(d: Mapping, key: str, path: str, default=_REQUIRED, positive=False, nonneg=False) -> float:
    p = _sub(path, key)
    value = _get(d, key, path, default)  # raises "missing" itself
    try:
        x = check_finite_scalar(value, p)
    except ValueError:
        raise _err(p, f"must be a finite number, got {value!r}") from None
    if positive and x <= 0:
        raise _err(p, f"must be > 0, got {x}")
    if nonneg and x < 0:
        raise _err(p, f"must be >= 0, got {x}")
    return x


def _vec(d: Mapping, key: str, path: str, n: int, default=_REQUIRED) -> np.ndarray:
    p = _sub(path, key)
    value = _get(d, key, path, default)
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise _err(p, f"must be {n} numbers, got {value!r}") from None
    if arr.size != n or not np.all(np.isfinite(arr)):
        raise _err(p, f"must be {n} finite numbers, got {value!r}")
    return arr


def _int(d: Mapping, key: str, path: str, default=_REQUIRED, minimum=None) -> int:
    p = _sub(path, key)
    value = _get(d, key, path, default)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise _err(p, f"must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise _err(p, f"must be >= {minimum}, got {value}")
    return int(value)


def _color(d: Mapping, key: str, path: str, default) -> Tuple[int, int, int]:
    c = _vec(d, key, path, 3, default)
    if np.any(c < 0) or np.any(c > 255):
        raise _err(_sub(path, key), f"BGR values must be in 0..255, got {c.tolist()}")
    return tuple(int(round(v)) for v in c)


def _yaw_transform(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return make_transform(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), [x, y, z])


# ---------------------------------------------------------------------------- known keys
# The keys of the scene format (config/scenes/table1_base.yaml documents them). A mapping value
# is the schema of a sub-mapping, a one-element list the schema of every item of a list, None a
# leaf (any value: the parser checks it). ``variants`` holds partial scenes (the top schema).
_MARKER_SCHEMA = {"family": None, "id": None, "size": None, "printed_size": None, "quiet_zone_cells": None,
                  "yaw": None}
_PLANAR_POSE_SCHEMA = {"x": None, "y": None, "yaw": None}
# a gripper marker's pose is a full 6-D pose: no in-plane yaw/offset keys
_GRIPPER_MARKER_SCHEMA = {"side": None, "pose_in_gripper": {"xyz": None, "rpy": None},
                          "marker": {k: None for k in ("family", "id", "size", "printed_size", "quiet_zone_cells")}}
_SCENE_SCHEMA: Dict[str, Any] = {
    "extends": None,
    "variants": None,  # walked with the top schema, see _check_schema
    "seed": None,
    "camera": {"pose": {"position": None, "rpy": None}, "joint_angles": None, "other_joints": None,
               "mode": None, "window": None, "rate": None, "blur_sigma": None, "noise_sigma": None, "frame_id": None,
               "true_intrinsics": {"fx": None, "fy": None, "cx": None, "cy": None, "D": None},
               "focus_distance": None, "aperture": None, "read_noise": None, "shot_noise": None, "gamma": None,
               "exposure": None, "exposure_time": None, "jpeg_quality": None,
               "auto_exposure": {"target_mean": None, "rate": None, "jitter": None, "min_gain": None,
                                 "max_gain": None}},
    "calibration_error": {"focal_pct": None, "principal_point_px": None, "distortion_scale": None,
                          "printed_size_pct": None},
    "table": {"z": None, "below_camera": None, "center": None, "size": None, "floor_color": None,
              "texture": {"kind": None, "seed": None, "color": None, "contrast": None, "texel": None}},
    "objects": [{"name": None, "length": None, "width": None, "height": None, "color": None,
                 "pose": _PLANAR_POSE_SCHEMA,
                 "ends": [{"marker": dict(_MARKER_SCHEMA, offset=None)}]}],
    "free_markers": [dict(_MARKER_SCHEMA, pose=_PLANAR_POSE_SCHEMA)],
    "gripper_markers": [_GRIPPER_MARKER_SCHEMA],
    "lighting": {"preset": None, "gain": None, "offset": None, "gradient": None, "vignetting": None,
                 "spot": {"u": None, "v": None, "radius": None, "strength": None}},
    "hand": {"pixel": None, "over_object": None, "pixel_offset": None, "scale": None, "rotation": None,
             "image": None, "center_px": None, "withdraw": None, "withdraw_after_s": None},
}


def check_scene_keys(mapping: Mapping, source: str = "") -> None:
    """Refuse a key the scene format does not know anywhere in ``mapping`` (a whole or partial
    scene, e.g. one file of an ``extends`` chain or an override).

    Raises:
        ConfigError: naming the dotted key (``objects[0].ends[1].marker.sise``) and ``source``.
    """
    _check_schema(mapping, _SCENE_SCHEMA, source, "")


def _check_schema(value, schema, source: str, prefix: str) -> None:
    # Values of the wrong type are left to the parser, whose messages name the key and the problem.
    if isinstance(schema, list):
        if isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                _check_schema(item, schema[0], source, f"{prefix}[{i}]")
        return
    if schema is None or not isinstance(value, Mapping):
        return
    check_keys(value, schema, source, prefix)
    for key, sub in value.items():
        if prefix == "" and key == "variants" and isinstance(sub, Mapping):
            for name, partial in sub.items():
                _check_schema(partial, _SCENE_SCHEMA, source, f"variants.{name}")
        elif schema[key] is not None:
            _check_schema(sub, schema[key], source, _sub(prefix, key))


# ---------------------------------------------------------------------------- model classes
@dataclass(frozen=True)
class MarkerSpec:
    """One printed marker lying flat (face up) on a bar top or on the table.

    Attributes:
        family: marker family (tag36h11, or another family/ArUco dictionary OpenCV draws).
        id: marker id in the family.
        size: NOMINAL edge of the black square [m] (what the detector is configured with).
        printed_size: TRUE edge of the black square as printed [m] (used to render).
        quiet_zone_cells: white border around the black square, in code cells.
        T_base_marker: (4, 4) pose of the marker frame (centre, x right, y up, z out of face).
        object_name: the bar it is on, or None for a free (interference) marker.
        end: 0 or 1 for the bar end it marks, None for a free marker.
    """

    family: str
    id: int
    size: float
    printed_size: float
    quiet_zone_cells: int
    T_base_marker: np.ndarray
    object_name: Optional[str] = None
    end: Optional[int] = None

    @property
    def cells(self) -> int:
        """Code cells across the black square (bits + 2 border cells)."""
        return _family_cells(self.family)

    @property
    def outer_size(self) -> float:
        """Printed edge including the white quiet zone [m]."""
        return self.printed_size * (self.cells + 2 * self.quiet_zone_cells) / self.cells


@dataclass(frozen=True)
class GripperMarker:
    """A printed marker fixed on a gripper (a plate on its side): it moves with the gripper.

    Attributes:
        side: "left" or "right": it rides on the frame ``<side>_gripper`` (URDF: at the
            fingertips, z along the fingers).
        family, id, size, printed_size, quiet_zone_cells: as :class:`MarkerSpec`.
        T_gripper_marker: (4, 4) TRUE pose of the marker frame (centre, x right and y up as
            printed, z out of the printed face) in ``<side>_gripper``.
    """

    side: str
    family: str
    id: int
    size: float
    printed_size: float
    quiet_zone_cells: int
    T_gripper_marker: np.ndarray

    def placed(self, T_base_gripper: np.ndarray) -> MarkerSpec:
        """The marker as a :class:`MarkerSpec` at ``T_base_gripper @ T_gripper_marker`` (the
        gripper's pose in base, (4, 4)): what :func:`marker_corners` and the renderer take."""
        return MarkerSpec(family=self.family, id=self.id, size=self.size, printed_size=self.printed_size,
                          quiet_zone_cells=self.quiet_zone_cells,
                          T_base_marker=compose(np.asarray(T_base_gripper, float), self.T_gripper_marker))


@dataclass(frozen=True)
class BarObject:
    """A rigid bar (box) standing on the table with a graspable end at each side (x = -/+ L/2).

    Attributes:
        name: unique object name.
        length, width, height: box size [m] (x, y, z of the object frame).
        T_base_object: (4, 4) pose of the object frame (centre of the TOP face, x along the length).
        color: BGR colour of the top face (sides are drawn darker).
        markers: the markers on its ends (end 0 first).
    """

    name: str
    length: float
    width: float
    height: float
    T_base_object: np.ndarray
    color: Tuple[int, int, int]
    markers: Tuple[MarkerSpec, ...]

    def end_points_base(self) -> np.ndarray:
        """(2, 3) centres of the top-face end edges (end 0 at x=-L/2, end 1 at x=+L/2) in base [m]."""
        half = self.length / 2.0
        return transform_points(self.T_base_object, np.array([[-half, 0, 0], [half, 0, 0]]))

    def box_corners_base(self) -> np.ndarray:
        """(8, 3) box corners in base [m]: the 4 top corners, then the 4 bottom ones."""
        hl, hw = self.length / 2.0, self.width / 2.0
        xy = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
        top = np.column_stack([xy, np.zeros(4)])
        bottom = np.column_stack([xy, -self.height * np.ones(4)])
        return transform_points(self.T_base_object, np.vstack([top, bottom]))


@dataclass(frozen=True)
class Table:
    """The table: the plane z = ``z`` in base, a rectangle ``size`` centred at ``center``.

    Attributes:
        z: height of the table surface in base [m].
        center: (x, y) of the rectangle's centre in base [m]; size: (sx, sy) [m] (axis-aligned).
        texture: procedural texture kind "wood" or "noise"; texture_seed: its seed;
        color: base BGR colour; contrast: relative texture amplitude; texel: texel size [m].
        floor_color: BGR of what is seen beyond the table's edge (the floor, far below).
    """

    z: float
    center: Tuple[float, float]
    size: Tuple[float, float]
    texture: str = "wood"
    texture_seed: int = 0
    color: Tuple[int, int, int] = (120, 160, 190)
    contrast: float = 0.25
    texel: float = 0.002
    floor_color: Tuple[int, int, int] = (60, 60, 64)

    def contains_xy(self, xy, margin: float = 0.0) -> np.ndarray:
        """Boolean per (N, 2) point [m]: inside the table rectangle by ``margin``."""
        xy = np.atleast_2d(np.asarray(xy, float))
        half = np.asarray(self.size) / 2.0 - margin
        return np.all(np.abs(xy - np.asarray(self.center)) <= half, axis=1)


@dataclass(frozen=True)
class Lighting:
    """Image-space lighting: I = gain * field(u, v) * radiance + offset (see LIGHTING_PRESETS)."""

    preset: str = "natural"
    gain: float = 0.85
    offset: float = 0.0
    gradient: Tuple[float, float] = (0.0, 0.0)
    vignetting: float = 0.0
    spot: Optional[Tuple[float, float, float, float]] = None  # (u, v, radius, strength)


@dataclass(frozen=True)
class AutoExposure:
    """The camera's auto-exposure controller (``camera.exposure: auto``): after each frame the
    exposure gain moves towards the gain that gives ``target_mean`` (mean grey level of the
    frame [DN]): ``gain *= (target_mean / mean) ** rate * exp(jitter * N(0, 1))``, clipped to
    [min_gain, max_gain]; the jitter (seeded) is the controller's metering noise."""

    target_mean: float = 110.0
    rate: float = 0.5
    jitter: float = 0.02
    min_gain: float = 0.25
    max_gain: float = 4.0


@dataclass(frozen=True)
class ImageFormation:
    """What the lens and the sensor do to the scene's radiance beyond ``blur_sigma`` and
    ``noise_sigma`` (issue 18: what makes real images' corner bias; issue 15: auto-exposure and
    motion blur). The defaults leave a render as it was before these keys existed.

    Attributes:
        focus_distance: depth in focus [m]; None: no defocus.
        aperture: lens aperture diameter [m]: a point at depth z is spread over a disc of
            diameter fx * aperture * |1/z - 1/focus_distance| [px] (thin lens, f << z),
            rendered as a Gaussian of a quarter of that (the disc's sigma).
        read_noise: sensor read noise [DN] (standard deviation, linear signal, per channel).
        shot_noise: shot-noise variance per DN of linear signal [DN] (the DN per electron):
            variance = read_noise^2 + shot_noise * signal.
        gamma: tone curve out = 255 (signal / 255) ^ (1 / gamma) after the sensor clips at 255;
            1: linear.
        exposure: exposure gain on the linear signal (before the clip at 255), or None for
            the auto-exposure controller (``auto_exposure``).
        exposure_time: exposure time [s] over which a moving camera smears the image.
        jpeg_quality: None, or the JPEG quality (1-100) the frame is compressed with.
        auto_exposure: the controller used when ``exposure`` is None.
    """

    focus_distance: Optional[float] = None
    aperture: float = 0.001
    read_noise: float = 0.0
    shot_noise: float = 0.0
    gamma: float = 1.0
    exposure: Optional[float] = 1.0
    exposure_time: float = 0.01
    jpeg_quality: Optional[int] = None
    auto_exposure: AutoExposure = field(default_factory=AutoExposure)

    @property
    def sensor_model(self) -> bool:
        """True when the signal goes through the sensor model (shot/read noise, clip, tone
        curve) instead of the plain gain + offset + noise of ``noise_sigma``."""
        return self.read_noise > 0 or self.shot_noise > 0 or self.gamma != 1.0


def _full_baxter_sensor() -> SensorWindow:
    return SensorWindow.full(BAXTER_LEFT_HAND_1280x800.width, BAXTER_LEFT_HAND_1280x800.height)


@dataclass(frozen=True)
class CameraSetup:
    """The simulated left hand camera.

    Attributes:
        true_sensor_model: calibration of the whole 1280x800 sensor used to RENDER (the lens as
            it is).
        nominal_sensor_model: calibration of the whole sensor PUBLISHED in camera_info (what the
            robot believes).
        T_base_camera: (4, 4) pose of the optical frame left_hand_camera in base.
        joint_positions: every robot joint [rad] (left arm placing the camera, right arm and
            head), or None when the camera was placed by ``pose``.
        window: the part of the sensor the camera mode delivers (the whole sensor at 1280x800).
        rate: frame rate [Hz]; blur_sigma: optical blur [px]; noise_sigma: sensor noise [DN].
        formation: defocus, sensor noise model, tone curve, exposure, JPEG (ImageFormation).
        frame_id: camera frame name (no leading slash; the robot's messages add one, see
            :meth:`camera_info_fields` and dualgrasp.ros.bagio.camera_messages).

    :attr:`true_model` and :attr:`nominal_model` are the same calibrations for the delivered
    image (the window): what the renderer draws with and what camera_info means.
    """

    true_sensor_model: CameraModel
    nominal_sensor_model: CameraModel
    T_base_camera: np.ndarray
    joint_positions: Optional[Dict[str, float]]
    window: SensorWindow = field(default_factory=_full_baxter_sensor)
    rate: float = 20.0
    blur_sigma: float = 0.6
    noise_sigma: float = 2.0
    frame_id: str = "left_hand_camera"
    formation: ImageFormation = field(default_factory=ImageFormation)

    @property
    def true_model(self) -> CameraModel:
        """The true calibration of the delivered image (K in the window's pixels)."""
        return self.true_sensor_model.windowed(self.window)

    @property
    def nominal_model(self) -> CameraModel:
        """The published calibration of the delivered image (what a reader of camera_info gets)."""
        return self.nominal_sensor_model.windowed(self.window)

    def camera_info_fields(self) -> dict:
        """The camera_info fields the real robot publishes in this mode: K of the full sensor,
        P shifted by the window, roi = the window, binning 1 (see
        :func:`~dualgrasp.perception.camera.baxter_camera_info_fields`); nominal calibration."""
        return baxter_camera_info_fields(self.nominal_sensor_model, self.window)


@dataclass(frozen=True)
class HandSpec:
    """A hand photo cut-out pasted into the image (it hovers above the scene: drawn last).

    Attributes:
        pixel: (u, v) image position of the hand centre [px, raw image].
        scale: image pixels per cut-out pixel; rotation: in-image rotation [rad], counter-
        clockwise as seen on screen; image_path: RGBA cut-out (default data/hand/hand_rgba.png);
        center_px: hand centre in the cut-out's pixels (data/hand/README.md).
        over_object: the object whose centre it was placed over, if any.
        withdraw: when the operator takes the hand away (``on_motion``: a reaction time after
            the robot first moves; ``never``); withdraw_after_s: that reaction time [s]
            (dualgrasp.sim.operator, its defaults and their source).
    """

    pixel: Tuple[float, float]
    scale: float
    rotation: float
    image_path: str
    center_px: Tuple[float, float]
    over_object: Optional[str] = None
    withdraw: HandWithdrawal = HandWithdrawal.ON_MOTION
    withdraw_after_s: float = WITHDRAW_AFTER_S


@dataclass(frozen=True)
class Scene:
    """A whole scene (see the module docstring); build it with :func:`load_scene`."""

    name: str
    table: Table
    objects: Tuple[BarObject, ...]
    free_markers: Tuple[MarkerSpec, ...]
    lighting: Lighting
    camera: CameraSetup
    hand: Optional[HandSpec]
    seed: int
    params: Dict[str, Any] = field(default_factory=dict)  # the merged scene dict, for truth files
    gripper_markers: Tuple[GripperMarker, ...] = ()       # markers riding on the grippers

    @property
    def markers(self) -> List[MarkerSpec]:
        """Every marker fixed in base: the objects' (in object order, end 0 first), then the free
        ones (not the :attr:`gripper_markers`, whose pose is the gripper's)."""
        return [m for o in self.objects for m in o.markers] + list(self.free_markers)


# ---------------------------------------------------------------------------- families
def _family_cells(family: str) -> int:
    # local import keeps scene.py importable for validation without the detector's deps
    import cv2

    from dualgrasp.perception.markers import _APRILTAG_TO_ARUCO  # the one family table of the project

    name = _APRILTAG_TO_ARUCO.get(family, family)
    if not hasattr(cv2.aruco, name):
        raise ValueError(f"unknown marker family {family!r}")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)).markerSize + 2


def _family_count(family: str) -> int:
    import cv2

    from dualgrasp.perception.markers import _APRILTAG_TO_ARUCO

    name = _APRILTAG_TO_ARUCO.get(family, family)
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)).bytesList.shape[0]


# ---------------------------------------------------------------------------- parsing
def load_scene(path, variant: Optional[str] = None, overrides: Optional[Mapping] = None) -> Scene:
    """Load a scene YAML file (following ``extends``), merge ``variant`` and ``overrides``.

    Args:
        path: scene file.
        variant: name of an entry of the file's ``variants`` mapping, or None.
        overrides: a mapping merged last (tests and tools: e.g. ``{"camera": {"noise_sigma": 0}}``).
    Raises:
        ValueError: unreadable file, unknown variant, or any scene error (naming the key).
    """
    raw = load_scene_mapping(path)
    return parse_scene(raw, variant=variant, overrides=overrides, name=Path(path).stem, source=str(path))


def parse_overrides(texts: Sequence[str], source: str = "--override") -> dict:
    """YAML mappings (e.g. ``'{camera: {noise_sigma: 0}}'``, one per text) merged in order into one
    override mapping for :func:`load_scene`.

    Raises:
        ValueError: a text that is not a YAML mapping; ConfigError: a key the format does not know.
    """
    merged: dict = {}
    for text in texts:
        try:
            extra = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"{source} is not valid YAML: {text!r}: {exc}") from None
        if not isinstance(extra, Mapping):
            raise ValueError(f"{source} must be a YAML mapping, got {text!r}")
        check_scene_keys(extra, source)
        merged = deep_merge(merged, extra)
    return merged


def load_scene_mapping(path) -> dict:
    """The scene file's mapping with its ``extends`` chain merged (variants not applied).

    Raises:
        ValueError: unreadable file or bad ``extends``; ConfigError: a key the format does not know.
    """
    return _load_yaml_chain(Path(path), depth=0)


def _load_yaml_chain(path: Path, depth: int) -> dict:
    if depth > 8:
        raise _err("extends", f"chain too deep (a cycle?) at {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ValueError(f"cannot read scene file {path}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"scene file {path} is not valid YAML: {exc}") from None
    data = dict(_mapping(data if data is not None else {}, f"<{path.name}>"))
    check_scene_keys(data, str(path))
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise _err("extends", f"must be a file name, got {parent!r}")
    base = _load_yaml_chain(path.parent / parent, depth + 1)
    if "variants" in data:
        base.pop("variants", None)  # a file's own variants replace the inherited ones
    return deep_merge(base, data)


def parse_scene(raw: Mapping, variant: Optional[str] = None, overrides: Optional[Mapping] = None,
                name: str = "scene", source: str = "") -> Scene:
    """Build a :class:`Scene` from a scene mapping (the YAML content); see :func:`load_scene`.
    ``source`` names where ``raw`` came from in messages (default: the scene's ``name``)."""
    raw = dict(_mapping(raw, "<scene>"))
    check_scene_keys(raw, source or name)
    if overrides:
        check_scene_keys(overrides, "overrides")
    variants = raw.pop("variants", None) or {}
    _mapping(variants, "variants")
    if variant is not None:
        if variant not in variants:
            raise _err("variants", f"no variant {variant!r}; known: {sorted(variants)}")
        raw = deep_merge(raw, _mapping(variants[variant], _sub("variants", variant)))
        name = f"{name}:{variant}"
    if overrides:
        raw = deep_merge(raw, overrides)

    seed = _int(raw, "seed", "", 0, minimum=0)
    camera_d = _mapping(_get(raw, "camera", ""), "camera")
    cam_pose_only = _camera_pose(camera_d)
    table = _parse_table(_mapping(_get(raw, "table", ""), "table"), cam_pose_only)
    camera = _parse_camera(camera_d, _mapping(raw.get("calibration_error") or {}, "calibration_error"),
                           cam_pose_only)
    _check_camera_above_table(camera, table)
    printed_pct = _num(raw.get("calibration_error") or {}, "printed_size_pct", "calibration_error", 0.0)

    objects = []
    names = set()
    for i, od in enumerate(raw.get("objects") or []):
        path = f"objects[{i}]"
        obj = _parse_object(_mapping(od, path), path, table, printed_pct)
        if obj.name in names:
            raise _err(_sub(path, "name"), f"duplicate object name {obj.name!r}")
        names.add(obj.name)
        objects.append(obj)
    free = []
    for i, md in enumerate(raw.get("free_markers") or []):
        path = f"free_markers[{i}]"
        free.append(_parse_free_marker(_mapping(md, path), path, table, printed_pct))
    gripper = []
    for i, gd in enumerate(_list(raw.get("gripper_markers") or [], "gripper_markers")):
        path = f"gripper_markers[{i}]"
        gripper.append(_parse_gripper_marker(_mapping(gd, path), path, printed_pct))
    _check_unique_ids(objects, free, gripper)

    lighting = _parse_lighting(raw.get("lighting") or {})
    hand = None
    if raw.get("hand"):
        hand = _parse_hand(_mapping(raw["hand"], "hand"), objects, camera)
    return Scene(name=name, table=table, objects=tuple(objects), free_markers=tuple(free),
                 lighting=lighting, camera=camera, hand=hand, seed=seed, params=_plain(raw),
                 gripper_markers=tuple(gripper))


def _plain(value):
    """The mapping as plain YAML-safe Python types (numpy scalars and tuples converted)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _camera_pose(camera_d: Mapping) -> Tuple[np.ndarray, Optional[Dict[str, float]]]:
    """(T_base_camera, joint positions or None) from ``camera.pose`` or ``camera.joint_angles``."""
    has_pose, has_q = camera_d.get("pose") is not None, camera_d.get("joint_angles") is not None
    if has_pose == has_q:
        raise _err("camera", "give exactly one of 'pose' (position, rpy) or 'joint_angles'")
    if has_pose:
        pd = _mapping(camera_d["pose"], "camera.pose")
        pos = _vec(pd, "position", "camera.pose", 3)
        rpy = _vec(pd, "rpy", "camera.pose", 3)
        R = Rotation.from_euler("xyz", rpy).as_matrix()  # fixed-axis roll, pitch, yaw (URDF rpy)
        return make_transform(R, pos), None
    q = camera_d["joint_angles"]
    if isinstance(q, Mapping):
        missing = [j for j in _LEFT_ARM_JOINTS if j not in q]
        if missing:
            raise _err("camera.joint_angles", f"missing joints {missing}")
        q_left = [q[j] for j in _LEFT_ARM_JOINTS]
    else:
        q_left = q
    arr = _vec({"joint_angles": q_left}, "joint_angles", "camera", 7)
    joints = dict(zip(_LEFT_ARM_JOINTS, arr.tolist()))
    joints.update(_DEFAULT_RIGHT_ARM)
    joints["head_pan"] = 0.0
    extra = _mapping(camera_d.get("other_joints") or {}, "camera.other_joints")
    for k, v in extra.items():
        joints[str(k)] = check_finite_scalar(v, f"camera.other_joints.{k}")
    from dualgrasp.robot.kinematics import load_urdf  # the project's URDF model (PyKDL)

    model = _robot_model(load_urdf)
    try:
        T = model.fk("left", arr, tip="hand_camera")
    except ValueError as exc:
        raise _err("camera.joint_angles", str(exc)) from None
    lower, upper, _ = model.joint_limits("left")
    bad = [j for j, v, lo, hi in zip(_LEFT_ARM_JOINTS, arr, lower, upper) if not lo - 1e-9 <= v <= hi + 1e-9]
    if bad:
        raise _err("camera.joint_angles", f"outside the joint limits: {bad}")
    return T, joints


_MODEL_CACHE: Dict[str, Any] = {}


def _robot_model(load_urdf):
    if "model" not in _MODEL_CACHE:
        _MODEL_CACHE["model"] = load_urdf()
    return _MODEL_CACHE["model"]


def _parse_table(d: Mapping, cam_pose) -> Table:
    T_base_camera = cam_pose[0]
    has_z, has_below = d.get("z") is not None, d.get("below_camera") is not None
    if has_z == has_below:
        raise _err("table", "give exactly one of 'z' (surface height in base) or 'below_camera'")
    if has_z:
        z = _num(d, "z", "table")
    else:
        z = float(T_base_camera[2, 3]) - _num(d, "below_camera", "table", positive=True)
    tex = _mapping(d.get("texture") or {}, "table.texture")
    kind = str(tex.get("kind", "wood"))
    if kind not in ("wood", "noise"):
        raise _err("table.texture.kind", f"must be 'wood' or 'noise', got {kind!r}")
    size = _vec(d, "size", "table", 2, [1.40, 1.80])
    if np.any(size <= 0):
        raise _err("table.size", f"must be positive, got {size.tolist()}")
    return Table(
        z=z,
        center=tuple(_vec(d, "center", "table", 2, [0.70, 0.10]).tolist()),
        size=tuple(size.tolist()),
        texture=kind,
        texture_seed=_int(tex, "seed", "table.texture", 0, minimum=0),
        color=_color(tex, "color", "table.texture", [120, 160, 190]),
        contrast=_num(tex, "contrast", "table.texture", 0.25, nonneg=True),
        texel=_num(tex, "texel", "table.texture", 0.002, positive=True),
        floor_color=_color(d, "floor_color", "table", [60, 60, 64]),
    )


def _parse_camera(d: Mapping, err: Mapping, cam_pose) -> CameraSetup:
    T_base_camera, joints = cam_pose
    mode = tuple(int(v) for v in _vec(d, "mode", "camera", 2, [1280, 800]))
    if mode not in BAXTER_CAMERA_MODES:
        raise _err("camera.mode", f"{list(mode)} is not a Baxter camera mode {[list(m) for m in BAXTER_CAMERA_MODES]}")
    true_model = BAXTER_LEFT_HAND_1280x800
    if d.get("true_intrinsics") is not None:
        ti = _mapping(d["true_intrinsics"], "camera.true_intrinsics")
        p = "camera.true_intrinsics"
        true_model = CameraModel.from_intrinsics(
            _num(ti, "fx", p, positive=True), _num(ti, "fy", p, positive=True),
            _num(ti, "cx", p), _num(ti, "cy", p), D=_vec(ti, "D", p, 5, [0, 0, 0, 0, 0]),
            width=1280, height=800)
    window = _parse_window(d, mode, true_model)
    nominal = _nominal_model(true_model, err)
    down = -float(T_base_camera[2, 2])  # z of the optical axis, negated: 1 = straight down
    if down < _MIN_DOWN_COMPONENT:
        key = "camera.pose.rpy" if joints is None else "camera.joint_angles"
        raise _err(key, f"the camera must look down at the table (optical axis z = {-down:.2f} in base)")
    return CameraSetup(
        true_sensor_model=true_model, nominal_sensor_model=nominal, T_base_camera=T_base_camera,
        joint_positions=joints, window=window,
        rate=_num(d, "rate", "camera", 20.0, positive=True),
        blur_sigma=_num(d, "blur_sigma", "camera", 0.6, nonneg=True),
        noise_sigma=_num(d, "noise_sigma", "camera", 2.0, nonneg=True),
        frame_id=str(d.get("frame_id", "left_hand_camera")).lstrip("/"),
        formation=_parse_formation(d),
    )


def _parse_formation(d: Mapping) -> ImageFormation:
    """camera's image-formation keys (ImageFormation); absent keys keep today's renders."""
    p = "camera"
    focus = d.get("focus_distance")
    exposure = d.get("exposure")
    if exposure is None:
        gain = 1.0
    elif isinstance(exposure, str) and exposure == "auto":
        gain = None
    elif isinstance(exposure, str):
        raise _err("camera.exposure", f"must be a gain > 0 or 'auto', got {exposure!r}")
    else:
        gain = _num(d, "exposure", p, positive=True)
    quality = d.get("jpeg_quality")
    if quality is not None:
        quality = _int(d, "jpeg_quality", p, minimum=1)
        if quality > 100:
            raise _err("camera.jpeg_quality", f"must be 1..100, got {quality}")
    ae = _mapping(d.get("auto_exposure") or {}, "camera.auto_exposure")
    pa = "camera.auto_exposure"
    auto = AutoExposure(target_mean=_num(ae, "target_mean", pa, 110.0, positive=True),
                        rate=_num(ae, "rate", pa, 0.5, nonneg=True), jitter=_num(ae, "jitter", pa, 0.02, nonneg=True),
                        min_gain=_num(ae, "min_gain", pa, 0.25, positive=True),
                        max_gain=_num(ae, "max_gain", pa, 4.0, positive=True))
    if auto.min_gain > auto.max_gain:
        raise _err("camera.auto_exposure", f"min_gain {auto.min_gain} > max_gain {auto.max_gain}")
    gamma = _num(d, "gamma", p, 1.0, positive=True)
    return ImageFormation(
        focus_distance=None if focus is None else _num(d, "focus_distance", p, positive=True),
        aperture=_num(d, "aperture", p, 0.001, nonneg=True),
        read_noise=_num(d, "read_noise", p, 0.0, nonneg=True), shot_noise=_num(d, "shot_noise", p, 0.0, nonneg=True),
        gamma=gamma, exposure=gain, exposure_time=_num(d, "exposure_time", p, 0.01, nonneg=True),
        jpeg_quality=quality, auto_exposure=auto)


def _parse_window(d: Mapping, mode: Tuple[int, int], sensor: CameraModel) -> SensorWindow:
    """The sensor window of camera ``mode``: centred (Baxter's default), or its top-left pixel
    ``camera.window: [x, y]`` (baxter_interface's WINDOW_X/Y)."""
    if d.get("window") is None:
        return SensorWindow.centred(mode[0], mode[1], sensor.width, sensor.height)
    xy = _vec(d, "window", "camera", 2)
    try:
        return SensorWindow(xy[0], xy[1], mode[0], mode[1], sensor.width, sensor.height)
    except ValueError as exc:
        raise _err("camera.window", str(exc)) from None


def _nominal_model(true_model: CameraModel, err: Mapping) -> CameraModel:
    """The published calibration: the true one with the scene's calibration errors applied."""
    p = "calibration_error"
    focal = 1.0 + _num(err, "focal_pct", p, 0.0) / 100.0
    if focal <= 0:
        raise _err(f"{p}.focal_pct", "must be > -100")
    dpp = _vec(err, "principal_point_px", p, 2, [0.0, 0.0])
    dscale = _num(err, "distortion_scale", p, 1.0)
    return CameraModel.from_intrinsics(
        true_model.fx * focal, true_model.fy * focal, true_model.cx + dpp[0], true_model.cy + dpp[1],
        D=true_model.D * dscale, width=true_model.width, height=true_model.height)


def _check_camera_above_table(camera: CameraSetup, table: Table) -> None:
    height = float(camera.T_base_camera[2, 3]) - table.z
    if height < _MIN_CAMERA_HEIGHT_M:
        raise _err("camera",
                   f"the camera must be above the table by >= {_MIN_CAMERA_HEIGHT_M} m; it is "
                   f"{height:.3f} m above it (camera z {camera.T_base_camera[2, 3]:.3f}, table z {table.z:.3f})")


def _parse_marker(d: Mapping, path: str, printed_pct: float) -> dict:
    family = str(_get(d, "family", path, "tag36h11"))
    try:
        count = _family_count(family)
    except (ValueError, AttributeError):
        raise _err(_sub(path, "family"), f"unknown marker family {family!r}") from None
    mid = _int(d, "id", path, minimum=0)
    if mid >= count:
        raise _err(_sub(path, "id"), f"{mid} is out of range for {family} (0..{count - 1})")
    size = _num(d, "size", path, positive=True)
    printed = _num(d, "printed_size", path, size * (1.0 + printed_pct / 100.0), positive=True)
    quiet = _int(d, "quiet_zone_cells", path, 1, minimum=0)
    return {"family": family, "id": mid, "size": size, "printed_size": printed, "quiet_zone_cells": quiet,
            "yaw": _num(d, "yaw", path, 0.0)}


def _parse_object(d: Mapping, path: str, table: Table, printed_pct: float) -> BarObject:
    name = str(_get(d, "name", path))
    length = _num(d, "length", path, positive=True)
    width = _num(d, "width", path, positive=True)
    height = _num(d, "height", path, positive=True)
    pose = _mapping(_get(d, "pose", path), _sub(path, "pose"))
    x, y = _num(pose, "x", _sub(path, "pose")), _num(pose, "y", _sub(path, "pose"))
    yaw = _num(pose, "yaw", _sub(path, "pose"), 0.0)
    T_base_object = _yaw_transform(x, y, table.z + height, yaw)
    ends = _get(d, "ends", path)
    if not isinstance(ends, (list, tuple)) or len(ends) != 2:
        raise _err(_sub(path, "ends"), "must list exactly two graspable ends (end 0 at -x, end 1 at +x)")
    markers = []
    for e, end_d in enumerate(ends):
        epath = f"{path}.ends[{e}]"
        end_d = _mapping(end_d, epath)
        if end_d.get("marker") is None:
            continue  # an unmarked end is allowed (the paper's markers sit on both, by default)
        mpath = _sub(epath, "marker")
        marker_d = _mapping(end_d["marker"], mpath)
        md = _parse_marker(marker_d, mpath, printed_pct)
        md["offset"] = _vec(marker_d, "offset", mpath, 2, [0.0, 0.0])
        markers.append(_place_end_marker(md, e, length, width, T_base_object, name, mpath))
    obj = BarObject(name=name, length=length, width=width, height=height, T_base_object=T_base_object,
                    color=_color(d, "color", path, [70, 140, 215]), markers=tuple(markers))
    bottom = obj.box_corners_base()[4:, :2]
    if not np.all(table.contains_xy(bottom)):
        raise _err(_sub(path, "pose"), f"object {name!r} is (partly) off the table "
                   f"(table centre {list(table.center)}, size {list(table.size)})")
    return obj


def _place_end_marker(md: dict, end: int, length: float, width: float, T_base_object: np.ndarray,
                      obj_name: str, mpath: str) -> MarkerSpec:
    """Marker on the top face at end ``end``: flush with that end, moved by ``offset``
    ([inward along the bar, across (+y)] [m]) and rotated in-plane by ``yaw`` [rad]."""
    cells = _family_cells(md["family"])
    outer = md["printed_size"] * (cells + 2 * md["quiet_zone_cells"]) / cells
    offset = md["offset"]
    sign = -1.0 if end == 0 else 1.0
    cx = sign * (length / 2.0 - outer / 2.0 - offset[0])
    cy = offset[1]
    T_obj_marker = _yaw_transform(cx, cy, 0.0, md["yaw"])
    # the printed square with its quiet zone must lie on the top face (the paper glues it there)
    half = outer / 2.0
    sq = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]])
    pts = transform_points(T_obj_marker, sq)
    over_x = float(np.max(np.abs(pts[:, 0])) - length / 2.0)
    over_y = float(np.max(np.abs(pts[:, 1])) - width / 2.0)
    if over_x > 1e-9 or over_y > 1e-9:
        raise _err(_sub(mpath, "offset"),
                   f"marker {md['id']} (with quiet zone, {outer * 1000:.1f} mm) extends "
                   f"{max(over_x, over_y) * 1000:.1f} mm past the top face of {obj_name!r}")
    return MarkerSpec(family=md["family"], id=md["id"], size=md["size"], printed_size=md["printed_size"],
                      quiet_zone_cells=md["quiet_zone_cells"], T_base_marker=compose(T_base_object, T_obj_marker),
                      object_name=obj_name, end=end)


def _parse_free_marker(d: Mapping, path: str, table: Table, printed_pct: float) -> MarkerSpec:
    md = _parse_marker(d, path, printed_pct)
    pose = _mapping(_get(d, "pose", path), _sub(path, "pose"))
    x, y = _num(pose, "x", _sub(path, "pose")), _num(pose, "y", _sub(path, "pose"))
    yaw = _num(pose, "yaw", _sub(path, "pose"), 0.0)
    m = MarkerSpec(family=md["family"], id=md["id"], size=md["size"], printed_size=md["printed_size"],
                   quiet_zone_cells=md["quiet_zone_cells"], T_base_marker=_yaw_transform(x, y, table.z, yaw))
    if not np.all(table.contains_xy(marker_corners(m, outer=True)[:, :2])):
        raise _err(_sub(path, "pose"), f"free marker {m.id} is (partly) off the table")
    return m


def _list(value, path: str) -> list:
    if not isinstance(value, (list, tuple)):
        raise _err(path, f"must be a list, got {type(value).__name__}")
    return list(value)


def _parse_gripper_marker(d: Mapping, path: str, printed_pct: float) -> GripperMarker:
    """``{side, marker: {family, id, size, printed_size, quiet_zone_cells}, pose_in_gripper:
    {xyz, rpy}}``: rpy fixed-axis roll, pitch, yaw (URDF, scipy "xyz"), default [0, 0, 0]."""
    side = _get(d, "side", path)
    if side not in SIDES:
        raise _err(_sub(path, "side"), f"must be one of {list(SIDES)}, got {side!r}")
    mpath = _sub(path, "marker")
    md = _parse_marker(_mapping(_get(d, "marker", path), mpath), mpath, printed_pct)
    ppath = _sub(path, "pose_in_gripper")
    pose = _mapping(_get(d, "pose_in_gripper", path), ppath)
    R = Rotation.from_euler("xyz", _vec(pose, "rpy", ppath, 3, [0.0, 0.0, 0.0])).as_matrix()
    return GripperMarker(side=str(side), family=md["family"], id=md["id"], size=md["size"],
                         printed_size=md["printed_size"], quiet_zone_cells=md["quiet_zone_cells"],
                         T_gripper_marker=make_transform(R, _vec(pose, "xyz", ppath, 3)))


def _check_unique_ids(objects: Sequence[BarObject], free: Sequence[MarkerSpec],
                      gripper: Sequence[GripperMarker] = ()) -> None:
    seen = {}
    entries = [(m, f"objects[{i}].ends[{m.end}].marker.id") for i, o in enumerate(objects) for m in o.markers]
    entries += [(m, f"free_markers[{j}].id") for j, m in enumerate(free)]
    entries += [(m, f"gripper_markers[{k}].marker.id") for k, m in enumerate(gripper)]
    for m, path in entries:
        key = (m.family, m.id)
        if key in seen:
            raise _err(path, f"marker {m.family} id {m.id} appears twice (also at {seen[key]})")
        seen[key] = path


def _parse_lighting(d) -> Lighting:
    d = _mapping(d, "lighting")
    preset = str(d.get("preset", "natural"))
    if preset not in LIGHTING_PRESETS:
        raise _err("lighting.preset", f"unknown preset {preset!r}; known: {sorted(LIGHTING_PRESETS)}")
    merged = deep_merge(LIGHTING_PRESETS[preset], {k: v for k, v in d.items() if k != "preset"})
    spot = merged.get("spot")
    spot_t = None
    if spot:
        sp = _mapping(spot, "lighting.spot")
        spot_t = (_num(sp, "u", "lighting.spot"), _num(sp, "v", "lighting.spot"),
                  _num(sp, "radius", "lighting.spot", positive=True), _num(sp, "strength", "lighting.spot"))
    return Lighting(preset=preset, gain=_num(merged, "gain", "lighting", positive=True),
                    offset=_num(merged, "offset", "lighting"),
                    gradient=tuple(_vec(merged, "gradient", "lighting", 2).tolist()),
                    vignetting=_num(merged, "vignetting", "lighting", 0.0, nonneg=True), spot=spot_t)


def _parse_hand(d: Mapping, objects: Sequence[BarObject], camera: CameraSetup) -> HandSpec:
    has_px, has_obj = d.get("pixel") is not None, d.get("over_object") is not None
    if has_px == has_obj:
        raise _err("hand", "give exactly one of 'pixel' [u, v] or 'over_object' (an object name)")
    over = None
    if has_px:
        u, v = _vec(d, "pixel", "hand", 2)
    else:
        over = str(d["over_object"])
        match = [o for o in objects if o.name == over]
        if not match:
            raise _err("hand.over_object", f"no object named {over!r}")
        T_cam_obj = compose(invert_transform(camera.T_base_camera), match[0].T_base_object)
        if T_cam_obj[2, 3] <= 0:
            raise _err("hand.over_object", f"object {over!r} is behind the camera")
        u, v = camera.true_model.project(T_cam_obj[:3, 3])[0]
        du, dv = _vec(d, "pixel_offset", "hand", 2, [0.0, 0.0])
        u, v = u + du, v + dv
    from dualgrasp.resources import package_root

    image_path = str(d.get("image", "data/hand/hand_rgba.png"))
    if not Path(image_path).is_absolute():
        image_path = str(package_root() / image_path)
    if not Path(image_path).is_file():
        raise _err("hand.image", f"cut-out not found: {image_path}")
    withdraw = str(d.get("withdraw", HandWithdrawal.ON_MOTION.value))
    if withdraw not in {w.value for w in HandWithdrawal}:
        raise _err("hand.withdraw", f"unknown {withdraw!r}; known: {[w.value for w in HandWithdrawal]}")
    return HandSpec(pixel=(float(u), float(v)), scale=_num(d, "scale", "hand", 1.0, positive=True),
                    rotation=_num(d, "rotation", "hand", 0.0), image_path=image_path,
                    center_px=tuple(_vec(d, "center_px", "hand", 2, HAND_CUTOUT_CENTER_PX).tolist()),
                    over_object=over, withdraw=HandWithdrawal(withdraw),
                    withdraw_after_s=_num(d, "withdraw_after_s", "hand", WITHDRAW_AFTER_S, nonneg=True))


#: Centre of the hand in data/hand/hand_rgba.png [px] (mask centroid, see data/hand/README.md).
HAND_CUTOUT_CENTER_PX = (132.4, 144.8)


# ---------------------------------------------------------------------------- truth
def marker_corners(marker: MarkerSpec, outer: bool = False) -> np.ndarray:
    """(4, 3) corners in base [m], TL, TR, BR, BL as printed: of the black square (the printed
    size), or of the outer edge of the quiet zone when ``outer``."""
    h = (marker.outer_size if outer else marker.printed_size) / 2.0
    local = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    return transform_points(marker.T_base_marker, local)


def _pose_dict(T: np.ndarray) -> dict:
    q = Rotation.from_matrix(T[:3, :3]).as_quat()
    return {"position": [float(v) for v in T[:3, 3]], "orientation_xyzw": [float(v) for v in q]}


def _model_dict(m: CameraModel) -> dict:
    return {"width": m.width, "height": m.height, "K": [float(v) for v in m.K.reshape(-1)],
            "D": [float(v) for v in m.D]}


def _gripper_marker_dict(g: GripperMarker) -> dict:
    at_origin = g.placed(np.eye(4))       # the gripper frame at base's origin: corners in the gripper frame
    return {"side": g.side, "family": g.family, "id": g.id, "size": g.size, "printed_size": g.printed_size,
            "pose_in_gripper": _pose_dict(g.T_gripper_marker), "corners_in_gripper": marker_corners(at_origin).tolist()}


def scene_truth(scene: Scene) -> dict:
    """Ground truth of a scene as plain YAML-safe data.

    Contents: ``camera`` (frame, T_base_camera pose, joint positions, ``true_calibration`` and
    ``nominal_calibration`` of the delivered image, the sensor ``window`` it shows), ``table_z``,
    ``objects`` (pose of the top-face centre, size, end points, marker ids), ``markers`` (per
    marker: family, id, nominal and printed size, pose in base, corners in base TL/TR/BR/BL,
    ``depth`` = Z of its centre in the camera frame [m], raw pixel centre and corners through
    the TRUE calibration, whether it is fully in the image), ``gripper_markers`` (per marker on
    a gripper: side, family, id, nominal and printed size, its TRUE pose in ``<side>_gripper``
    and its corners there TL/TR/BR/BL: where it is in base depends on the gripper), and
    ``scene`` (the merged scene parameters). Poses: position [m], quaternion x y z w.
    """
    cam = scene.camera
    T_cam_base = invert_transform(cam.T_base_camera)
    markers = []
    for m in scene.markers:
        corners = marker_corners(m)
        c_cam = transform_points(T_cam_base, m.T_base_marker[:3, 3])
        corners_cam = transform_points(T_cam_base, corners)
        entry = {"family": m.family, "id": m.id, "size": m.size, "printed_size": m.printed_size,
                 "object": m.object_name, "end": m.end, "pose_base": _pose_dict(m.T_base_marker),
                 "pose_camera": _pose_dict(compose(T_cam_base, m.T_base_marker)),
                 "corners_base": corners.tolist(), "depth": float(c_cam[2])}
        if np.all(corners_cam[:, 2] > 0):
            px = cam.true_model.project(np.vstack([c_cam, corners_cam]))
            entry["center_px"] = px[0].tolist()
            entry["corners_px"] = px[1:].tolist()
            entry["in_image"] = bool(np.all(cam.true_model.in_image(px[1:], margin=1.0)))
        else:
            entry["in_image"] = False
        markers.append(entry)
    objects = [{"name": o.name, "length": o.length, "width": o.width, "height": o.height,
                "pose_base": _pose_dict(o.T_base_object), "end_points_base": o.end_points_base().tolist(),
                "marker_ids": [m.id for m in o.markers]} for o in scene.objects]
    return {
        "scene_name": scene.name,
        "camera": {"frame_id": cam.frame_id, "T_base_camera": _pose_dict(cam.T_base_camera),
                   "height_above_table": float(cam.T_base_camera[2, 3] - scene.table.z),
                   "joint_positions": dict(cam.joint_positions) if cam.joint_positions else None,
                   "true_calibration": _model_dict(cam.true_model),
                   "nominal_calibration": _model_dict(cam.nominal_model),
                   "window": asdict(cam.window),
                   "rate": cam.rate},
        "table_z": scene.table.z,
        "objects": objects,
        "markers": markers,
        "gripper_markers": [_gripper_marker_dict(g) for g in scene.gripper_markers],
        "scene": scene.params,
    }
