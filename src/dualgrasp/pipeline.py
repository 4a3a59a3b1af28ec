"""The perception pipeline of paper sections 3.1-3.3, shared by the nodes and ``localize_bag``.

Pure (no rospy): the caller detects markers (or converts a dualgrasp/MarkerDetectionArray), looks
up ``T_base_cam`` with tf2 at the image stamp and feeds :class:`Localizer` frame by frame.

Stages, each in its own library module::

    image --detect_markers--> [MarkerObservation]         markers.py + pose.py (PnP per marker)
    frames --Localizer, acquiring--> depth per marker      depth.py: Eq. 3 judger, Eq. 1 mean, Eq. 2
    frame + T_base_cam --Localizer, ready--> base points   geometry.py: Eq. 4-7, yaw Eq. 8-10
    base points --pairing--> ObjectTarget                  targets.py: pairing, left/right, Eq. 11

Modes (``PipelineConfig.mode``), kept side by side so they can be compared:

- ``paper``: the paper exactly. Eq. 1's value is the PnP Z of the *raw* corners with K and no
  distortion; arithmetic mean; cubic Eq. 2; Eq. 4-6 back-project the raw centre pixel; Eq. 7 by
  tf2; yaw by Eq. 8-10 (pixel rule on the top edge, +-90 deg about the camera's x axis, which
  assumes a camera looking straight down); left/right by the pixel rule (the right arm's point
  has the smaller u).
- ``improved``: corners undistorted before PnP and back-projection; robust mean (sigma-clipped)
  in Eq. 1; Eq. 2 of the order chosen by cross-validation (whatever the model file holds); the
  per-marker depths are fused into one table plane z = h in ``base`` (the markers lie on it),
  and every marker centre is its undistorted ray intersected with that plane, which also stays
  right when the arm moves after acquisition; full-circle yaw from the corner rays on that plane;
  left/right by base y (left arm gets the larger y).
- ``raw``: the baseline of the accuracy benchmark: PnP translation as it is (no Eq. 2), yaw from
  the PnP rotation.

Frames and units: camera optical frame (x right, y down, z forward), ``base`` (x forward, y left,
z up), metres, radians, pixels (u right, v down); stamps in seconds.
"""
from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from dataclasses import dataclass, field, replace
from typing import Deque, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from dualgrasp.camera import CameraModel
from dualgrasp.depth import DepthModel, SampleMeanAccumulator
from dualgrasp import geometry
from dualgrasp import targets as targets_mod
from dualgrasp.transforms import invert_transform, transform_points
from dualgrasp.validation import check_positive, check_transform

__all__ = [
    "MODES",
    "CONFIG_DIR",
    "MarkerObservation",
    "Frame",
    "DetectionReport",
    "detect_markers",
    "PipelineConfig",
    "MarkerDepth",
    "DepthEstimate",
    "MarkerEstimate",
    "GraspEnd",
    "ObjectTarget",
    "LocalizationResult",
    "FrameOutcome",
    "Localizer",
    "depth_model_for_mode",
    "load_depth_model_for_mode",
    "MarkerSetup",
    "marker_setup_from_dict",
    "load_yaml",
    "annotate_image",
    "SequenceSummary",
    "localize_sequence",
    "summary_json",
    "CALIBRATED_MODES",
    "CalibrationCollector",
    "fit_calibration",
    "RayCorrection",
    "fit_ray_correction",
    "ray_correction_for_mode",
    "TrackingDetector",
    "saturated_fraction",
    "OVEREXPOSED_FRACTION",
]

MODES = ("paper", "improved", "raw")

#: The package's config/ directory (source tree and devel space alike).
CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


# ---------------------------------------------------------------------------- observations
@dataclass
class MarkerObservation:
    """One marker in one image with its PnP pose (what dualgrasp/MarkerDetection carries).

    Attributes:
        id, family: marker id and family/dictionary name.
        size: printed black-square edge used for PnP [m].
        corners: (4, 2) raw pixels TL, TR, BR, BL as printed [px].
        corners_undistorted: (4, 2) the same in the ideal pinhole image [px].
        center, center_undistorted: (2,) intersection of the diagonals, raw / ideal [px].
        R: (3, 3) marker -> camera rotation; t: (3,) marker centre in the camera frame [m].
        covariance: (6, 6) over (x, y, z, rot_x, rot_y, rot_z) [m^2, rad^2].
        reprojection_error, reprojection_error_alt: RMS [px] of the chosen / other IPPE solution.
        ambiguous: the two IPPE solutions fit about equally well.
        decision_margin, hamming: decoder quality.
    """

    id: int
    family: str
    size: float
    corners: np.ndarray
    corners_undistorted: np.ndarray
    center: np.ndarray
    center_undistorted: np.ndarray
    R: np.ndarray
    t: np.ndarray
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))
    reprojection_error: float = 0.0
    reprojection_error_alt: float = 0.0
    ambiguous: bool = False
    decision_margin: float = 0.0
    hamming: int = 0

    @property
    def quaternion_xyzw(self) -> np.ndarray:
        from scipy.spatial.transform import Rotation

        return Rotation.from_matrix(self.R).as_quat()

    @classmethod
    def from_pose(cls, detection, pose, size: float) -> "MarkerObservation":
        """From a markers.Detection and its pose.MarkerPose."""
        corners = np.asarray(detection.corners, float)
        return cls(
            id=int(detection.id), family=str(detection.family), size=float(size), corners=corners,
            corners_undistorted=np.asarray(pose.corners_undistorted, float),
            center=np.asarray(detection.center, float),
            center_undistorted=np.asarray(pose.center_undistorted, float),
            R=np.asarray(pose.R, float), t=np.asarray(pose.t, float),
            covariance=np.asarray(pose.covariance, float),
            reprojection_error=float(pose.reprojection_error),
            reprojection_error_alt=float(pose.reprojection_error_alt),
            ambiguous=bool(pose.ambiguous), decision_margin=float(detection.decision_margin),
            hamming=int(detection.hamming),
        )


@dataclass
class Frame:
    """The markers seen in one image: ``stamp`` [s], camera ``frame_id`` (no leading slash),
    the ``camera`` model the detector used, and its observations."""

    stamp: float
    frame_id: str
    camera: CameraModel
    markers: List[MarkerObservation]


@dataclass
class DetectionReport:
    """Output of :func:`detect_markers`: the observations, why others were dropped, and warnings
    about kept ones (over-exposure)."""

    observations: List[MarkerObservation]
    dropped: List[str]
    warnings: List[str] = field(default_factory=list)


