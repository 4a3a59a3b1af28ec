"""Arm alignment: the right arm as the left hand camera sees it, from a tag on the right gripper
(pure: no rospy).

The left arm holds the hand camera at a view pose; the right arm presents a tag fixed on its
gripper (:class:`TagSpec`, config/arm_alignment.yaml) under the camera at N poses. Each view
(:class:`TagView`, :func:`detect_tag_view`) is the tag's 4 corners in the raw image with tf's
``T_base_camera`` (left chain + camera) and ``T_base_gripper`` (right chain, the URDF's) at the
image stamp (:func:`tag_visibility`: whether the camera would see the whole tag at a pose). The
model of every view i is

    T_camera_tag_i = inv(T_base_camera_i) @ Z @ T_base_gripper_i @ X

- ``Z = T_seen_urdf``: a rigid correction in base, the right arm's poses as the left camera sees
  them = Z @ the URDF's (it absorbs the right arm's mount error and the left chain's error at the
  view pose);
- ``X = T_gripper_tag``: the tag on the gripper (known only roughly: estimated with Z).

:func:`solve_arm_alignment` fits Z and X (12 parameters) to every corner's reprojection error
through the camera's K and plumb_bob D (scipy ``least_squares``, robust loss), from Z = I and X =
the configured nominal mount; optionally ``cv2.calibrateRobotWorldHandEye`` on per-view PnP poses
gives an independent answer whose difference is reported (:class:`CrossCheck`). Poor data are
refused (:class:`AlignmentRefused` with an :class:`AlignmentRefusal` reason): too few views, too
little rotation of the gripper, a high reprojection RMS, an implausibly large correction.

:func:`write_arm_alignment` / :func:`load_arm_alignment`: the file the main controller reads
(``arm_alignment_file``): it plans the right arm with FK' = Z @ FK and IK'(T) = IK(inv(Z) @ T).

Frames: ``base`` (REP-103), ``right_gripper`` (the URDF's tool frame: at the fingertips, z along
the fingers), the camera's optical frame ``left_hand_camera`` (x right, y down, z forward), the tag
frame (perception.pose: origin at the centre, x right and y up as printed, z out of the face).
``T_a_b`` maps points of b into a. Metres and radians inside; mm / deg / px where a name says so.
"""
from __future__ import annotations

import dataclasses
import datetime
import enum
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from dualgrasp.config import check_keys, dataclass_from_mapping, deep_merge, load_yaml, section, shipped_config
from dualgrasp.errors import ConfigError
from dualgrasp.perception.camera import CameraModel
from dualgrasp.perception.detection import check_image_matches_camera, find_markers
from dualgrasp.perception.hand_eye import CalibrationRefused, pose_error, rotation_spread_deg
from dualgrasp.perception.markers import APRILTAG_FAMILIES, DetectorConfig
from dualgrasp.perception.pose import estimate_marker_pose, marker_object_points
from dualgrasp.robot.spec import HAND_CAMERA, check_side, gripper_frame
from dualgrasp.transforms import invert_transform, make_transform
from dualgrasp.validation import check_finite_array, check_non_negative, check_positive, check_transform

__all__ = [
    "SETTINGS_FILE", "TagSpec", "ArmAlignmentSettings", "load_arm_alignment_settings", "TagView",
    "detect_tag_view", "detect_tag_view_undistorted", "undistort_maps",
    "tag_visibility", "AlignmentRefusal", "AlignmentRefused", "AlignmentResiduals",
    "AlignmentUncertainty", "CrossCheck", "ArmAlignment", "solve_arm_alignment", "correction_displacement_mm",
    "write_arm_alignment", "load_arm_alignment", "transform_from_xyz_rpy", "xyz_rpy_from_transform",
]

#: The shipped file holding every default of this module.
SETTINGS_FILE = "arm_alignment.yaml"
_FILE_SECTIONS = ("tag", "tag_in_gripper", "estimation", "gates", "views")   # "views": robot.view_poses
_ESTIMATION_KEYS = ("loss", "f_scale_px", "max_iterations", "border_margin_px", "undistorted_detection", "cross_check")
_GATE_KEYS = ("min_views", "min_rotation_spread_deg", "max_reprojection_rms_px", "max_correction_mm",
              "max_correction_deg")
_LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")
#: Rotation about one axis leaves X's translation along it and Z's translation inseparable: two axes
#: is the minimum that determines both (Tsai and Lenz's condition for hand-eye calibration).
_MIN_SPREAD_AXES = 2
_N_PARAMS = 12
#: Singular values of the fit's Jacobian below this x the largest count as this much (an undetermined
#: direction: its sd comes out ~1e9 times the others, not zero).
_SINGULAR_FLOOR = 1e-12


# ============================================================================ poses
def transform_from_xyz_rpy(xyz, rpy, name: str = "pose") -> np.ndarray:
    """(4, 4) from ``xyz`` [m] and URDF ``rpy`` [rad] (fixed axes x, y, z = scipy "xyz").

    Raises:
        ValueError: not 3 finite numbers each.
    """
    t = check_finite_array(xyz, f"{name}.xyz", shape=(3,))
    r = check_finite_array(rpy, f"{name}.rpy", shape=(3,))
    return make_transform(Rotation.from_euler("xyz", r).as_matrix(), t)


def xyz_rpy_from_transform(T) -> Tuple[np.ndarray, np.ndarray]:
    """(xyz [m], URDF rpy [rad]) of a (4, 4) transform."""
    T = check_transform(T, "T")
    return T[:3, 3].copy(), Rotation.from_matrix(T[:3, :3]).as_euler("xyz")


