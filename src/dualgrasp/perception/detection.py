"""Marker detection with per-marker PnP, as the detector node and ``localize_bag`` run it (pure).

- :class:`MarkerObservation`: one marker in one image with its pose (dualgrasp/MarkerDetection);
  :class:`Frame`: the markers of one image.
- :func:`detect_markers`: image + camera model -> observations (duplicates resolved, sizes
  applied, over-exposure reported); :func:`check_image_matches_camera`: the image is the size
  its camera_info describes.
- :class:`TrackingDetector`: searches around the previous frame's markers (full frame every
  ``full_every`` frames).
- :class:`MarkerSetup` / :func:`marker_setup_from_dict`: what config/markers.yaml defines (laid
  over the shipped file, unknown keys refused: :func:`check_marker_file`).
- :func:`annotate_image`: the debug image.

Frames and units: camera optical frame (x right, y down, z forward), metres, pixels.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np

from dualgrasp.config import check_keys, dataclass_keys, shipped_config
from dualgrasp.errors import ConfigError
from dualgrasp.perception.camera import CameraModel
from dualgrasp.perception import pairing as targets_mod
from dualgrasp.validation import check_positive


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


def check_image_matches_camera(image, camera: CameraModel) -> np.ndarray:
    """``image`` as an array if its size is the one its camera_info describes.

    A camera_info of another camera mode (the camera re-opened at another resolution while
    messages were in flight, a remap to the wrong camera) would put every ray off: refused.

    Args:
        image: (H, W) or (H, W, C) array.
        camera: the model from the image's camera_info (the delivered image's size).
    Raises:
        ValueError: the sizes differ, saying both.
    """
    img = np.asarray(image)
    if img.ndim < 2 or img.shape[:2] != (camera.height, camera.width):
        got = f"{img.shape[1]}x{img.shape[0]}" if img.ndim >= 2 else f"of shape {img.shape}"
        raise ValueError(f"image is {got} but its camera_info describes a {camera.width}x{camera.height} "
                         "image: expected the same size (camera_info of another camera mode?)")
    return img


def find_markers(image, detector) -> list:
    """The detector's detections (markers.Detection) in one image, an empty list for none.

    python3-apriltag raises RuntimeError("Unable to create ...") when it found no tag and errno
    happens to hold a stale EAGAIN (from rospy's sockets in the same thread): that means "no
    detections"; any other RuntimeError is raised.
    """
    try:
        return detector.detect(image)
    except RuntimeError as exc:
        if "Unable to create" not in str(exc):
            raise
        return []


def detect_markers(image, camera: CameraModel, detector, sizes, undistort: bool = True,
                   found: Optional[list] = None) -> DetectionReport:
    """Detect markers in one image and estimate each one's pose in the camera optical frame.

    Args:
        image: (H, W) mono8 or (H, W, 3) bgr8 uint8 array.
        camera: intrinsics of this image (from camera_info).
        detector: a markers.MarkerDetector.
        sizes: markers.MarkerSizes (ids without a size are dropped with a reason).
        undistort: undistort the corners before PnP (the published pose; paper mode re-does
            its PnP on raw corners in the localizer).
        found: this image's :func:`find_markers` when it already ran (one image seen through
            two cameras' intrinsics: the corners do not depend on them); ``detector`` is then
            not called.
    Raises:
        ValueError: the image is not a uint8 mono8/bgr8 array, is empty, or is not the size of
            ``camera`` (:func:`check_image_matches_camera`).
    """
    from dualgrasp.perception.markers import resolve_duplicates
    from dualgrasp.perception.pose import estimate_marker_pose

    image = check_image_matches_camera(image, camera)
    detections = find_markers(image, detector) if found is None else found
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
    if patch.ndim == 3 and patch.dtype == np.uint8 and 0 < level <= 255:
        # pixels with every channel below level, in one OpenCV pass (numpy's max over the
        # channels costs more than the rest of a marker's bookkeeping)
        below = cv2.inRange(patch, (0,) * patch.shape[2], (level - 1,) * patch.shape[2])
        return 1.0 - float(cv2.countNonZero(below)) / (patch.shape[0] * patch.shape[1])
    if patch.ndim == 3:
        patch = patch.max(axis=2)
    return float(np.count_nonzero(patch >= level)) / patch.size


@dataclass
class MarkerSetup:
    """What config/markers.yaml defines: the detector, the printed sizes, the objects."""

    detector_config: object
    sizes: object
    objects: List


#: The shipped file that holds the defaults of every markers.yaml key.
MARKERS_FILE = "markers.yaml"
#: Keys of one ``standalone_tags`` entry and of one ``objects`` entry of markers.yaml.
TAG_ENTRY_KEYS = ("id", "size", "name")
OBJECT_ENTRY_KEYS = ("name", "marker_ids", "markers", "width", "height_above_table")


def marker_file_keys() -> List[str]:
    """Every top-level key of a markers.yaml: the detector's parameters (DetectorConfig's fields)
    and the sections beside them (sizes, objects)."""
    from dualgrasp.perception.markers import MARKER_FILE_SECTIONS, DetectorConfig

    return sorted(set(dataclass_keys(DetectorConfig)) | set(MARKER_FILE_SECTIONS))


def check_marker_file(data: Optional[Mapping], source: str = "") -> dict:
    """``data`` as a dict after refusing unknown keys: top level (:func:`marker_file_keys`) and
    inside the ``standalone_tags`` and ``objects`` entries.

    Raises:
        ConfigError: an unknown key (dotted, e.g. ``standalone_tags[0].sise``), naming ``source``.
    """
    values = check_keys(data, marker_file_keys(), source)
    for list_key, entry_keys in (("standalone_tags", TAG_ENTRY_KEYS), ("objects", OBJECT_ENTRY_KEYS)):
        entries = values.get(list_key)
        if isinstance(entries, Sequence) and not isinstance(entries, (str, bytes)):
            for n, entry in enumerate(entries):
                if isinstance(entry, Mapping):
                    check_keys(entry, entry_keys, source, f"{list_key}[{n}]")
    return values


def marker_setup_from_dict(data: Optional[Mapping], source: str = "") -> MarkerSetup:
    """:class:`MarkerSetup` from a markers.yaml mapping (apriltag_ros keys + ``objects:``).

    The keys given replace the shipped config/markers.yaml's (where every default lives), so a
    partial mapping is completed by the shipped file, not by code defaults.

    Raises:
        ConfigError (a ValueError): an unknown key, bad detector parameters, sizes or object
            definitions (naming ``source``).
    """
    from dualgrasp.perception.markers import DetectorConfig, MarkerSizes

    merged = dict(shipped_config(MARKERS_FILE))
    merged.update(check_marker_file(data, source))
    try:
        return MarkerSetup(DetectorConfig.from_dict(merged), MarkerSizes.from_dict(merged),
                           targets_mod.objects_from_config(merged.get("objects")))
    except ConfigError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(str(exc), source=source) from None


# ---------------------------------------------------------------------------- debug image
def annotate_image(image: np.ndarray, observations: Sequence[MarkerObservation]) -> np.ndarray:
    """A bgr8 copy of ``image`` with each marker's outline, TL corner, centre and id drawn.

    The top edge (TL -> TR, the marker's x axis) is drawn red, the other edges green, so a
    wrong corner order is visible at a glance.
    """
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


# ---------------------------------------------------------------------------- ROI tracking
#: A tracked marker's window is searched for a marker of at least this fraction of the shortest
#: edge its quad had in the last frame (it may move away or turn between frames).
TRACKED_SHRINK = 0.75


class TrackingDetector:
    """A marker detector that searches only around the markers of the previous frame.

    A full 1280x800 AprilTag search costs tens of ms; the markers of a grasp scene barely move
    between frames, so after a full-frame detection each following frame is searched in one
    window per known marker (``margin`` marker sides around its last corners), through the
    detector's ``detect_windows`` when it has one (markers.MarkerDetector: at the coarsest
    decimation that still finds a marker of ``TRACKED_SHRINK`` times its last size). A full frame is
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

    def _windows(self, shape) -> Tuple[List[Tuple[int, int, int, int]], List[float]]:
        """One window per known marker, and the smallest side [px] a marker in it may have."""
        h, w = shape[:2]
        out, sides = [], []
        for det in self._previous:
            c = np.asarray(det.corners, float)
            side = float(np.max(np.ptp(c, axis=0)))
            pad = self.margin * side + 4.0
            x0, y0 = (np.floor(c.min(axis=0) - pad)).astype(int)
            x1, y1 = (np.ceil(c.max(axis=0) + pad)).astype(int)
            out.append((max(0, x0), max(0, y0), min(w, x1), min(h, y1)))
            # the last quad's shortest edge, less what it may shrink by the next frame
            sides.append(TRACKED_SHRINK * float(np.min(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1))))
        return out, sides

    def detect(self, image):
        image = np.asarray(image)
        if image.ndim < 2 or image.shape[0] == 0 or image.shape[1] == 0:
            return self.detector.detect(image)  # the wrapped detector raises the ValueError
        if not self._previous or self._since_full + 1 >= self.full_every:
            return self._full(image)
        windows, sides = self._windows(image.shape)
        if hasattr(self.detector, "detect_windows"):
            # markers.MarkerDetector: each window at the coarsest decimation that still finds its
            # marker (full resolution for small ones), corners refined on the whole image
            found = self.detector.detect_windows(image, windows, min_side_px=sides)
        else:
            found = []
            for x0, y0, x1, y1 in windows:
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