def detect_markers(image, camera: CameraModel, detector, sizes, undistort: bool = True) -> DetectionReport:
    """Detect markers in one image and estimate each one's pose in the camera optical frame.

    Args:
        image: (H, W) mono8 or (H, W, 3) bgr8 uint8 array.
        camera: intrinsics of this image (from camera_info).
        detector: a markers.MarkerDetector.
        sizes: markers.MarkerSizes (ids without a size are dropped with a reason).
        undistort: undistort the corners before PnP (the published pose; paper mode re-does
            its PnP on raw corners in the localizer).
    Raises:
        ValueError: the image is not a uint8 mono8/bgr8 array or is empty.
    """
    from dualgrasp.markers import resolve_duplicates
    from dualgrasp.pose import estimate_marker_pose

    try:
        detections = detector.detect(image)
    except RuntimeError as exc:
        # python3-apriltag raises this when it found no tag and errno happens to hold a stale
        # EAGAIN (from rospy's sockets in the same thread): it means "no detections".
        if "Unable to create" not in str(exc):
            raise
        detections = []
    kept, dropped_dups = resolve_duplicates(detections)
    sized, dropped_sizes = sizes.split(kept)
    dropped = [reason for _, reason in dropped_dups] + [reason for _, reason in dropped_sizes]
    observations, warnings = [], []
    for det, size in sized:
        try:
            pose = estimate_marker_pose(det.corners, size, camera, undistort=undistort)
        except ValueError as exc:
            dropped.append(f"id {det.id}: no pose: {exc}")
            continue
        observations.append(MarkerObservation.from_pose(det, pose, size))
        saturated = saturated_fraction(image, det.corners)
        if saturated > OVEREXPOSED_FRACTION:
            # Clipped whites shrink the black square by a fraction of a pixel: PnP then reads the
            # marker too far (+7 mm at 0.46 m in the simulator's "lighting" preset).
            warnings.append(f"id {det.id}: over-exposed ({100 * saturated:.0f} % of its pixels saturated): "
                            "depth biased; lower the camera exposure/gain or calibrate Eq. 2 under this light")
    return DetectionReport(observations, dropped, warnings)


#: Fraction of saturated pixels around a marker above which detect_markers reports it.
OVEREXPOSED_FRACTION = 0.02


def saturated_fraction(image, corners, level: int = 254) -> float:
    """Fraction of pixels >= ``level`` (any channel) in the bounding box of ``corners`` (4, 2) [px]."""
    img = np.asarray(image)
    c = np.asarray(corners, float)
    x0, y0 = np.maximum(np.floor(c.min(axis=0)).astype(int), 0)
    x1, y1 = np.ceil(c.max(axis=0)).astype(int) + 1
    patch = img[y0:y1, x0:x1]
    if patch.size == 0:
        return 0.0
    if patch.ndim == 3:
        patch = patch.max(axis=2)
    return float(np.count_nonzero(patch >= level)) / patch.size


# ---------------------------------------------------------------------------- configuration
def load_yaml(path) -> dict:
    """A YAML mapping from ``path`` (empty file: {}).

    Raises:
        ValueError: unreadable, invalid YAML, or not a mapping.
    """
    import yaml

    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return dict(data)


@dataclass
class MarkerSetup:
    """What config/markers.yaml defines: the detector, the printed sizes, the objects."""

    detector_config: object
    sizes: object
    objects: List


def marker_setup_from_dict(data: Optional[Mapping]) -> MarkerSetup:
    """:class:`MarkerSetup` from a markers.yaml mapping (apriltag_ros keys + ``objects:``).

    Raises:
        ValueError: bad detector parameters, sizes or object definitions.
    """
    from dualgrasp.markers import DetectorConfig, MarkerSizes

    data = dict(data or {})
    return MarkerSetup(DetectorConfig.from_dict(data), MarkerSizes.from_dict(data),
                       targets_mod.objects_from_config(data.get("objects")))


@dataclass
class PipelineConfig:
    """Localizer parameters (config/perception.yaml; node ``~params`` of the same names).

    Attributes:
        mode: ``paper`` | ``improved`` | ``raw`` (see the module docstring).
        n_frames: Eq. 1 threshold n: valid frames per depth sample (paper: 20).
        robust_method: Eq. 1 estimator ``mean`` | ``median`` | ``sigma_clip``; None: ``mean`` in
            paper mode, ``sigma_clip`` otherwise.
        required_ids: Eq. 3's marker set: a frame counts only when all are seen. Empty: the ids
            of the configured objects, or else the markers of the first frame with at least
            ``min_markers`` markers, grown (and the sample restarted) when a later frame of the
            acquisition shows more.
        min_markers: see required_ids.
        position_window: per-marker positions are averaged over up to this many recent frames
            (reset when the camera moves); 1 = the current frame only.
        motion_reset_m, motion_reset_rad: camera motion between frames that resets the averages.
        plane_tolerance: improved mode: a marker whose own plane height differs from the fused
            table plane by more than this [m] keeps its own height (e.g. a taller object).
        width_tolerance: allowed |distance - configured width| of an object's grasp points [m].
        assign_by: ``base_y`` | ``pixel``; None: ``pixel`` in paper mode, ``base_y`` otherwise.
        max_reprojection_error: markers with a larger PnP RMS reprojection error are ignored [px].
        objects: explicit object definitions (markers.yaml ``objects:`` entries or
            targets.ObjectDefinition), or empty for the paper's ascending-id pairing.
        object_width: with ascending-id pairing, the expected grasp-point distance [m]: pairs
            that do not match it are refused and an interference marker is left out (None: the
            paper's rule exactly).
    """

    mode: str = "improved"
    n_frames: int = 20
    robust_method: Optional[str] = None
    required_ids: Tuple[int, ...] = ()
    min_markers: int = 2
    position_window: int = 20
    motion_reset_m: float = 0.002
    motion_reset_rad: float = 0.005
    plane_tolerance: float = 0.01
    width_tolerance: float = 0.02
    assign_by: Optional[str] = None
    max_reprojection_error: float = 3.0
    objects: Tuple = ()
    object_width: Optional[float] = None
    clip_sigma: float = 3.0
    plane_method: str = "median"
    yaw_method: str = "plane_corners"

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if isinstance(self.n_frames, bool) or int(self.n_frames) != self.n_frames or self.n_frames < 1:
            raise ValueError(f"n_frames must be a positive integer, got {self.n_frames!r}")
        self.n_frames = int(self.n_frames)
        if self.robust_method is None:
            self.robust_method = "mean" if self.mode == "paper" else "sigma_clip"
        if self.assign_by is None:
            self.assign_by = "pixel" if self.mode == "paper" else "base_y"
        if self.assign_by not in ("base_y", "pixel"):
            raise ValueError(f"assign_by must be 'base_y' or 'pixel', got {self.assign_by!r}")
        self.required_ids = tuple(sorted({int(i) for i in (self.required_ids or ())}))
        if int(self.min_markers) < 1:
            raise ValueError(f"min_markers must be >= 1, got {self.min_markers}")
        if int(self.position_window) < 1:
            raise ValueError(f"position_window must be >= 1, got {self.position_window}")
        self.position_window = int(self.position_window)
        for name in ("motion_reset_m", "motion_reset_rad", "plane_tolerance", "width_tolerance",
                     "max_reprojection_error"):
            setattr(self, name, check_positive(getattr(self, name), name))
        self.objects = tuple(self.objects or ())
        if self.object_width is not None:
            self.object_width = check_positive(self.object_width, "object_width")
        self.clip_sigma = check_positive(self.clip_sigma, "clip_sigma")
        if self.plane_method not in ("mean", "median", "sigma_clip"):
            raise ValueError(f"plane_method must be mean, median or sigma_clip, got {self.plane_method!r}")
        if self.yaw_method not in ("plane_corners", "pnp_axis"):
            raise ValueError(f"yaw_method must be plane_corners or pnp_axis, got {self.yaw_method!r}")

    @classmethod
    def from_dict(cls, params: Optional[Mapping], **overrides) -> "PipelineConfig":
        """From a parameter mapping (unknown keys ignored), then ``overrides`` (non-None only)."""
        import dataclasses

        params = dict(params or {})
        params.update({k: v for k, v in overrides.items() if v is not None})
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in params.items() if k in names})

    @classmethod
    def from_perception_config(cls, data: Optional[Mapping], objects=(), **overrides) -> "PipelineConfig":
        """From config/perception.yaml's nested layout (``mode``, ``depth:``, ``geometry:``,
        ``targets:``), the object definitions of markers.yaml, then ``overrides`` (non-None).

        The paper's Eq. 1 is the arithmetic mean: in paper mode ``depth.robust_method`` is
        ignored (it is the improved mode's estimator) unless given as an override.
        """
        data = dict(data or {})
        depth = dict(data.get("depth") or {})
        geo = dict(data.get("geometry") or {})
        tgt = dict(data.get("targets") or {})
        mode = overrides.get("mode") or data.get("mode", "improved")
        width = tgt.get("default_width")
        flat = {
            "mode": mode,
            "n_frames": depth.get("n_frames", 20),
            "robust_method": "mean" if mode == "paper" else depth.get("robust_method"),
            "clip_sigma": depth.get("clip_sigma", 3.0),
            "plane_method": geo.get("plane_method", "median"),
            "yaw_method": geo.get("yaw_method", "plane_corners"),
            "assign_by": tgt.get("assign_by"),
            "width_tolerance": tgt.get("width_tolerance", 0.02),
            "object_width": float(width) if width else None,
            "objects": tuple(objects or ()),
        }
        for key in ("required_ids", "min_markers", "position_window", "motion_reset_m", "motion_reset_rad",
                    "plane_tolerance", "max_reprojection_error"):
            if key in data:
                flat[key] = data[key]
        return cls.from_dict(flat, **overrides)