def _xyz_rpy_mapping(T) -> Dict[str, List[float]]:
    xyz, rpy = xyz_rpy_from_transform(T)
    return {"xyz": [float(v) for v in xyz], "rpy": [float(v) for v in rpy]}


def _pose_from_mapping(mapping, source: str, prefix: str) -> np.ndarray:
    data = check_keys(mapping, ("xyz", "rpy"), source, prefix=prefix)
    for key in ("xyz", "rpy"):
        if key not in data:
            raise ConfigError(f"missing key '{prefix}.{key}'", source=source, key=f"{prefix}.{key}")
    try:
        return transform_from_xyz_rpy(np.asarray(data["xyz"], float), np.asarray(data["rpy"], float), prefix)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{prefix}: {exc} (xyz [m] and rpy [rad]: 3 finite numbers each)", source=source,
                          key=prefix) from None


def _small_transform(p: np.ndarray) -> np.ndarray:
    """(4, 4) from 6 parameters: rotation vector [rad], translation [m]."""
    return make_transform(Rotation.from_rotvec(p[:3]).as_matrix(), p[3:6])


def correction_displacement_mm(T_seen_urdf, points) -> float:
    """Largest distance [mm] the correction moves one of ``points`` (N, 3) [m, base]:
    max |Z @ p - p| (the size of a correction where the gripper works)."""
    Z = check_transform(T_seen_urdf, "T_seen_urdf")
    P = np.asarray(points, float).reshape(-1, 3)
    moved = P @ Z[:3, :3].T + Z[:3, 3]
    return 1e3 * float(np.max(np.linalg.norm(moved - P, axis=1))) if len(P) else 0.0


# ============================================================================ settings
@dataclass(frozen=True)
class TagSpec:
    """The tag on the gripper (config/arm_alignment.yaml ``tag``): AprilTag ``family``, ``id``,
    ``size`` = edge of the black square [m]."""

    family: str
    id: int
    size: float

    def __post_init__(self):
        if self.family not in APRILTAG_FAMILIES:
            raise ValueError(f"family must be an AprilTag family ({', '.join(APRILTAG_FAMILIES)}), "
                             f"got {self.family!r}")
        if isinstance(self.id, bool) or not isinstance(self.id, (int, np.integer)) or self.id < 0:
            raise ValueError(f"id must be an integer >= 0, got {self.id!r}")
        object.__setattr__(self, "id", int(self.id))
        object.__setattr__(self, "size", check_positive(self.size, "size"))

    def object_points(self) -> np.ndarray:
        """(4, 3) corners in the tag frame [m], the detectors' order (perception.pose)."""
        return marker_object_points(self.size)

    def detector_config(self, overrides: Optional[Mapping] = None) -> DetectorConfig:
        """A libapriltag detector for this family; ``overrides``: other detector keys of markers.yaml."""
        given = dict(overrides or {})
        if {"backend", "tag_family"} & set(given):
            raise ConfigError("backend and tag_family follow from the tag's family", key="detector")
        return DetectorConfig.from_dict({**given, "backend": "apriltag", "tag_family": self.family})

    def to_dict(self) -> dict:
        return {"family": self.family, "id": self.id, "size": self.size}