def depth_model_for_mode(data: Mapping, mode: str) -> DepthModel:
    """The Eq. 2 model for ``mode`` from a depth_model.yaml mapping.

    The sample S_a differs between modes (paper: PnP of raw corners; improved: of undistorted
    corners), so a calibration file may hold one model per mode under ``per_mode: {paper: ...,
    improved: ...}`` (what calibrate_depth writes). Without it the top-level model is used.
    ``raw`` mode uses the identity (it is the no-Eq.-2 baseline).
    """
    if mode == "raw":
        return DepthModel.identity(valid_range=(0.05, 5.0), note="raw mode: no Eq. 2")
    per_mode = data.get("per_mode") if isinstance(data, Mapping) else None
    if isinstance(per_mode, Mapping) and isinstance(per_mode.get(mode), Mapping):
        return DepthModel.from_dict(per_mode[mode])
    return DepthModel.from_dict(data)


def load_depth_model_for_mode(path, mode: str) -> DepthModel:
    """:func:`depth_model_for_mode` on a YAML file.

    Raises:
        ValueError: unreadable or invalid file.
    """
    return depth_model_for_mode(load_yaml(path), mode)


# ---------------------------------------------------------------------------- results
@dataclass
class MarkerDepth:
    """Depth acquisition result for one marker: Eq. 1 sample mean ``sample`` [m], its spread
    ``std`` [m], the Eq. 2 depth ``depth`` [m] and the valid ``frames`` counted."""

    id: int
    sample: float
    std: float
    depth: float
    frames: int