@dataclass(frozen=True)
class ArmAlignmentSettings:
    """config/arm_alignment.yaml ``tag``, ``tag_in_gripper``, ``estimation`` and ``gates`` (see the
    file); ``T_gripper_tag_nominal`` (4, 4) is ``tag_in_gripper``."""

    tag: TagSpec
    T_gripper_tag_nominal: np.ndarray
    loss: str
    f_scale_px: float
    max_iterations: int
    border_margin_px: float
    undistorted_detection: bool
    cross_check: bool
    min_views: int
    min_rotation_spread_deg: float
    max_reprojection_rms_px: float
    max_correction_mm: float
    max_correction_deg: float

    def __post_init__(self):
        if not isinstance(self.tag, TagSpec):
            raise ValueError(f"tag must be a TagSpec, got {type(self.tag).__name__}")
        object.__setattr__(self, "T_gripper_tag_nominal",
                           check_transform(self.T_gripper_tag_nominal, "T_gripper_tag_nominal").copy())
        if self.loss not in _LOSSES:
            raise ValueError(f"loss must be one of {', '.join(_LOSSES)}, got {self.loss!r}")
        check_positive(self.f_scale_px, "f_scale_px")
        for name, low in (("max_iterations", 1), ("min_views", 3)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
        for name in ("cross_check", "undistorted_detection"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        check_non_negative(self.border_margin_px, "border_margin_px")
        check_non_negative(self.min_rotation_spread_deg, "min_rotation_spread_deg")
        for name in ("max_reprojection_rms_px", "max_correction_mm", "max_correction_deg"):
            check_positive(getattr(self, name), name)

    def with_gates_off(self) -> "ArmAlignmentSettings":
        """The same estimation without refusals beyond the minimum (3 views): for experiments that
        want the figures of poor data too."""
        return dataclasses.replace(self, min_views=3, min_rotation_spread_deg=0.0, max_reprojection_rms_px=1e9,
                                   max_correction_mm=1e9, max_correction_deg=1e9)


def load_arm_alignment_settings(path: Union[str, Path, None] = None,
                                mapping: Optional[Mapping] = None) -> ArmAlignmentSettings:
    """``tag``, ``tag_in_gripper``, ``estimation`` and ``gates`` of ``path`` (or ``mapping``) laid
    over the shipped config/arm_alignment.yaml (``views`` is accepted and left to
    robot.view_poses).

    Raises:
        ConfigError: an unknown key (dotted, with the file) or a bad value.
    """
    source = str(path) if path is not None else ("<mapping>" if mapping is not None else SETTINGS_FILE)
    given = load_yaml(path) if path is not None else dict(mapping or {})
    check_keys(given, _FILE_SECTIONS, source)
    for name in _FILE_SECTIONS:
        section(given, name, source)        # a section given as a scalar is refused with its name
    merged = deep_merge(shipped_config(SETTINGS_FILE), given)
    tag = dataclass_from_mapping(TagSpec, section(merged, "tag", source), source, prefix="tag")
    nominal = _pose_from_mapping(section(merged, "tag_in_gripper", source), source, "tag_in_gripper")
    est = check_keys(section(merged, "estimation", source), _ESTIMATION_KEYS, source, prefix="estimation")
    gates = check_keys(section(merged, "gates", source), _GATE_KEYS, source, prefix="gates")
    return dataclass_from_mapping(ArmAlignmentSettings, {**est, **gates}, source, tag=tag,
                                  T_gripper_tag_nominal=nominal)


# ============================================================================ views
@dataclass(frozen=True)
class TagView:
    """One view of the tag: ``corners_px`` (4, 2) raw image corners in the detectors' order (TL,
    TR, BR, BL as printed); ``T_base_camera`` (4, 4) the left hand camera's optical frame and
    ``T_base_gripper`` (4, 4) the right gripper, both as tf gave them at the image stamp;
    ``camera`` the image's calibration (K, D); ``name`` for reports."""

    corners_px: np.ndarray
    T_base_camera: np.ndarray
    T_base_gripper: np.ndarray
    camera: CameraModel
    name: str = ""

    def __post_init__(self):
        object.__setattr__(self, "corners_px", check_finite_array(self.corners_px, "corners_px", shape=(4, 2)).copy())
        object.__setattr__(self, "T_base_camera", check_transform(self.T_base_camera, "T_base_camera").copy())
        object.__setattr__(self, "T_base_gripper", check_transform(self.T_base_gripper, "T_base_gripper").copy())
        if not isinstance(self.camera, CameraModel):
            raise ValueError(f"camera must be a CameraModel, got {type(self.camera).__name__}")
        object.__setattr__(self, "name", str(self.name))


def detect_tag_view(image, camera: CameraModel, tag_id: int, detector, T_base_camera, T_base_gripper,
                    name: str = "", border_margin_px: float = 0.0) -> Optional[TagView]:
    """The tag ``tag_id`` in ``image`` (uint8 mono8/bgr8, raw, the size of ``camera``) as a
    :class:`TagView`, or None: not found, seen twice (a second print of the id in view: which one
    is on the gripper?), or a corner within ``border_margin_px`` [px] of the image's edge (a tag cut
    by the edge gets a corner off its true place).

    Args:
        detector: a markers.MarkerDetector of the tag's family (:meth:`TagSpec.detector_config`).
    Raises:
        ValueError: the image is not the camera's size.
    """
    image = check_image_matches_camera(image, camera)
    found = [d for d in find_markers(image, detector) if d.id == int(tag_id)]
    if len(found) != 1 or found[0].duplicate:
        return None
    c = found[0].corners
    m = float(check_non_negative(border_margin_px, "border_margin_px"))
    h, w = image.shape[:2]
    if not np.all((c[:, 0] >= m) & (c[:, 1] >= m) & (c[:, 0] <= w - 1 - m) & (c[:, 1] <= h - 1 - m)):
        return None
    return TagView(c, T_base_camera, T_base_gripper, camera, name)


def undistort_maps(camera: CameraModel):
    """cv2.initUndistortRectifyMap's (mx, my) of ``camera`` onto itself without distortion (same K)."""
    return cv2.initUndistortRectifyMap(camera.K, camera.D, None, camera.K, (camera.width, camera.height),
                                       cv2.CV_32FC1)


def detect_tag_view_undistorted(image, camera: CameraModel, tag_id: int, detector, T_base_camera, T_base_gripper,
                                name: str = "", border_margin_px: float = 0.0, maps=None) -> Optional[TagView]:
    """:func:`detect_tag_view` on ``image`` undistorted by
    ``camera`` (same K), the corners mapped back through its distortion (raw pixels, as the solver
    wants): the detectors fit straight edges, which a distorted image does not have (the hand camera
    calibration's ``undistorted_redetections`` does the same). ``maps``: cv2.initUndistortRectifyMap's
    (mx, my) for ``camera`` (computed when None)."""
    if maps is None:
        maps = undistort_maps(camera)
    flat = cv2.remap(image, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    pinhole = CameraModel(camera.K, np.zeros(5), camera.width, camera.height)
    view = detect_tag_view(flat, pinhole, tag_id, detector, T_base_camera, T_base_gripper, name)
    if view is None:
        return None
    c = camera.distort_pixels(view.corners_px)
    m = float(border_margin_px)
    if not np.all((c[:, 0] >= m) & (c[:, 1] >= m) & (c[:, 0] <= camera.width - 1 - m)
                  & (c[:, 1] <= camera.height - 1 - m)):
        return None
    return TagView(c, T_base_camera, T_base_gripper, camera, name)


#: The tag's outline with its quiet zone, in black-square sizes (a 1-cell white border of a tag36h11 is
#: 10/8 = 1.25: a little more for the detector's margin)
_QUIET_ZONE_SCALE = 1.5


def tag_visibility(camera: CameraModel, T_base_camera: np.ndarray, tag_size: float, margin_px: float,
                   min_depth_m: float = 0.05) -> Callable[[np.ndarray], bool]:
    """``T_base_tag -> bool``: the tag's outline (its quiet zone included) projects inside the image
    with ``margin_px`` to spare, at least ``min_depth_m`` in front of the camera, and its face turns
    towards the camera (a tag seen from behind, or edge-on past 70 deg, does not count)."""
    T_camera_base = invert_transform(T_base_camera)
    half = 0.5 * _QUIET_ZONE_SCALE * float(tag_size)
    outline = np.array([[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]])

    def visible(T_base_tag) -> bool:
        T = T_camera_base @ np.asarray(T_base_tag, float)
        points = outline @ T[:3, :3].T + T[:3, 3]
        if np.any(points[:, 2] < min_depth_m):
            return False
        facing = -float(T[:3, 2] @ (T[:3, 3] / np.linalg.norm(T[:3, 3])))   # cos(normal, towards the camera)
        if facing < np.cos(np.radians(70.0)):
            return False
        return bool(np.all(camera.in_image(camera.project(points), margin=margin_px)))

    return visible


# ============================================================================ refusals
class AlignmentRefusal(enum.Enum):
    """Why an arm alignment was refused."""

    TOO_FEW_VIEWS = "too_few_views"
    ROTATION_SPREAD = "rotation_spread"
    REPROJECTION = "reprojection"
    IMPLAUSIBLE_CORRECTION = "implausible_correction"


class AlignmentRefused(CalibrationRefused):
    """The data are too poor for an arm alignment; ``reason`` (:class:`AlignmentRefusal`) says
    which gate (a CalibrationRefused: a tool catching calibration refusals catches this too)."""

    def __init__(self, reason: AlignmentRefusal, message: str):
        super().__init__(reason, message)


def _check_views(n_views: int, spread_deg: np.ndarray, settings: ArmAlignmentSettings) -> None:
    s = settings
    if n_views < s.min_views:
        raise AlignmentRefused(AlignmentRefusal.TOO_FEW_VIEWS, f"only {n_views} views of the tag; at least "
                               f"{s.min_views} are needed: add presentation poses, or check that the tag is in "
                               "the image, detected and away from its edge")
    turned = [axis for axis, v in zip("xyz", spread_deg) if v >= s.min_rotation_spread_deg]
    if len(turned) < _MIN_SPREAD_AXES:
        spread = ", ".join(f"{axis} {v:.1f}" for axis, v in zip("xyz", spread_deg))
        raise AlignmentRefused(AlignmentRefusal.ROTATION_SPREAD, f"the gripper turns too little across the views "
                               f"(about its {spread} deg): at least {_MIN_SPREAD_AXES} of its axes need >= "
                               f"{s.min_rotation_spread_deg} deg, or the tag's mount cannot be told from the "
                               "correction; turn the gripper about its axis and tilt it between views")


def _check_fit(rms_px: float, displacement_mm: float, angle_deg: float, settings: ArmAlignmentSettings) -> None:
    s = settings
    if not rms_px <= s.max_reprojection_rms_px:
        raise AlignmentRefused(AlignmentRefusal.REPROJECTION, f"reprojection RMS {rms_px:.3f} px is above "
                               f"{s.max_reprojection_rms_px} px: tf's poses do not match the images (wrong stamp, "
                               "an arm still moving), the tag moved on the gripper, a wrong tag size or camera "
                               "calibration, or an arm error that is not rigid")
    if not (displacement_mm <= s.max_correction_mm and angle_deg <= s.max_correction_deg):
        raise AlignmentRefused(AlignmentRefusal.IMPLAUSIBLE_CORRECTION, f"the correction moves the gripper by up "
                               f"to {displacement_mm:.1f} mm and turns it by {angle_deg:.2f} deg (bounds "
                               f"{s.max_correction_mm} mm, {s.max_correction_deg} deg): an arm mount is not that "
                               "far off; check the camera calibration, the tag's id and size, and tf's frames")


# ============================================================================ result
@dataclass(frozen=True)
class AlignmentResiduals:
    """The fit's corner reprojection errors [px]: ``rms_px`` over all corners, ``max_px`` the
    largest corner error, ``per_view_rms_px`` one RMS per view (in the views' order)."""

    rms_px: float
    max_px: float
    per_view_rms_px: Tuple[float, ...]

    def to_dict(self) -> dict:
        return {"rms_px": float(self.rms_px), "max_px": float(self.max_px),
                "per_view_rms_px": [float(v) for v in self.per_view_rms_px]}


@dataclass(frozen=True)
class AlignmentUncertainty:
    """Standard deviations of the fit, sigma^2 (J^T J)^-1 with sigma^2 the residuals' variance
    (corner noise only: biases such as a wrong tag size are not in them).

    Attributes:
        correction_position_sd_mm: (3,) of the corrected gripper position at the views' mean
            gripper position, along base x, y, z [mm].
        correction_angle_sd_deg: (3,) of Z's small rotation about base x, y, z [deg].
        tag_position_sd_mm: (3,) of X's translation [mm] (in the tag frame).
        tag_angle_sd_deg: (3,) of X's small rotation about the tag's axes [deg].
    """

    correction_position_sd_mm: Tuple[float, float, float]
    correction_angle_sd_deg: Tuple[float, float, float]
    tag_position_sd_mm: Tuple[float, float, float]
    tag_angle_sd_deg: Tuple[float, float, float]

    def to_dict(self) -> dict:
        return {k: [float(v) for v in getattr(self, k)] for k in
                ("correction_position_sd_mm", "correction_angle_sd_deg", "tag_position_sd_mm", "tag_angle_sd_deg")}


@dataclass(frozen=True)
class CrossCheck:
    """``cv2.calibrateRobotWorldHandEye`` (``method``) on per-view PnP poses against the fit:
    ``correction_difference_mm`` (largest distance between the two corrections' images of the
    views' gripper positions), ``correction_difference_deg``, ``tag_difference_mm`` /
    ``tag_difference_deg`` (the two X), or ``error`` (why it gave no answer)."""

    method: str
    correction_difference_mm: float = float("nan")
    correction_difference_deg: float = float("nan")
    tag_difference_mm: float = float("nan")
    tag_difference_deg: float = float("nan")
    error: str = ""

    def to_dict(self) -> dict:
        return {"method": self.method, "correction_difference_mm": float(self.correction_difference_mm),
                "correction_difference_deg": float(self.correction_difference_deg),
                "tag_difference_mm": float(self.tag_difference_mm),
                "tag_difference_deg": float(self.tag_difference_deg), "error": self.error}


@dataclass(frozen=True)
class ArmAlignment:
    """The right arm as the left hand camera sees it.

    Attributes:
        side: the corrected arm ("right").
        T_seen_urdf: (4, 4) Z: the arm's poses as the camera sees them = Z @ the URDF's [m].
        T_gripper_tag: (4, 4) X: the tag in the gripper frame [m].
        tag: the tag.
        views: number of views fitted.
        rotation_spread_deg: (3,) the gripper's rotation spread about its x, y, z
            (hand_eye.rotation_spread_deg) [deg].
        residuals: the fit's reprojection errors.
        uncertainty: standard deviations (None when not computed, e.g. a file without them).
        camera_frame, gripper_frame: the frames of the views' poses.
        cross_check: calibrateRobotWorldHandEye's difference (None when not run).
        correction_mm: largest displacement Z gives the views' gripper positions [mm].
        created: ISO 8601 UTC time of the fit.
    """

    side: str
    T_seen_urdf: np.ndarray
    T_gripper_tag: np.ndarray
    tag: TagSpec
    views: int
    rotation_spread_deg: np.ndarray
    residuals: AlignmentResiduals
    camera_frame: str
    gripper_frame: str
    uncertainty: Optional[AlignmentUncertainty] = None
    cross_check: Optional[CrossCheck] = None
    correction_mm: float = float("nan")
    created: str = ""

    def __post_init__(self):
        check_side(self.side)
        object.__setattr__(self, "T_seen_urdf", check_transform(self.T_seen_urdf, "T_seen_urdf").copy())
        object.__setattr__(self, "T_gripper_tag", check_transform(self.T_gripper_tag, "T_gripper_tag").copy())
        object.__setattr__(self, "rotation_spread_deg",
                           check_finite_array(self.rotation_spread_deg, "rotation_spread_deg", shape=(3,)).copy())

    @property
    def correction_deg(self) -> float:
        """Rotation angle of Z [deg]."""
        return math.degrees(pose_error(np.eye(4), self.T_seen_urdf)[1])

    def corrections(self) -> Dict[str, np.ndarray]:
        """{side: Z} (the form the controller's model takes: FK' = Z @ FK)."""
        return {self.side: self.T_seen_urdf.copy()}

    def describe(self) -> str:
        """One line for the logs: the correction at the views, its rotation, the fit's residual."""
        u = self.uncertainty
        sd = "" if u is None else (f" (sd {float(np.linalg.norm(u.correction_position_sd_mm)):.2f} mm, "
                                   f"{float(np.linalg.norm(u.correction_angle_sd_deg)):.3f} deg)")
        return (f"{self.side} arm corrected by {self.correction_mm:.2f} mm at the views, {self.correction_deg:.3f} deg"
                f"{sd}; {self.views} views, reprojection RMS {self.residuals.rms_px:.3f} px")

    def summary(self) -> dict:
        """Plain (YAML/JSON-ready) figures: mm, deg, px."""
        z_xyz, z_rpy = xyz_rpy_from_transform(self.T_seen_urdf)
        x_xyz, x_rpy = xyz_rpy_from_transform(self.T_gripper_tag)
        return {
            "side": self.side, "views": int(self.views),
            "correction_xyz_mm": [round(1e3 * float(v), 4) for v in z_xyz],
            "correction_rpy_deg": [round(math.degrees(float(v)), 5) for v in z_rpy],
            "correction_angle_deg": round(self.correction_deg, 5),
            "correction_at_views_mm": round(float(self.correction_mm), 4),
            "tag_in_gripper_xyz_mm": [round(1e3 * float(v), 4) for v in x_xyz],
            "tag_in_gripper_rpy_deg": [round(math.degrees(float(v)), 5) for v in x_rpy],
            "rotation_spread_deg": [round(float(v), 2) for v in self.rotation_spread_deg],
            "residuals": self.residuals.to_dict(),
            "uncertainty": None if self.uncertainty is None else self.uncertainty.to_dict(),
            "cross_check": None if self.cross_check is None else self.cross_check.to_dict(),
            "tag": self.tag.to_dict(),
        }


# ============================================================================ solver
class _Problem:
    """The views' reprojection residuals as a function of the 12 parameters (Z's rotation vector
    and translation about the identity, then X's about the guess: X = X0 @ delta)."""

    def __init__(self, views: Sequence[TagView], tag_points: np.ndarray, X0: np.ndarray):
        self.views = list(views)
        self.points = tag_points
        self.X0 = X0
        self.C_inv = [invert_transform(v.T_base_camera) for v in self.views]
        self.observed = np.concatenate([v.corners_px.ravel() for v in self.views])

    def unpack(self, p: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        return _small_transform(p[:6]), self.X0 @ _small_transform(p[6:12])

    def predicted(self, Z: np.ndarray, X: np.ndarray) -> np.ndarray:
        out = []
        for v, C_inv in zip(self.views, self.C_inv):
            T = C_inv @ Z @ v.T_base_gripper @ X
            pts = self.points @ T[:3, :3].T + T[:3, 3]
            uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), v.camera.K, v.camera.D)
            out.append(uv.ravel())
        return np.concatenate(out)

    def residuals(self, p: np.ndarray) -> np.ndarray:
        return self.predicted(*self.unpack(p)) - self.observed


def _residual_figures(r: np.ndarray, n_views: int) -> AlignmentResiduals:
    per_corner = np.linalg.norm(r.reshape(-1, 2), axis=1)
    per_view = np.sqrt(np.mean(per_corner.reshape(n_views, 4) ** 2, axis=1))
    return AlignmentResiduals(float(np.sqrt(np.mean(per_corner ** 2))), float(per_corner.max()),
                              tuple(float(v) for v in per_view))


def _uncertainty(jac: np.ndarray, r: np.ndarray, centre: np.ndarray) -> AlignmentUncertainty:
    """sigma^2 (J^T J)^-1 of the parameters, the correction's position propagated to ``centre``."""
    m, n = jac.shape
    sigma2 = float(r @ r) / max(1, m - n)
    # (J^T J)^-1 by the SVD of J; a direction the views do not determine (singular value ~0) keeps a
    # huge variance instead of being dropped (a pseudo-inverse would report it as known exactly)
    _, s, Vt = np.linalg.svd(jac, full_matrices=False)
    s = np.maximum(s, _SINGULAR_FLOOR * s[0])
    cov = (Vt.T / s ** 2) @ Vt * sigma2
    # a point p moved by Z = (I + [w]x, t): p' = p + w x p + t = p - [p]x w + t
    px = np.array([[0.0, -centre[2], centre[1]], [centre[2], 0.0, -centre[0]], [-centre[1], centre[0], 0.0]])
    J_p = np.hstack([-px, np.eye(3)])
    cov_p = J_p @ cov[:6, :6] @ J_p.T
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return AlignmentUncertainty(tuple(1e3 * np.sqrt(np.clip(np.diag(cov_p), 0.0, None))),
                                tuple(np.degrees(sd[0:3])), tuple(1e3 * sd[9:12]), tuple(np.degrees(sd[6:9])))


def _pnp_pose(view: TagView, tag_size: float, predicted: np.ndarray) -> np.ndarray:
    """T_camera_tag of one view by PnP, the IPPE solution nearer ``predicted`` (4, 4)."""
    pose = estimate_marker_pose(view.corners_px, tag_size, view.camera)
    T = pose.transform
    if pose.R_alt is not None:
        alt = make_transform(pose.R_alt, pose.t_alt)
        if pose_error(predicted, alt)[1] < pose_error(predicted, T)[1]:
            T = alt
    return T


def _cross_check(problem: _Problem, tag_size: float, Z0: np.ndarray, X0: np.ndarray, Z: np.ndarray,
                 X: np.ndarray, points: np.ndarray) -> CrossCheck:
    """cv2.calibrateRobotWorldHandEye (SHAH) with OpenCV's "camera" = the tag, its "world" = the
    first view's camera: cTw = inv(A_i), A_i = inv(C_0) @ C_i @ T_camera_tag_i = inv(C_0) @ Z @ G_i @ X,
    gTb = inv(G_i); then wTb = inv(C_0) @ Z and cTg = inv(X)."""
    method = "SHAH"
    try:
        views = problem.views
        C0 = views[0].T_base_camera
        A_inv, G_inv = [], []
        for v, C_inv in zip(views, problem.C_inv):
            predicted = C_inv @ Z0 @ v.T_base_gripper @ X0
            A = invert_transform(C0) @ v.T_base_camera @ _pnp_pose(v, tag_size, predicted)
            A_inv.append(invert_transform(A))
            G_inv.append(invert_transform(v.T_base_gripper))
        R_wb, t_wb, R_cg, t_cg = cv2.calibrateRobotWorldHandEye(
            [T[:3, :3] for T in A_inv], [T[:3, 3].reshape(3, 1) for T in A_inv],
            [T[:3, :3] for T in G_inv], [T[:3, 3].reshape(3, 1) for T in G_inv],
            method=cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH)
        R_wb, R_cg = np.asarray(R_wb, float), np.asarray(R_cg, float)
        if not (np.all(np.isfinite(R_wb)) and np.all(np.isfinite(R_cg))):
            raise ValueError("no finite answer")
        T_wb = make_transform(Rotation.from_matrix(R_wb).as_matrix(), np.asarray(t_wb, float).reshape(3))
        T_cg = make_transform(Rotation.from_matrix(R_cg).as_matrix(), np.asarray(t_cg, float).reshape(3))
    except (cv2.error, ValueError) as exc:
        return CrossCheck(method, error=str(exc).strip().splitlines()[-1] if str(exc).strip() else repr(exc))
    Z_cv, X_cv = C0 @ T_wb, invert_transform(T_cg)
    moved = points @ Z[:3, :3].T + Z[:3, 3]
    moved_cv = points @ Z_cv[:3, :3].T + Z_cv[:3, 3]
    dx, ax = pose_error(X, X_cv)
    return CrossCheck(method, 1e3 * float(np.max(np.linalg.norm(moved - moved_cv, axis=1))),
                      math.degrees(pose_error(Z, Z_cv)[1]), 1e3 * dx, math.degrees(ax))


def solve_arm_alignment(views: Sequence[TagView], tag_size: float, T_gripper_tag_guess,
                        settings: ArmAlignmentSettings, tag: Optional[TagSpec] = None,
                        side: str = "right") -> ArmAlignment:
    """Z (T_seen_urdf) and X (T_gripper_tag) from the views (see the module docstring).

    Args:
        views: the tag's views (at least ``settings.min_views``).
        tag_size: edge of the tag's black square [m].
        T_gripper_tag_guess: (4, 4) the initial X (config: ``tag_in_gripper``).
        settings: estimation and gates; tag: the tag reported (default: ``settings.tag`` with
            ``tag_size``); side: the arm the gripper is on.
    Raises:
        AlignmentRefused: a gate failed (the reason says which, the message what to do).
        ValueError: a bad argument.
    """
    check_side(side)
    views = list(views)
    if not all(isinstance(v, TagView) for v in views):
        raise ValueError("views must be TagView objects")
    size = check_positive(tag_size, "tag_size")
    X0 = check_transform(T_gripper_tag_guess, "T_gripper_tag_guess")
    tag = tag if tag is not None else dataclasses.replace(settings.tag, size=size)
    spread = rotation_spread_deg([v.T_base_gripper for v in views]) if len(views) >= 2 else np.zeros(3)
    _check_views(len(views), spread, settings)
    problem = _Problem(views, marker_object_points(size), X0)
    sol = least_squares(problem.residuals, np.zeros(_N_PARAMS), loss=settings.loss, f_scale=settings.f_scale_px,
                        x_scale="jac", max_nfev=settings.max_iterations, method="trf")
    Z, X = problem.unpack(sol.x)
    r = problem.residuals(sol.x)
    residuals = _residual_figures(r, len(views))
    gripper_points = np.array([v.T_base_gripper[:3, 3] for v in views])
    displacement = correction_displacement_mm(Z, gripper_points)
    angle = math.degrees(pose_error(np.eye(4), Z)[1])
    _check_fit(residuals.rms_px, displacement, angle, settings)
    # the Jacobian of the raw residuals (not least_squares' loss-weighted one) for the covariance
    jac = _numeric_jacobian(problem.residuals, sol.x, r)
    uncertainty = _uncertainty(jac, r, gripper_points.mean(axis=0))
    cross = _cross_check(problem, size, np.eye(4), X0, Z, X, gripper_points) if settings.cross_check else None
    return ArmAlignment(side=side, T_seen_urdf=Z, T_gripper_tag=X, tag=tag, views=len(views),
                        rotation_spread_deg=spread, residuals=residuals, uncertainty=uncertainty,
                        camera_frame=HAND_CAMERA, gripper_frame=gripper_frame(side), cross_check=cross,
                        correction_mm=displacement,
                        created=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))


def _numeric_jacobian(fun, p: np.ndarray, f0: np.ndarray, step: float = 1e-7) -> np.ndarray:
    """Forward-difference Jacobian of ``fun`` at ``p`` (radians and metres: one step fits both)."""
    J = np.empty((f0.size, p.size))
    for k in range(p.size):
        dp = p.copy()
        dp[k] += step
        J[:, k] = (fun(dp) - f0) / step
    return J


# ============================================================================ files
_FILE_KEY = "arm_alignment"
_FILE_REQUIRED = ("side", "correction", "tag_in_gripper", "tag", "camera_frame", "gripper_frame", "views",
                  "rotation_spread_deg", "residuals")
_FILE_OPTIONAL = ("uncertainty", "cross_check", "correction_at_views_mm", "created", "source")
_HEADER = """\
# Arm alignment written by dualgrasp calibrate_arm_alignment (dualgrasp.perception.arm_alignment).
# correction = Z = T_seen_urdf: the {side} arm's poses as the left hand camera sees them = Z @ the URDF's
# (a rigid transform in base; xyz [m], rpy [rad], URDF fixed axes = scipy "xyz"). tag_in_gripper = X,
# the tag plate in {gripper}. Use: grasp.yaml arm_alignment_file: <this file>; the main controller then
# plans the {side} arm with FK' = Z @ FK and IK'(T) = IK(inv(Z) @ T). Valid while neither arm's mount,
# the camera's calibration nor the left arm's view pose change; calibrate again after any of them.
"""


def write_arm_alignment(path: Union[str, Path], alignment: ArmAlignment, source: str = "") -> Path:
    """Write ``alignment`` as the arm alignment YAML (the layout :func:`load_arm_alignment` reads),
    atomically (a temporary file in the same folder, then ``os.replace``): a reader never sees a
    half-written file. ``source``: provenance (e.g. the bag or the command) stored with it."""
    import yaml

    a = alignment
    data = {"side": a.side, "correction": _xyz_rpy_mapping(a.T_seen_urdf),
            "tag_in_gripper": _xyz_rpy_mapping(a.T_gripper_tag), "tag": a.tag.to_dict(),
            "camera_frame": a.camera_frame, "gripper_frame": a.gripper_frame, "views": int(a.views),
            "rotation_spread_deg": [float(v) for v in a.rotation_spread_deg], "residuals": a.residuals.to_dict()}
    if a.uncertainty is not None:
        data["uncertainty"] = a.uncertainty.to_dict()
    if a.cross_check is not None:
        data["cross_check"] = a.cross_check.to_dict()
    if math.isfinite(a.correction_mm):
        data["correction_at_views_mm"] = float(a.correction_mm)
    data["created"] = a.created
    if source:
        data["source"] = str(source)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = _HEADER.format(side=a.side, gripper=a.gripper_frame)
    text = header + yaml.safe_dump({_FILE_KEY: data}, sort_keys=False)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _floats(data: Mapping, key: str, n: Optional[int], source: str, prefix: str) -> np.ndarray:
    dotted = f"{prefix}.{key}"
    try:
        v = np.asarray(data[key], float).reshape(-1)
    except KeyError:
        raise ConfigError(f"missing key '{dotted}'", source=source, key=dotted) from None
    except (TypeError, ValueError):
        raise ConfigError(f"'{dotted}' must be numbers, got {data[key]!r}", source=source, key=dotted) from None
    if (n is not None and v.size != n) or not np.all(np.isfinite(v)):
        raise ConfigError(f"'{dotted}' must be {n if n is not None else 'a list of'} finite numbers, got "
                          f"{data[key]!r}", source=source, key=dotted)
    return v


def _float(data: Mapping, key: str, source: str, prefix: str) -> float:
    return float(_floats(data, key, 1, source, prefix)[0])


def _checked_pose(mapping, source: str, prefix: str) -> np.ndarray:
    data = check_keys(mapping, ("xyz", "rpy"), source, prefix=prefix)
    xyz = _floats(data, "xyz", 3, source, prefix)
    rpy = _floats(data, "rpy", 3, source, prefix)
    return transform_from_xyz_rpy(xyz, rpy, prefix)


def load_arm_alignment(path: Union[str, Path]) -> ArmAlignment:
    """An arm alignment file (:func:`write_arm_alignment`'s layout).

    Raises:
        ConfigError: unreadable, an unknown or missing key, a non-finite number, a side that is
            not an arm, a bad tag (each naming the file and the dotted key).
    """
    source = str(path)
    top = check_keys(load_yaml(path), (_FILE_KEY,), source)
    if _FILE_KEY not in top:
        raise ConfigError(f"missing key '{_FILE_KEY}'", source=source, key=_FILE_KEY)
    p = _FILE_KEY
    data = check_keys(top[_FILE_KEY], _FILE_REQUIRED + _FILE_OPTIONAL, source, prefix=p)
    for key in _FILE_REQUIRED:
        if key not in data:
            raise ConfigError(f"missing key '{p}.{key}'", source=source, key=f"{p}.{key}")
    try:
        side = check_side(data["side"])
    except ValueError as exc:
        raise ConfigError(f"{p}.side: {exc}", source=source, key=f"{p}.side") from None
    Z = _checked_pose(data["correction"], source, f"{p}.correction")
    X = _checked_pose(data["tag_in_gripper"], source, f"{p}.tag_in_gripper")
    tag = dataclass_from_mapping(TagSpec, check_keys(data["tag"], ("family", "id", "size"), source, f"{p}.tag"),
                                 source, prefix=f"{p}.tag")
    res = check_keys(data["residuals"], ("rms_px", "max_px", "per_view_rms_px"), source, f"{p}.residuals")
    residuals = AlignmentResiduals(_float(res, "rms_px", source, f"{p}.residuals"),
                                   _float(res, "max_px", source, f"{p}.residuals"),
                                   tuple(_floats(res, "per_view_rms_px", None, source, f"{p}.residuals")))
    uncertainty = None
    if data.get("uncertainty") is not None:
        keys = ("correction_position_sd_mm", "correction_angle_sd_deg", "tag_position_sd_mm", "tag_angle_sd_deg")
        u = check_keys(data["uncertainty"], keys, source, f"{p}.uncertainty")
        uncertainty = AlignmentUncertainty(*(tuple(_floats(u, k, 3, source, f"{p}.uncertainty")) for k in keys))
    cross = None
    if data.get("cross_check") is not None:
        cross = _cross_check_from(data["cross_check"], source, f"{p}.cross_check")
    views = data["views"]
    if isinstance(views, bool) or not isinstance(views, int) or views < 1:
        raise ConfigError(f"'{p}.views' must be a positive integer, got {views!r}", source=source, key=f"{p}.views")
    frames = {}
    for key in ("camera_frame", "gripper_frame"):
        if not isinstance(data[key], str) or not data[key].strip("/"):
            raise ConfigError(f"'{p}.{key}' must be a frame name, got {data[key]!r}", source=source,
                              key=f"{p}.{key}")
        frames[key] = data[key].strip("/")
    correction_mm = _float(data, "correction_at_views_mm", source, p) if "correction_at_views_mm" in data \
        else float("nan")
    return ArmAlignment(side=side, T_seen_urdf=Z, T_gripper_tag=X, tag=tag, views=views,
                        rotation_spread_deg=_floats(data, "rotation_spread_deg", 3, source, p), residuals=residuals,
                        uncertainty=uncertainty, cross_check=cross, correction_mm=correction_mm,
                        created=str(data.get("created") or ""), **frames)


def _cross_check_from(mapping, source: str, prefix: str) -> CrossCheck:
    keys = [f.name for f in dataclasses.fields(CrossCheck)]
    data = check_keys(mapping, keys, source, prefix)
    values = {"method": str(data.get("method", "")), "error": str(data.get("error") or "")}
    for key in keys[1:-1]:
        if key in data:
            # a failed cross-check stores NaN differences: allowed here (not a pose)
            try:
                values[key] = float(data[key])
            except (TypeError, ValueError):
                raise ConfigError(f"'{prefix}.{key}' must be a number, got {data[key]!r}", source=source,
                                  key=f"{prefix}.{key}") from None
    return CrossCheck(**values)