@dataclass
class DepthEstimate:
    """Eq. 1-3 result of one acquisition: per-marker depths, their mean and the table plane.

    ``plane_height`` (improved mode): z of the fused table plane in base [m] (None until a frame
    with TF was seen); ``marker_heights``: per-marker plane height used [m].
    """

    mode: str
    markers: Dict[int, MarkerDepth]
    depth: float
    std: float
    frames: int
    model_order: int
    model_calibrated: bool
    stamp: float
    plane_height: Optional[float] = None
    plane_spread: Optional[float] = None
    marker_heights: Dict[int, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready summary (localize_bag's ``depth`` key)."""
        out = {
            "mode": self.mode,
            "depth": self.depth,
            "std": self.std,
            "frames": self.frames,
            "model_order": self.model_order,
            "model_calibrated": self.model_calibrated,
            "per_marker": {str(i): {"sample": m.sample, "depth": m.depth, "std": m.std}
                           for i, m in sorted(self.markers.items())},
        }
        if self.plane_height is not None:
            out["plane_height"] = self.plane_height
        return out


@dataclass
class MarkerEstimate:
    """One marker localised in base: ``position`` (3,) [m], ``yaw`` of its x axis about base z
    [rad], camera ``depth`` of the point [m] and the acquisition's ``depth_std`` and ``frames``;
    ``pixel`` is the raw centre in the current image [px]; ``window`` the frames averaged."""

    id: int
    position: np.ndarray
    yaw: float
    depth: float
    depth_std: float
    frames: int
    pixel: np.ndarray
    window: int
    ambiguous: bool = False


@dataclass
class GraspEnd:
    """One arm's grasp point: marker ``id``, ``position`` (3,) in base [m], ``yaw`` [rad]."""

    id: int
    position: np.ndarray
    yaw: float


@dataclass
class ObjectTarget:
    """One graspable object (dualgrasp/GraspTarget without the message)."""

    ids: Tuple[int, int]
    left: GraspEnd
    right: GraspEnd
    yaw: float
    width: float
    depth: float
    depth_std: float
    frames: int
    pixel_box: Tuple[float, float, float, float]
    confidence: float
    name: str = ""


@dataclass
class LocalizationResult:
    """Targets from one frame: ``stamp`` [s], the markers in base, the paired objects, and why
    markers were left out (``notes``)."""

    stamp: float
    markers: List[MarkerEstimate]
    targets: List[ObjectTarget]
    notes: List[str] = field(default_factory=list)


@dataclass
class FrameOutcome:
    """What one frame did. ``status``:

    - ``acquiring``: counted toward (or, incomplete, rejected from) the depth sample;
    - ``acquired``: completed the depth sample (``result`` holds the targets if TF was there);
    - ``incomplete``: Eq. 3 failed (a required marker missing): no targets from this frame;
    - ``no_tf``: no camera pose at this stamp: no targets;
    - ``no_markers``: nothing seen;
    - ``ok``: targets in ``result``;
    - ``failed``: the acquisition could not produce a depth (``message`` says why).
    """

    status: str
    message: str = ""
    result: Optional[LocalizationResult] = None
    depth: Optional[DepthEstimate] = None
    missing: Tuple[int, ...] = ()


# ---------------------------------------------------------------------------- helpers
def _wrap(angle: float) -> float:
    return float(math.atan2(math.sin(angle), math.cos(angle)))


def _circular_mean(angles: Iterable[float]) -> float:
    a = np.asarray(list(angles), float)
    return float(math.atan2(np.mean(np.sin(a)), np.mean(np.cos(a))))


def _camera_yaw_in_base(T_base_cam: np.ndarray) -> float:
    """Yaw about base z of the camera's x axis (the image u direction): Eq. 10's theta_g for a
    camera looking down (the "initial pose" has the marker's top edge along +u)."""
    x = T_base_cam[:3, :3] @ np.array([1.0, 0.0, 0.0])
    return float(math.atan2(x[1], x[0]))


def _camera_moved(T_a: np.ndarray, T_b: np.ndarray, max_m: float, max_rad: float) -> bool:
    d = invert_transform(T_a) @ T_b
    angle = math.acos(max(-1.0, min(1.0, (np.trace(d[:3, :3]) - 1.0) / 2.0)))
    return bool(np.linalg.norm(d[:3, 3]) > max_m or angle > max_rad)


# ---------------------------------------------------------------------------- ray correction
@dataclass(frozen=True)
class RayCorrection:
    """Correction of camera_info's K for back-projection: ``fx' = scale fx``, ``fy' = scale fy``,
    ``cx' = cx + du``, ``cy' = cy + dv``.

    Eq. 2 fixes depth only; a principal-point error shifts every position laterally by about
    depth x error / f and a focal error scales it, which no depth model removes. Fitted by
    :func:`fit_ray_correction` from calibration scenes whose marker positions are known.
    ``rms_px``: fit residual [px]; ``n``: points used.
    """

    scale: float = 1.0
    du: float = 0.0
    dv: float = 0.0
    rms_px: float = float("nan")
    n: int = 0

    def apply(self, camera: CameraModel) -> CameraModel:
        K = camera.K.copy()
        K[0, 0] *= self.scale
        K[1, 1] *= self.scale
        K[0, 2] += self.du
        K[1, 2] += self.dv
        return CameraModel(K=K, D=camera.D, width=camera.width, height=camera.height)

    def to_dict(self) -> dict:
        return {"scale": float(self.scale), "du": float(self.du), "dv": float(self.dv),
                "rms_px": float(self.rms_px), "n": int(self.n)}

    @classmethod
    def from_dict(cls, data: Mapping) -> "RayCorrection":
        try:
            return cls(scale=check_positive(data["scale"], "ray_correction.scale"),
                       du=float(data.get("du", 0.0)), dv=float(data.get("dv", 0.0)),
                       rms_px=float(data.get("rms_px", float("nan"))), n=int(data.get("n", 0)))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"ray_correction needs scale, du, dv: {exc}") from None


def fit_ray_correction(pixels_ideal, points_camera, camera: CameraModel) -> RayCorrection:
    """Least-squares :class:`RayCorrection` from marker centres of known position.

    Model: ``u = cx + du + scale fx X/Z``, ``v = cy + dv + scale fy Y/Z`` (linear in scale, du,
    dv), with (u, v) the measured undistorted centre and (X, Y, Z) the true centre in the camera
    frame.

    Args:
        pixels_ideal: (N, 2) measured undistorted centres [px] (N >= 3, not all at one point).
        points_camera: (N, 3) true centres in the camera optical frame [m].
        camera: the nominal camera (camera_info).
    Raises:
        ValueError: bad shapes, N < 3, points in front of nothing, or degenerate geometry.
    """
    from dualgrasp.validation import as_points2d, as_points3d

    uv = as_points2d(pixels_ideal, "pixels_ideal", allow_empty=False)
    P = as_points3d(points_camera, "points_camera", allow_empty=False)
    if len(uv) != len(P) or len(uv) < 3:
        raise ValueError(f"need >= 3 matching pixels and points, got {len(uv)} and {len(P)}")
    if np.any(P[:, 2] <= 0):
        raise ValueError("points_camera must be in front of the camera (Z > 0)")
    xn, yn = P[:, 0] / P[:, 2], P[:, 1] / P[:, 2]
    n = len(uv)
    A = np.zeros((2 * n, 3))
    b = np.zeros(2 * n)
    A[:n, 0], A[:n, 1], b[:n] = camera.fx * xn, 1.0, uv[:, 0] - camera.cx
    A[n:, 0], A[n:, 2], b[n:] = camera.fy * yn, 1.0, uv[:, 1] - camera.cy
    if np.linalg.matrix_rank(A) < 3:
        raise ValueError("degenerate calibration geometry: cannot separate scale and offset")
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    rms = float(np.sqrt(np.mean((A @ x - b) ** 2)))
    return RayCorrection(scale=float(x[0]), du=float(x[1]), dv=float(x[2]), rms_px=rms, n=n)


def ray_correction_for_mode(data: Mapping, mode: str) -> Optional[RayCorrection]:
    """The improved mode's RayCorrection stored in a depth_model.yaml mapping, or None."""
    if mode != "improved" or not isinstance(data, Mapping):
        return None
    per_mode = data.get("per_mode")
    entry = per_mode.get(mode) if isinstance(per_mode, Mapping) else None
    rc = (entry or {}).get("ray_correction") if isinstance(entry, Mapping) else None
    rc = rc or data.get("ray_correction")
    return RayCorrection.from_dict(rc) if isinstance(rc, Mapping) else None


# ---------------------------------------------------------------------------- localizer
class Localizer:
    """Eq. 1-3 depth acquisition, then per-frame localisation and pairing.

    Feed frames in time order with :meth:`add_frame`. The first ``n_frames`` valid frames (Eq. 3)
    make the depth sample (Eq. 1, then Eq. 2); those frames are kept and localised as soon as the
    depth is known, so targets exist right after acquisition. Later frames are localised one by
    one. :meth:`start_acquisition` re-runs Eq. 1-3 (the node's ``/dualgrasp/acquire_depth``).

    Args:
        config: :class:`PipelineConfig`.
        depth_model: the Eq. 2 model for this mode (see :func:`depth_model_for_mode`).
        ray_correction: improved mode only: a :class:`RayCorrection` from calibration scenes
            with known marker positions (removes the lateral shift of a principal-point or focal
            error that no depth model can); None = rays from camera_info's K as they are.
    """

    def __init__(self, config: PipelineConfig, depth_model: DepthModel, ray_correction=None):
        if not isinstance(config, PipelineConfig):
            raise ValueError(f"config must be a PipelineConfig, got {type(config).__name__}")
        if not isinstance(depth_model, DepthModel):
            raise ValueError(f"depth_model must be a DepthModel, got {type(depth_model).__name__}")
        if ray_correction is not None and not isinstance(ray_correction, RayCorrection):
            raise ValueError(f"ray_correction must be a RayCorrection, got {type(ray_correction).__name__}")
        self.config = config
        self.model = depth_model
        self.ray_correction = ray_correction if config.mode == "improved" else None
        self._object_defs = _object_definitions(config.objects)
        required = set(config.required_ids)
        if not required:
            for obj in self._object_defs:
                required.update(obj.marker_ids)
        self.required_ids: Optional[Tuple[int, ...]] = tuple(sorted(required)) or None
        self._required_fixed = bool(required)
        self.depth: Optional[DepthEstimate] = None
        self.last_error = ""
        self.start_acquisition()

    # -------------------------------------------------------------- state
    @property
    def acquiring(self) -> bool:
        """True until a depth sample is complete (also before the marker set is known)."""
        return self.depth is None

    @property
    def acquisition_count(self) -> int:
        """Valid frames collected toward the running acquisition (0 when not acquiring)."""
        return self._accumulator.count if self._accumulator is not None else 0

    def start_acquisition(self) -> None:
        """Forget the depth and collect a new Eq. 1 sample from the next valid frames."""
        if not self._required_fixed:
            self.required_ids = None
        self._accumulator = None
        self._buffer: List[Tuple[Frame, Optional[np.ndarray], Dict[int, MarkerObservation]]] = []
        self._tracks: Dict[int, Deque] = {}
        self._last_T: Optional[np.ndarray] = None
        self.depth = None
        self._accumulator_pending = True

    def _ensure_accumulator(self) -> None:
        if self._accumulator is None and self._accumulator_pending and self.required_ids:
            self._accumulator = SampleMeanAccumulator(
                self.config.n_frames, required_ids=self.required_ids, method=self.config.robust_method,
                clip_sigma=self.config.clip_sigma)
            self._accumulator_pending = False

    # -------------------------------------------------------------- per frame
    def usable_markers(self, frame: Frame) -> Tuple[Dict[int, MarkerObservation], List[str]]:
        """The frame's markers usable for localisation, by id, and notes on those left out.

        Left out: ids seen more than once (two distinct markers with one id: pairing would be a
        guess), and poses with a reprojection error above ``max_reprojection_error``.
        """
        counts: Dict[int, int] = {}
        for m in frame.markers:
            counts[m.id] = counts.get(m.id, 0) + 1
        usable, notes = {}, []
        for m in frame.markers:
            if counts[m.id] > 1:
                notes.append(f"id {m.id} seen {counts[m.id]} times in one image: ignored")
                continue
            if not (m.reprojection_error <= self.config.max_reprojection_error):
                notes.append(f"id {m.id}: reprojection error {m.reprojection_error:.2f} px > "
                             f"{self.config.max_reprojection_error} px: ignored")
                continue
            usable[m.id] = m
        return usable, sorted(set(notes))

    def sample_value(self, obs: MarkerObservation, camera: CameraModel) -> float:
        """Eq. 1's val for one marker: its Z in the camera frame [m] as the mode measures it.

        Paper mode runs PnP on the raw corners with K and no distortion (the paper does not
        undistort); the other modes use the detector's pose from undistorted corners.
        """
        if self.config.mode != "paper":
            return float(obs.t[2])
        from dualgrasp.pose import estimate_marker_pose

        pose = estimate_marker_pose(obs.corners, obs.size, camera.without_distortion(), undistort=False)
        return float(pose.t[2])

    def add_frame(self, frame: Frame, T_base_cam=None) -> FrameOutcome:
        """Process one frame.

        Args:
            frame: the markers of one image.
            T_base_cam: (4, 4) camera -> base at the image stamp (tf2), or None if unavailable.
        Raises:
            ValueError: frame is not a Frame or T_base_cam is not a rigid transform.
        """
        if not isinstance(frame, Frame):
            raise ValueError(f"frame must be a Frame, got {type(frame).__name__}")
        T = None if T_base_cam is None else check_transform(T_base_cam, "T_base_cam")
        markers, notes = self.usable_markers(frame)
        if not markers:
            if self._accumulator is not None:
                self._accumulator.add({})  # counted as rejected: Eq. 3 judges it incomplete
            return FrameOutcome("no_markers", "no usable markers in this frame")
        if self.required_ids is None and len(markers) >= self.config.min_markers:
            # Eq. 3's parameter vector M: fixed by the first frame that shows the scene's markers.
            self.required_ids = tuple(sorted(markers))
        elif (not self._required_fixed and self.depth is None and self.required_ids is not None
              and not set(markers) <= set(self.required_ids)):
            # a marker the first frames missed (glare, an edge of the view) is part of the scene:
            # M grows and the sample starts again, so no object is left unpaired for the whole set
            self.required_ids = tuple(sorted(set(self.required_ids) | set(markers)))
            self._accumulator, self._accumulator_pending, self._buffer = None, True, []
        self._ensure_accumulator()
        required = self.required_ids or ()
        missing = tuple(i for i in required if i not in markers)
        if self.depth is None:
            return self._acquire(frame, T, markers, missing)
        if missing:
            return FrameOutcome("incomplete", f"markers {list(missing)} missing (Eq. 3): no targets",
                                missing=missing)
        if T is None:
            return FrameOutcome("no_tf", "no camera transform at the image stamp: no targets")
        result = self._localize(frame, T, markers)
        result.notes = notes + result.notes
        return FrameOutcome("ok", result=result, depth=self.depth)

    # -------------------------------------------------------------- acquisition
    def _acquire(self, frame, T, markers, missing) -> FrameOutcome:
        if self._accumulator is None:
            return FrameOutcome("acquiring", f"waiting for a frame with at least {self.config.min_markers} markers",
                                missing=missing)
        try:
            z = {i: self.sample_value(m, frame.camera) for i, m in markers.items()}
        except ValueError as exc:
            self._accumulator.add({})
            return FrameOutcome("acquiring", f"frame rejected: {exc}")
        count_before = self._accumulator.count
        sample = self._accumulator.add(z)
        if sample is None:
            if self._accumulator.count == count_before:
                return FrameOutcome("acquiring", f"markers {list(missing)} missing (Eq. 3): frame not counted",
                                    missing=missing)
            self._buffer.append((frame, T, dict(markers)))
            return FrameOutcome("acquiring", f"{self._accumulator.count}/{self.config.n_frames} valid frames")
        self._buffer.append((frame, T, dict(markers)))
        try:
            self.depth = self._make_depth(sample, frame.stamp)
        except ValueError as exc:
            self.last_error = str(exc)
            self.start_acquisition()  # try again on the next frames
            return FrameOutcome("failed", f"depth acquisition failed: {exc}")
        self._accumulator = None
        self.last_error = ""
        result = None
        for f, T_f, m_f in self._buffer:
            if T_f is not None:
                result = self._localize(f, T_f, m_f)
        self._buffer = []
        msg = f"depth acquired over {self.depth.frames} frames: {self.depth.depth:.4f} m"
        return FrameOutcome("acquired", msg, result=result, depth=self.depth)

    def _make_depth(self, sample, stamp: float) -> DepthEstimate:
        per = {}
        for i in sample.per_marker:
            S = float(sample.per_marker[i])
            d = S if self.config.mode == "raw" else float(self.model.apply(S))
            per[i] = MarkerDepth(id=int(i), sample=S, std=float(sample.per_marker_std[i]), depth=d,
                                 frames=int(sample.frames))
        depths = [m.depth for m in per.values()]
        est = DepthEstimate(
            mode=self.config.mode, markers=per, depth=float(np.mean(depths)),
            std=float(np.sqrt(np.mean([m.std ** 2 for m in per.values()]))), frames=int(sample.frames),
            model_order=self.model.order, model_calibrated=bool(self.model.calibrated), stamp=float(stamp))
        if self.config.mode == "improved":
            self._fuse_plane(est, [(f, T, m) for f, T, m in self._buffer if T is not None])
        return est

    def _fuse_plane(self, est: DepthEstimate, frames) -> None:
        """Improved mode: the table plane z = h in base from every marker's Eq. 2 depth.

        Each marker's height is the median over the frames of z of its undistorted centre ray
        scaled to its depth; h is the median of those heights. Markers farther than
        plane_tolerance from h keep their own height (an object of another height).
        """
        if not frames:
            return
        heights = {}
        for i, md in est.markers.items():
            zs = []
            for f, T, m in frames:
                if i in m:
                    C = geometry.back_project(m[i].center_undistorted, md.depth, self._ray_camera(f.camera))
                    zs.append(float(geometry.camera_point_to_base(T, C)[2]))
            if zs:
                heights[i] = float(np.median(zs))
        if not heights:
            return
        h, spread = geometry.estimate_plane_height(
            np.array([[0.0, 0.0, z] for z in heights.values()]), method=self.config.plane_method)
        est.plane_height, est.plane_spread = float(h), float(spread)
        inliers = [z for z in heights.values() if abs(z - h) <= self.config.plane_tolerance]
        if inliers:
            est.plane_height = float(np.mean(inliers))
        est.marker_heights = {
            i: (est.plane_height if abs(z - h) <= self.config.plane_tolerance else z) for i, z in heights.items()}

    # -------------------------------------------------------------- localisation
    def _ray_camera(self, camera: CameraModel) -> CameraModel:
        """The camera whose K turns ideal pixels into rays (corrected in improved mode)."""
        return camera if self.ray_correction is None else self.ray_correction.apply(camera)

    def _locate_marker(self, obs: MarkerObservation, camera: CameraModel, T: np.ndarray):
        """(position in base, yaw, camera depth) of one marker in the current mode."""
        md = self.depth.markers[obs.id]
        mode = self.config.mode
        if mode == "paper":
            C = geometry.back_project(obs.center, md.depth, camera)
            P = geometry.camera_point_to_base(T, C)
            i, j = geometry.PAPER_CORNERS
            delta, f_dor = geometry.paper_yaw(obs.corners[i], obs.corners[j])
            theta_w, _ = geometry.paper_theta_w(np.array([0.0, 0.0, _camera_yaw_in_base(T)]), f_dor, delta)
            return P, _wrap(theta_w[2]), md.depth
        if mode == "raw":
            P = geometry.camera_point_to_base(T, obs.t)
            return P, geometry.plane_yaw(obs.R, T).yaw, float(obs.t[2])
        camera = self._ray_camera(camera)
        h = self.depth.marker_heights.get(obs.id)
        if h is None:
            # No plane from the acquisition frames (TF was missing then): this marker's own height.
            C = geometry.back_project(obs.center_undistorted, md.depth, camera)
            h = float(geometry.camera_point_to_base(T, C)[2])
            self.depth.marker_heights[obs.id] = h
        P = geometry.points_on_plane(obs.center_undistorted, camera, T, h)
        if self.config.yaw_method == "pnp_axis":
            yaw = geometry.plane_yaw(obs.R, T).yaw
        else:
            yaw = geometry.yaw_from_corners_on_plane(obs.corners_undistorted, camera, T, h, undistort=False).yaw
        depth = float(transform_points(invert_transform(T), P)[2])
        return P, yaw, depth

    def _localize(self, frame: Frame, T: np.ndarray, markers: Dict[int, MarkerObservation]) -> LocalizationResult:
        if self._last_T is not None and _camera_moved(self._last_T, T, self.config.motion_reset_m,
                                                      self.config.motion_reset_rad):
            self._tracks = {}
        self._last_T = T
        notes, estimates = [], {}
        for i, obs in sorted(markers.items()):
            if i not in self.depth.markers:
                notes.append(f"id {i} was not in the depth acquisition: ignored (re-run acquire_depth)")
                continue
            try:
                P, yaw, depth = self._locate_marker(obs, frame.camera, T)
            except ValueError as exc:
                notes.append(f"id {i}: not localised: {exc}")
                continue
            track = self._tracks.setdefault(i, deque(maxlen=self.config.position_window))
            track.append((np.asarray(P, float), float(yaw), float(depth)))
            md = self.depth.markers[i]
            estimates[i] = MarkerEstimate(
                id=i, position=np.mean([p for p, _, _ in track], axis=0),
                yaw=_circular_mean(y for _, y, _ in track), depth=float(np.mean([d for _, _, d in track])),
                depth_std=md.std, frames=md.frames, pixel=np.asarray(obs.center, float), window=len(track),
                ambiguous=obs.ambiguous)
        targets, pair_notes = self._pair(estimates)
        return LocalizationResult(stamp=float(frame.stamp), markers=[estimates[i] for i in sorted(estimates)],
                                  targets=targets, notes=notes + pair_notes)

    # -------------------------------------------------------------- pairing
    def _pair(self, estimates: Dict[int, MarkerEstimate]) -> Tuple[List[ObjectTarget], List[str]]:
        """Objects from the localised markers (targets.py: pairing, width check, left/right)."""
        positions = {i: e.position for i, e in estimates.items()}
        pixels = {i: e.pixel for i, e in estimates.items()}
        pairing = targets_mod.pair_markers(
            sorted(estimates), positions=positions, objects=self._object_defs or None,
            width=self.config.object_width, width_tolerance=self.config.width_tolerance)
        notes = [reason for _, reason in pairing.rejected]
        notes += [f"id {i}: paired with no other marker: ignored" for i in pairing.unpaired]
        out = []
        for pair in pairing.pairs:
            a, b = estimates[pair.ids[0]], estimates[pair.ids[1]]
            try:
                left_id, right_id = targets_mod.assign_left_right(
                    a.id, b.id, positions_base=positions, pixels=pixels, assign_by=self.config.assign_by)
            except ValueError as exc:
                notes.append(f"object {list(pair.ids)}: {exc}")
                continue
            left, right = estimates[left_id], estimates[right_id]
            confidence = 0.5 if (a.ambiguous or b.ambiguous) else 1.0
            out.append(ObjectTarget(
                ids=(int(pair.ids[0]), int(pair.ids[1])),
                left=GraspEnd(left.id, left.position, left.yaw), right=GraspEnd(right.id, right.position, right.yaw),
                yaw=_circular_mean([a.yaw, b.yaw]), width=float(np.linalg.norm(a.position - b.position)),
                depth=float(np.mean([a.depth, b.depth])),
                depth_std=float(np.hypot(a.depth_std, b.depth_std) / 2.0), frames=min(a.frames, b.frames),
                pixel_box=tuple(float(v) for v in targets_mod.pixel_box(a.pixel, b.pixel)),
                confidence=confidence, name=pair.name))
        return out, notes


def _object_definitions(objects) -> List["targets_mod.ObjectDefinition"]:
    """targets.ObjectDefinition list from markers.yaml ``objects:`` entries (or definitions)."""
    objects = list(objects or ())
    if all(isinstance(o, targets_mod.ObjectDefinition) for o in objects):
        return objects
    return targets_mod.objects_from_config(objects)


# ---------------------------------------------------------------------------- debug image
def annotate_image(image: np.ndarray, observations: Sequence[MarkerObservation]) -> np.ndarray:
    """A bgr8 copy of ``image`` with each marker's outline, TL corner, centre and id drawn.

    The top edge (TL -> TR, the marker's x axis) is drawn red, the other edges green, so a
    wrong corner order is visible at a glance.
    """
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise ValueError(f"image must be uint8 mono8 or bgr8, got {img.dtype} {img.shape}")
    out = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img.copy()
    for obs in observations:
        c = np.round(np.asarray(obs.corners, float)).astype(int)
        for k in range(4):
            colour = (0, 0, 255) if k == 0 else (0, 255, 0)
            cv2.line(out, tuple(c[k]), tuple(c[(k + 1) % 4]), colour, 2, cv2.LINE_AA)
        cv2.circle(out, tuple(c[0]), 5, (255, 0, 0), -1)
        centre = tuple(int(round(v)) for v in obs.center)
        cv2.drawMarker(out, centre, (0, 255, 255), cv2.MARKER_CROSS, 12, 2)
        label = f"{obs.id} z={obs.t[2]:.3f}" + (" ?" if obs.ambiguous else "")
        cv2.putText(out, label, (centre[0] + 8, centre[1] - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (0, 255, 255), 2, cv2.LINE_AA)
    return out


# ---------------------------------------------------------------------------- offline runs
@dataclass
class SequenceSummary:
    """What :func:`localize_sequence` saw over a sequence of images.

    ``result``: the last localisation with targets (None if none); ``depth``: the acquisition;
    ``statuses``: FrameOutcome status -> count; ``frames``: images processed; ``detect_s``:
    per-image detection + pose time [s]; ``notes``: distinct warnings (dropped markers, ...).
    """

    result: Optional[LocalizationResult]
    depth: Optional[DepthEstimate]
    statuses: Dict[str, int]
    frames: int
    detect_s: List[float]
    notes: List[str]
    first_target_frame: Optional[int] = None


def localize_sequence(items: Iterable, detector, sizes, localizer: Localizer) -> SequenceSummary:
    """Run detection + the localizer over images, as the two nodes do, without ROS.

    Args:
        items: iterable of (stamp [s], frame_id, image (H, W[, 3]) uint8, CameraModel,
            T_base_cam (4, 4) or None).
        detector, sizes: markers.MarkerDetector and markers.MarkerSizes.
        localizer: a fresh :class:`Localizer` (its mode decides how the frames are used).
    """
    import time

    statuses: Dict[str, int] = {}
    notes: List[str] = []
    detect_s: List[float] = []
    result, first = None, None
    n = 0
    for stamp, frame_id, image, camera, T in items:
        t0 = time.perf_counter()
        report = detect_markers(image, camera, detector, sizes, undistort=True)
        detect_s.append(time.perf_counter() - t0)
        frame = Frame(stamp=float(stamp), frame_id=str(frame_id).lstrip("/"), camera=camera,
                      markers=report.observations)
        outcome = localizer.add_frame(frame, T)
        statuses[outcome.status] = statuses.get(outcome.status, 0) + 1
        for note in report.dropped + report.warnings + ([outcome.message] if outcome.status == "failed" else []):
            if note not in notes:
                notes.append(note)
        if outcome.result is not None and outcome.result.targets:
            result = outcome.result
            if first is None:
                first = n
        n += 1
    return SequenceSummary(result=result, depth=localizer.depth, statuses=statuses, frames=n,
                           detect_s=detect_s, notes=notes, first_target_frame=first)


def _vec(v) -> List[float]:
    return [float(x) for x in np.asarray(v, float).reshape(-1)]


def summary_json(depth: Optional[DepthEstimate], result: Optional[LocalizationResult]) -> dict:
    """localize_bag's JSON: ``{"depth": {...}, "markers": [{"id", "position", "yaw", "depth",
    "depth_std", "frames"}], "targets": [{"ids", "left": {"id", "position", "yaw"}, "right":
    {...}, "width"}]}``; positions in base [m], yaws about base z [rad], depths [m]."""
    markers = [] if result is None else [
        {"id": int(m.id), "position": _vec(m.position), "yaw": float(m.yaw), "depth": float(m.depth),
         "depth_std": float(m.depth_std), "frames": int(m.frames)} for m in result.markers]
    targets = [] if result is None else [
        {"ids": [int(i) for i in t.ids],
         "left": {"id": int(t.left.id), "position": _vec(t.left.position), "yaw": float(t.left.yaw)},
         "right": {"id": int(t.right.id), "position": _vec(t.right.position), "yaw": float(t.right.yaw)},
         "width": float(t.width)} for t in result.targets]
    return {"depth": None if depth is None else depth.to_dict(), "markers": markers, "targets": targets}


# ---------------------------------------------------------------------------- Eq. 2 calibration
#: Modes whose Eq. 1 sample a calibration measures (raw has no Eq. 2).
CALIBRATED_MODES = ("paper", "improved")


class CalibrationCollector:
    """Eq. 1 samples at one known depth, for every calibrated mode at once.

    Feed the frames seen while the table is at one height (:meth:`add_frame`); when each mode's
    Localizer has n valid frames, :attr:`done` is True and :attr:`samples` holds
    mode -> {marker id: sample mean S_a [m]}. Each mode measures S_a its own way (paper: PnP of
    raw corners, plain mean; improved: undistorted corners, robust mean), so each gets its own
    Eq. 2 (see :func:`fit_calibration`).
    """

    def __init__(self, configs: Mapping[str, PipelineConfig]):
        wide = DepthModel.identity(valid_range=(0.01, 10.0), note="calibration: no Eq. 2 yet")
        self._localizers = {mode: Localizer(replace(cfg, position_window=1), wide) for mode, cfg in configs.items()}
        self.samples: Dict[str, Dict[int, float]] = {}
        self.stds: Dict[str, Dict[int, float]] = {}
        self._centres: Dict[int, List[np.ndarray]] = {}
        self.camera: Optional[CameraModel] = None

    @property
    def centres(self) -> Dict[int, np.ndarray]:
        """marker id -> mean undistorted centre [px] over the frames seen (for ray correction)."""
        return {i: np.mean(c, axis=0) for i, c in self._centres.items()}

    @property
    def done(self) -> bool:
        return all(loc.depth is not None for loc in self._localizers.values())

    def counts(self) -> Dict[str, int]:
        """mode -> valid frames collected so far (n when that mode is done)."""
        return {m: (loc.depth.frames if loc.depth is not None else loc.acquisition_count)
                for m, loc in self._localizers.items()}

    def add_frame(self, frame: Frame) -> None:
        if not self.done:
            self.camera = frame.camera
            for m in frame.markers:
                self._centres.setdefault(m.id, []).append(np.asarray(m.center_undistorted, float))
        for mode, loc in self._localizers.items():
            if loc.depth is None:
                loc.add_frame(frame, None)
                if loc.depth is not None:
                    self.samples[mode] = {i: m.sample for i, m in loc.depth.markers.items()}
                    self.stds[mode] = {i: m.std for i, m in loc.depth.markers.items()}


def fit_calibration(points: Mapping[str, Sequence[Tuple[float, float]]], orders: Mapping[str, object],
                    primary: str = "improved", max_residual: Optional[float] = None, note: str = "",
                    ray_points=None, camera: Optional[CameraModel] = None) -> dict:
    """Eq. 2 per mode from (sample mean S_a, true depth) pairs, as one depth_model.yaml mapping.

    Args:
        points: mode -> [(S_a [m], true depth [m])] (one pair per marker and table height).
        orders: mode -> 3 (the paper's cubic) | 'cv' | 0..2.
        primary: the mode whose model is also written at the top level (what
            DepthModel.load reads).
        max_residual: refuse a fit whose residual RMS exceeds this [m].
        note: provenance stored in every model.
        ray_points: optional [(undistorted centre (2,) [px], true centre in the camera frame
            (3,) [m])] from scenes with known marker positions: adds the improved mode's
            ``ray_correction`` (:func:`fit_ray_correction`, needs ``camera``).
    Returns:
        the mapping: the primary model's keys, ``sample_mode``, and ``per_mode: {mode: model}``.
    Raises:
        ValueError: fewer than 5 distinct depths, or a residual RMS above ``max_residual``
            (the message says which mode and by how much).
    """
    from dualgrasp.depth import fit_depth_model

    if primary not in points:
        raise ValueError(f"primary mode {primary!r} has no calibration points")
    per_mode = {}
    for mode, pairs in points.items():
        pairs = list(pairs)
        if not pairs:
            raise ValueError(f"mode {mode}: no calibration samples")
        S = [p[0] for p in pairs]
        d = [p[1] for p in pairs]
        model = fit_depth_model(S, d, order=orders.get(mode, 3), note=f"{note} (sample mode {mode})".strip())
        if max_residual is not None and model.residual_rms > max_residual:
            raise ValueError(
                f"mode {mode}: Eq. 2 residual RMS {model.residual_rms * 1000:.2f} mm exceeds the allowed "
                f"{max_residual * 1000:.2f} mm (wrong true depths, a moved table, or bad detections?)")
        per_mode[mode] = model.to_dict()
    if ray_points:
        if camera is None:
            raise ValueError("ray_points need the nominal camera")
        rc = fit_ray_correction([p[0] for p in ray_points], [p[1] for p in ray_points], camera)
        if "improved" in per_mode:
            per_mode["improved"]["ray_correction"] = rc.to_dict()
    import copy

    out = copy.deepcopy(per_mode[primary])  # a copy: shared lists would become YAML aliases
    out["sample_mode"] = primary
    out["per_mode"] = per_mode
    return out


# ---------------------------------------------------------------------------- ROI tracking
class TrackingDetector:
    """A marker detector that searches only around the markers of the previous frame.

    A full 1280x800 AprilTag search costs tens of ms; the markers of a grasp scene barely move
    between frames, so after a full-frame detection each following frame is searched in one
    window per known marker (``margin`` marker sides around its last corners). A full frame is
    searched again every ``full_every`` frames, whenever a known marker was not re-found, and
    when no marker is known, so new markers are found within ``full_every`` frames. Same
    ``detect(image)`` interface and Detection objects (raw-image pixel coordinates) as the
    wrapped detector.

    Args:
        detector: a markers.MarkerDetector.
        full_every: frames between forced full-frame searches (1 = always full frame).
        margin: window half-size beyond the marker's box, in marker side lengths.
    """

    def __init__(self, detector, full_every: int = 10, margin: float = 1.0):
        if int(full_every) < 1:
            raise ValueError(f"full_every must be >= 1, got {full_every}")
        self.detector = detector
        self.config = getattr(detector, "config", None)
        self.full_every = int(full_every)
        self.margin = check_positive(margin, "margin")
        self._previous = []
        self._since_full = 0
        self.last_was_full = True

    def reset(self) -> None:
        self._previous = []

    def _windows(self, shape) -> List[Tuple[int, int, int, int]]:
        h, w = shape[:2]
        out = []
        for det in self._previous:
            c = np.asarray(det.corners, float)
            side = float(np.max(np.ptp(c, axis=0)))
            pad = self.margin * side + 4.0
            x0, y0 = (np.floor(c.min(axis=0) - pad)).astype(int)
            x1, y1 = (np.ceil(c.max(axis=0) + pad)).astype(int)
            out.append((max(0, x0), max(0, y0), min(w, x1), min(h, y1)))
        return out

    def detect(self, image):
        image = np.asarray(image)
        if image.ndim < 2 or image.shape[0] == 0 or image.shape[1] == 0:
            return self.detector.detect(image)  # the wrapped detector raises the ValueError
        if not self._previous or self._since_full + 1 >= self.full_every:
            return self._full(image)
        found = []
        for x0, y0, x1, y1 in self._windows(image.shape):
            crop = np.ascontiguousarray(image[y0:y1, x0:x1])
            for det in self.detector.detect(crop):
                found.append(replace(det, corners=np.asarray(det.corners, float) + [x0, y0]))
        if {d.id for d in self._previous} - {d.id for d in found}:
            return self._full(image)  # a marker was lost (or moved far): look everywhere
        self._since_full += 1
        self.last_was_full = False
        self._previous = found
        return found

    def _full(self, image):
        found = self.detector.detect(image)
        self._previous = list(found)
        self._since_full = 0
        self.last_was_full = True
        return found
