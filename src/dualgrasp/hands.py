"""Hand detection for the paper's target selection (Eq. 11), behind one interface (pure: no rospy).

``make_hand_detector(config).detect(bgr)`` returns the hands seen in one BGR image as
:class:`Hand` records: a pixel box ``u_min v_min u_max v_max``, a pixel centre ``(u, v)`` and a
score in 0..1. Pixels are those of the image given (u right, v down, origin at the centre of the
top-left pixel, as OpenCV uses them).

Backends:

- ``mediapipe``: MediaPipe Hands' legacy solutions API (``mediapipe==0.10.21``, whose wheel
  carries the palm detector and landmark models, so nothing is downloaded at run time). The box
  is the extent of the 21 landmarks plus a margin; the centre is the palm centre (mean of the
  wrist and the four finger MCP joints) by default, because it stays on the palm however the
  fingers are spread or pointed, while the box centre moves towards outstretched fingers (Eq. 11
  asks whether the *hand* is inside an object's box). ``center: box`` gives the box centre.
  Given :class:`SearchRegion` s (the targets' Eq. 11 boxes and their pixel scale), it runs
  hand-sized windows along each (:func:`region_windows`), and fixed tiles only when no hand was
  found there; without regions, the full frame and fixed tiles.
  MediaPipe lives in the project venv (``bash tools/setup-venv.sh``); when it is not importable
  from the running interpreter the venv's site-packages are tried (``$DUALGRASP_VENV``, else
  ``<repo>/.venv``), and then :class:`BackendUnavailable` names what to install.
- ``onnx``: a YOLOv5-format detector (output ``(1, N, 5 + nc)``: cx, cy, w, h in input pixels,
  objectness, class scores) run by OpenCV DNN from a weights file given by path. Letterbox,
  decoding, NMS and the letterbox inversion are the pure functions :func:`letterbox`,
  :func:`decode_yolo`, :func:`unletterbox_boxes` and :func:`non_max_suppression`.
"""
from __future__ import annotations

import abc
import importlib
import os
import sys
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np

from dualgrasp.validation import check_finite_array, check_finite_scalar, check_positive

__all__ = [
    "Hand",
    "HandDetector",
    "BackendUnavailable",
    "INSTALL_HINT",
    "BACKENDS",
    "make_hand_detector",
    "selection_pending",
    "MediapipeConfig",
    "MediapipeHandDetector",
    "landmarks_box",
    "palm_center",
    "mediapipe_available",
    "tile_grids",
    "tile_windows",
    "region_windows",
    "SearchRegion",
    "regions_from_marker_centres",
    "OnnxConfig",
    "OnnxHandDetector",
    "letterbox",
    "decode_yolo",
    "unletterbox_boxes",
    "non_max_suppression",
]

INSTALL_HINT = "Install the hand detector venv with `make setup-hands` or `bash tools/setup-venv.sh`"
BACKENDS = ("mediapipe", "onnx")

# MediaPipe Hands landmark indices: 0 wrist; 5, 9, 13, 17 the index..little finger MCP joints.
PALM_LANDMARKS = (0, 5, 9, 13, 17)
N_LANDMARKS = 21


class BackendUnavailable(ImportError):
    """An optional backend's Python packages are missing; ``str(err)`` says what to install."""


@dataclass(frozen=True)
class Hand:
    """One hand seen in one image.

    Attributes:
        box: (4,) u_min v_min u_max v_max [px].
        center: (2,) hand centre (u, v) [px] used by Eq. 11.
        score: detector confidence 0..1.
        backend: name of the backend that found it.
    """

    box: np.ndarray
    center: np.ndarray
    score: float
    backend: str = ""

    def __post_init__(self):
        box = check_finite_array(self.box, "box", shape=(4,))
        if box[0] > box[2] or box[1] > box[3]:
            raise ValueError(f"box must be u_min v_min u_max v_max with min <= max, got {box}")
        center = check_finite_array(self.center, "center", shape=(2,))
        score = check_finite_scalar(self.score, "score")
        if not 0.0 <= score <= 1.0:
            raise ValueError(f"score must be in [0, 1], got {score}")
        object.__setattr__(self, "box", box)
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "score", score)

    def contains(self, uv) -> bool:
        """True when pixel ``uv`` (u, v) lies inside the box (edges included)."""
        u, v = check_finite_array(uv, "uv", shape=(2,))
        return bool(self.box[0] <= u <= self.box[2] and self.box[1] <= v <= self.box[3])


def check_bgr_image(image, name: str = "image") -> np.ndarray:
    """Return ``image`` after checking it is an 8-bit HxWx3 BGR array with both sides > 0.

    Raises:
        ValueError: not a numpy array, not uint8, wrong number of channels, or empty.
    """
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{name} must be a numpy array (H, W, 3) uint8 BGR, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ValueError(f"{name} must be uint8 BGR, got dtype {image.dtype}")
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"{name} must have shape (H, W, 3), got {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"{name} must not be empty, got {image.shape}")
    return image


class HandDetector(abc.ABC):
    """One hand detection backend: :meth:`detect` maps a BGR image to the hands in it."""

    backend = ""

    def detect(self, bgr, regions: Optional[Sequence["SearchRegion"]] = None) -> List[Hand]:
        """Hands in ``bgr`` (H, W, 3) uint8, best score first; [] when there is none.

        Args:
            regions: optional :class:`SearchRegion` s of this image where a hand matters (the
                targets' Eq. 11 boxes with their pixel scale). A backend may look closer there
                (the mediapipe backend runs hand-sized windows along each); hands elsewhere are
                reported when the backend finds them.
        Raises:
            ValueError: the image is not an 8-bit 3-channel array, or a region is not a
                SearchRegion.
        """
        image = check_bgr_image(bgr, "bgr")
        regions = list(regions or [])
        bad = [type(r).__name__ for r in regions if not isinstance(r, SearchRegion)]
        if bad:
            raise ValueError(f"regions must be SearchRegion records, got {bad[0]}")
        hands = self._detect(image, regions) if regions else self._detect(image)
        return sorted(hands, key=lambda h: -h.score)

    @abc.abstractmethod
    def _detect(self, bgr: np.ndarray, regions: Optional[List["SearchRegion"]] = None) -> List[Hand]:
        """Backend work on a validated image; ``regions`` a non-empty list or None."""

    def close(self) -> None:
        """Release the backend's resources (models, graphs); detect() must not be called after."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass(frozen=True)
class SearchRegion:
    """Where a hand matters in one image: an object's Eq. 11 box and the image scale there.

    Attributes:
        box: u_min v_min u_max v_max [px] (max >= min: the box of two marker centres on a level
            line has no height).
        px_per_m: image pixels per metre at the object's depth (fx / Z): how big a hand over
            it looks.
    """

    box: Tuple[float, float, float, float]
    px_per_m: float

    def __post_init__(self):
        box = check_finite_array(self.box, "box", shape=(4,))
        if box[2] < box[0] or box[3] < box[1]:
            raise ValueError(f"box must be u_min v_min u_max v_max with max >= min, got {box.tolist()}")
        object.__setattr__(self, "box", tuple(float(v) for v in box))
        object.__setattr__(self, "px_per_m", float(check_positive(self.px_per_m, "px_per_m")))

    @classmethod
    def from_marker_centres(cls, box, distance_m: float) -> "SearchRegion":
        """The region of a two-marker object: ``box`` spans the two marker centres, which are
        ``distance_m`` apart on the object (a plane facing the camera), so the box diagonal
        gives the scale. Raises ValueError for a distance <= 0 or a box of no extent."""
        box = check_finite_array(box, "box", shape=(4,))
        distance_m = check_positive(distance_m, "distance_m")
        diagonal = float(np.hypot(box[2] - box[0], box[3] - box[1]))
        if diagonal <= 0.0:
            raise ValueError("the marker centres coincide in the image: no scale")
        return cls(tuple(box), diagonal / distance_m)


def regions_from_marker_centres(boxes, distances_m) -> List[SearchRegion]:
    """One :class:`SearchRegion` per object whose Eq. 11 box (of its two marker centres) and
    centre distance [m] give a scale; objects without one (coinciding centres, distance <= 0)
    are left out."""
    out = []
    for box, distance in zip(boxes, distances_m):
        try:
            out.append(SearchRegion.from_marker_centres(box, distance))
        except ValueError:
            continue
    return out


def selection_pending(n_targets: int, selected: int) -> bool:
    """True when Eq. 11 still has to choose: more than one target and none selected (-1)."""
    return int(n_targets) > 1 and int(selected) < 0


# ---------------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------------

def _config_from_mapping(cls, values: Optional[Mapping], section: str):
    """Build dataclass ``cls`` from ``values``; unknown keys raise ValueError (catches typos)."""
    values = dict(values or {})
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown key(s) in hand detector section '{section}': {', '.join(unknown)}; "
                         f"known: {', '.join(sorted(known))}")
    return cls(**values)


def make_hand_detector(config: Mapping) -> HandDetector:
    """Build the backend named by ``config['backend']`` from its section ``config[<backend>]``.

    ``config`` is the ``hand_detector`` mapping of config/hands.yaml, e.g.
    ``{"backend": "onnx", "onnx": {"weights": "hand.onnx"}}``; other top-level keys (the node's
    rate and switches) are ignored here.

    Raises:
        ValueError: unknown backend, unknown or bad keys in its section.
        BackendUnavailable: the backend's packages are not installed (message says how).
    """
    if not isinstance(config, Mapping):
        raise ValueError(f"hand detector config must be a mapping, got {type(config).__name__}")
    backend = config.get("backend", "mediapipe")
    if backend not in BACKENDS:
        raise ValueError(f"hand detector backend must be one of {BACKENDS}, got {backend!r}")
    section = config.get(backend) or {}
    if not isinstance(section, Mapping):
        raise ValueError(f"hand detector section '{backend}' must be a mapping, got {type(section).__name__}")
    if backend == "mediapipe":
        return MediapipeHandDetector(_config_from_mapping(MediapipeConfig, section, backend))
    return OnnxHandDetector(_config_from_mapping(OnnxConfig, section, backend))


# ---------------------------------------------------------------------------------------------
# Optional imports from the project venv
# ---------------------------------------------------------------------------------------------

def project_venv_site_packages() -> Optional[Path]:
    """site-packages of the project venv for the running Python version, or None when absent.

    The venv is $DUALGRASP_VENV when set (only that one: setting it to a missing path disables
    the fallback), else $DUALGRASP_ROOT/.venv or the .venv beside this source tree."""
    if os.environ.get("DUALGRASP_VENV"):
        candidates = [Path(os.environ["DUALGRASP_VENV"])]
    else:
        candidates = [Path(os.environ["DUALGRASP_ROOT"]) / ".venv"] if os.environ.get("DUALGRASP_ROOT") else []
        candidates.append(Path(__file__).resolve().parents[2] / ".venv")
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    for venv in candidates:
        site = venv / "lib" / version / "site-packages"
        if site.is_dir():
            return site
    return None


#: The legacy MediaPipe Hands solution the mediapipe backend runs.
MEDIAPIPE_HANDS_MODULE = "mediapipe.python.solutions.hands"


def mediapipe_available() -> bool:
    """Whether the mediapipe backend can be imported (system or project venv)."""
    try:
        import_optional(MEDIAPIPE_HANDS_MODULE, "mediapipe backend")
        return True
    except BackendUnavailable:
        return False


def import_optional(module: str, what: str):
    """Import ``module``; if missing, retry with the project venv's site-packages first on sys.path.

    The venv's packages go first because they are the pinned ones (mediapipe needs protobuf
    4.25, newer than Debian's). Raises :class:`BackendUnavailable` naming ``what`` and the fix.
    """
    try:
        return importlib.import_module(module)
    except ImportError as first:
        site = project_venv_site_packages()
        if site is not None and str(site) not in sys.path:
            sys.path.insert(0, str(site))
            importlib.invalidate_caches()
            try:
                return importlib.import_module(module)
            except ImportError as second:
                first = second
        where = f" (looked in {site})" if site is not None else ""
        raise BackendUnavailable(
            f"{what} needs the Python module '{module}', which is not importable{where}: "
            f"{first}. {INSTALL_HINT}") from first


# ---------------------------------------------------------------------------------------------
# MediaPipe backend
# ---------------------------------------------------------------------------------------------

TILES_WHEN = ("always", "no_hand", "no_regions")


@dataclass(frozen=True)
class MediapipeConfig:
    """Settings of the mediapipe backend (config/hands.yaml, section ``mediapipe``).

    Attributes:
        model_complexity: 0 (lite) or 1 (full) palm detector and landmark models. The lite
            pair finds small hands (100-145 px, 0.5-0.7 m) in the simulated camera's images
            far more often than the full pair (bench/results/hands.md), and is faster.
        max_num_hands: most hands reported per image (per tile when tiling).
        min_detection_confidence: palm detector threshold 0..1 (0.4: more small hands, no
            false hand on the benchmark's empty tables).
        min_tracking_confidence: landmark presence threshold 0..1 (tracking mode).
        static_image_mode: True runs the palm detector on every image (independent frames, as
            Eq. 11's frame counting wants at a low rate); False tracks between frames.
        box_margin: margin added on each side of the landmarks' extent, as a fraction of the
            extent (fingertip landmarks sit inside the finger's end; the wrist landmark at its
            centre).
        center: "palm" (mean of wrist and MCP landmarks) or "box" (box centre).
        tiles: (rows, cols) of overlapping windows run after the full frame, or a list of such
            grids run one after the other (several scales: each grid misses hands at some
            positions and backgrounds that another finds; stored as a tuple of grids). The palm detector
            sees the whole image scaled to 192 px, so a small hand in a 1280x800 frame (about
            100 px at 0.7 m) is found far more often in 2x3 tiles (each ~557x485 px), at about
            7x the time of the full frame alone (bench/results/hands.md). A hand
            whose centre is inside a hand already found (or whose box overlaps it by more than
            ``merge_iou``) is the same hand; whole views of a hand win over views that a tile
            cuts at an inner edge.
        tile_overlap: overlap of neighbouring tiles as a fraction of a tile (0..0.9).
        tiles_when: "always"; "no_hand": tiles only when the full frame and the region windows
            found no hand (a hand over an object then costs the region windows only, a hand
            elsewhere is still found; a second, small hand beside a found one is missed);
            "no_regions": tiles only when detect() is given no regions (hands away from every
            object are then not searched).
        merge_iou: IoU above which two boxes from different windows are one hand.
        regions: True runs hand-sized windows along each region given to detect() (the
            targets' Eq. 11 boxes). The palm detector's hit rate depends on the hand's size in
            its 192 px input: over an orange (skin-like) bar a 144 px hand is found in square
            windows 1.2-1.5x its length wherever it sits in them, and in hardly any window
            of 1.7x or more, which is all that fixed tiles give (bench/results/hands.md).
            The region's scale (px per m) sets the expected hand length.
        hand_length: expected hand length, wrist to fingertip [m].
        region_scales: window sides as multiples of the expected hand length in pixels; one
            set of windows per scale (a hand held above the object looks bigger).
        region_stride: spacing of the windows along a region, as a fraction of their side: a
            hand centre anywhere in the region is within stride / 2 of a window's centre.
        region_margin: the region box grown by this on each side before it is covered [px]
            (the selection's box margin).
    """

    model_complexity: int = 0
    max_num_hands: int = 2
    min_detection_confidence: float = 0.4
    min_tracking_confidence: float = 0.5
    static_image_mode: bool = True
    box_margin: float = 0.1
    center: str = "palm"
    tiles: Tuple = ((2, 3), (3, 4))
    tile_overlap: float = 0.35
    tiles_when: str = "no_hand"
    merge_iou: float = 0.3
    regions: bool = True
    hand_length: float = 0.18
    region_scales: Tuple = (1.1, 1.5, 2.0)
    region_stride: float = 0.5
    region_margin: float = 30.0

    def __post_init__(self):
        if self.model_complexity not in (0, 1):
            raise ValueError(f"model_complexity must be 0 or 1, got {self.model_complexity!r}")
        if int(self.max_num_hands) < 1:
            raise ValueError(f"max_num_hands must be >= 1, got {self.max_num_hands!r}")
        for name in ("min_detection_confidence", "min_tracking_confidence", "merge_iou"):
            value = check_finite_scalar(getattr(self, name), name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if check_finite_scalar(self.box_margin, "box_margin") < 0.0:
            raise ValueError(f"box_margin must be >= 0, got {self.box_margin}")
        if self.center not in ("palm", "box"):
            raise ValueError(f"center must be 'palm' or 'box', got {self.center!r}")
        object.__setattr__(self, "tiles", tile_grids(self.tiles))
        if self.tiles_when not in TILES_WHEN:
            raise ValueError(f"tiles_when must be one of {TILES_WHEN}, got {self.tiles_when!r}")
        if check_finite_scalar(self.region_margin, "region_margin") < 0.0:
            raise ValueError(f"region_margin must be >= 0 px, got {self.region_margin}")
        check_positive(self.hand_length, "hand_length")
        scales = np.atleast_1d(check_finite_array(self.region_scales, "region_scales", allow_empty=False))
        if scales.ndim != 1 or np.any(scales <= 0):
            raise ValueError(f"region_scales must be a list of numbers > 0, got {self.region_scales!r}")
        object.__setattr__(self, "region_scales", tuple(float(v) for v in scales))
        stride = check_finite_scalar(self.region_stride, "region_stride")
        if not 0.0 < stride <= 1.0:
            raise ValueError(f"region_stride must be in (0, 1], got {stride}")
        overlap = check_finite_scalar(self.tile_overlap, "tile_overlap")
        if not 0.0 <= overlap <= 0.9:
            raise ValueError(f"tile_overlap must be in [0, 0.9], got {overlap}")


def landmarks_box(points, margin: float, width: int, height: int) -> np.ndarray:
    """Box u_min v_min u_max v_max [px] of landmark pixels ``points`` (N, 2), grown by ``margin``
    times its extent on each side and clipped to the image ``width`` x ``height``."""
    pts = check_finite_array(points, "points", shape=(None, 2), allow_empty=False)
    margin = check_finite_scalar(margin, "margin")
    if margin < 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    width, height = check_positive(width, "width"), check_positive(height, "height")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    grow = margin * (hi - lo)
    lo = np.clip(lo - grow, 0.0, [width - 1.0, height - 1.0])
    hi = np.clip(hi + grow, 0.0, [width - 1.0, height - 1.0])
    return np.array([lo[0], lo[1], hi[0], hi[1]])


def palm_center(points) -> np.ndarray:
    """Palm centre (u, v) [px]: mean of the wrist and the four MCP landmarks of 21 ``points``."""
    pts = check_finite_array(points, "points", shape=(N_LANDMARKS, 2))
    return pts[list(PALM_LANDMARKS)].mean(axis=0)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boxes u_min v_min u_max v_max."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    if w <= 0 or h <= 0:
        return 0.0
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - w * h
    return float(w * h / union) if union > 0 else 0.0


def _cut_by_inner_edge(points: np.ndarray, window, width: int, height: int, edge_px: float = 2.0) -> bool:
    """True when landmarks reach a side of ``window`` that is not a side of the image."""
    x0, y0, x1, y1 = window
    lo, hi = points.min(axis=0), points.max(axis=0)
    return bool((x0 > 0 and lo[0] < x0 + edge_px) or (y0 > 0 and lo[1] < y0 + edge_px)
                or (x1 < width and hi[0] > x1 - edge_px) or (y1 < height and hi[1] > y1 - edge_px))


def tile_grids(tiles) -> Tuple[Tuple[int, int], ...]:
    """``tiles`` as a tuple of (rows, cols) grids: one grid ``[r, c]`` or a list of grids
    ``[[r1, c1], [r2, c2]]``. Raises ValueError unless every grid has rows, cols >= 1."""
    try:
        grids = [tiles] if len(tiles) == 2 and all(np.isscalar(t) for t in tiles) else list(tiles)
        out = tuple((int(g[0]), int(g[1])) for g in grids if len(g) == 2)
        ok = len(out) == len(grids) and len(out) >= 1 and all(min(g) >= 1 for g in out)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"tiles must be (rows, cols) >= 1 or a list of such grids, got {tiles!r}")
    return out


def tile_windows(width: int, height: int, rows: int, cols: int, overlap: float) -> List[Tuple[int, int, int, int]]:
    """Windows (x0, y0, x1, y1) [px, end exclusive] of a rows x cols grid covering the image, each
    neighbour pair overlapping by ``overlap`` of a window's size."""
    width, height = int(check_positive(width, "width")), int(check_positive(height, "height"))
    rows, cols = int(check_positive(rows, "rows")), int(check_positive(cols, "cols"))
    overlap = check_finite_scalar(overlap, "overlap")
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f"overlap must be in [0, 1), got {overlap}")

    def spans(size: int, n: int) -> List[Tuple[int, int]]:
        if n == 1:
            return [(0, size)]
        # n windows of length L with step L * (1 - overlap) cover size exactly.
        length = size / (n - (n - 1) * overlap)
        step = length * (1.0 - overlap)
        return [(int(round(i * step)), min(size, int(round(i * step + length)))) for i in range(n)]

    return [(x0, y0, x1, y1) for (y0, y1) in spans(height, rows) for (x0, x1) in spans(width, cols)]


def region_windows(region: SearchRegion, width: int, height: int, hand_length_m: float,
                   scales=(1.2,), stride: float = 0.5, margin: float = 0.0) -> List[Tuple[int, int, int, int]]:
    """Square windows (x0, y0, x1, y1) [px, end exclusive] covering ``region`` with hand-sized views.

    For each scale, the side is scale x the expected hand length (``hand_length_m`` x the
    region's px per m); the region box grown by ``margin`` [px] is cut into the fewest equal
    cells no longer than ``stride`` x side, and a window is centred on each cell (moved inside
    the image, cut to it where the image is smaller).
    """
    width, height = int(check_positive(width, "width")), int(check_positive(height, "height"))
    hand_px = check_positive(hand_length_m, "hand_length_m") * region.px_per_m
    margin = check_finite_scalar(margin, "margin")
    if margin < 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    u0, v0, u1, v1 = np.array(region.box) + [-margin, -margin, margin, margin]

    def centres(lo: float, hi: float, step: float) -> np.ndarray:
        n = max(1, int(np.ceil((hi - lo) / step - 1e-9)))
        return lo + (np.arange(n) + 0.5) * (hi - lo) / n

    def span(centre: float, side: float, size: int) -> Tuple[int, int]:
        side = min(side, size)
        lo = int(round(min(max(centre - side / 2.0, 0.0), size - side)))
        return lo, min(size, lo + int(round(side)))

    out: List[Tuple[int, int, int, int]] = []
    for scale in scales:
        side = max(2.0, check_positive(scale, "scale") * hand_px)
        step = check_positive(stride, "stride") * side
        for cv in centres(v0, v1, step):
            for cu in centres(u0, u1, step):
                (x0, x1), (y0, y1) = span(cu, side, width), span(cv, side, height)
                if x1 - x0 >= 2 and y1 - y0 >= 2 and (x0, y0, x1, y1) not in out:
                    out.append((x0, y0, x1, y1))
    return out


class MediapipeHandDetector(HandDetector):
    """MediaPipe Hands (legacy solutions API, mediapipe 0.10.21) on CPU.

    Raises:
        BackendUnavailable: mediapipe (with its solutions module) is not installed.
    """

    backend = "mediapipe"

    def __init__(self, config: Optional[MediapipeConfig] = None):
        self.config = config or MediapipeConfig()
        mp_hands = import_optional(MEDIAPIPE_HANDS_MODULE, "the mediapipe hand detector backend")
        self._make_solution = lambda: mp_hands.Hands(
            static_image_mode=bool(self.config.static_image_mode),
            max_num_hands=int(self.config.max_num_hands),
            model_complexity=int(self.config.model_complexity),
            min_detection_confidence=float(self.config.min_detection_confidence),
            min_tracking_confidence=float(self.config.min_tracking_confidence))
        # One solution graph per window slot: in tracking mode each keeps its own previous landmarks.
        self._solutions: Dict[object, object] = {}

    def _solution(self, key):
        if key not in self._solutions:
            self._solutions[key] = self._make_solution()
        return self._solutions[key]

    def _tile_windows(self, width: int, height: int) -> List[Tuple[int, int, int, int]]:
        return [w for rows, cols in self.config.tiles if (rows, cols) != (1, 1)
                for w in tile_windows(width, height, rows, cols, self.config.tile_overlap)]

    def _detect(self, bgr: np.ndarray, regions: Optional[List[SearchRegion]] = None) -> List[Hand]:
        height, width = bgr.shape[:2]
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        cfg = self.config
        full_frame = self._hands_from("frame", rgb, (0, 0, width, height), width, height)
        # Graph keys: one MediaPipe graph per window slot, so that tracking mode follows a hand
        # from frame to frame within the same window (regions in image order, left first).
        candidates = list(full_frame)
        region_views: List[Tuple[object, Tuple[int, int, int, int]]] = []
        if cfg.regions and regions:
            for k, region in enumerate(sorted(regions, key=lambda r: (r.box[0] + r.box[2], r.box[1] + r.box[3]))):
                views = region_windows(region, width, height, cfg.hand_length, cfg.region_scales,
                                       cfg.region_stride, cfg.region_margin)
                region_views += [(("region", k, j), w) for j, w in enumerate(views)]
        candidates += [c for key, window in region_views for c in self._hands_from(key, rgb, window, width, height)]
        run_tiles = (cfg.tiles_when == "always" or (cfg.tiles_when == "no_hand" and not candidates)
                     or (cfg.tiles_when == "no_regions" and not region_views))
        if run_tiles:
            candidates += [c for k, window in enumerate(self._tile_windows(width, height))
                           for c in self._hands_from(("tile", k), rgb, window, width, height)]
        if len(candidates) == len(full_frame):
            return [hand for hand, _ in full_frame]
        # Whole views first (the full frame's, in window order): a hand that a tile cuts at an
        # inner edge counts only where no other window saw it (MediaPipe extrapolates
        # landmarks past a window's edge, so even a cut view gives a plausible box).
        candidates.sort(key=lambda c: c[1])
        hands: List[Hand] = []
        for hand, _ in candidates:
            if not any(h.contains(hand.center) or _iou(h.box, hand.box) > self.config.merge_iou for h in hands):
                hands.append(hand)
        return hands

    def _hands_from(self, key, rgb: np.ndarray, window, width: int, height: int) -> List[Tuple[Hand, bool]]:
        """(hand, cut by an inner window edge) for each hand MediaPipe finds in ``window``."""
        out = []
        for pts, score in self._hands_in_window(key, rgb, window):
            box = landmarks_box(pts, self.config.box_margin, width, height)
            center = palm_center(pts) if self.config.center == "palm" else (box[:2] + box[2:]) / 2.0
            center = np.clip(center, 0.0, [width - 1.0, height - 1.0])
            out.append((Hand(box, center, score, self.backend), _cut_by_inner_edge(pts, window, width, height)))
        return out

    def _hands_in_window(self, key, rgb: np.ndarray, window: Tuple[int, int, int, int]):
        """(landmark pixels (21, 2) in full-image px, score) of each hand MediaPipe finds in
        ``window`` (x0, y0, x1, y1) of ``rgb``."""
        x0, y0, x1, y1 = window
        tile = np.ascontiguousarray(rgb[y0:y1, x0:x1])
        result = self._solution(key).process(tile)
        handedness = result.multi_handedness or []
        for k, landmarks in enumerate(result.multi_hand_landmarks or []):
            # Landmarks are normalised to the window: x by its width, y by its height.
            pts = np.array([[lm.x * (x1 - x0) + x0, lm.y * (y1 - y0) + y0] for lm in landmarks.landmark])
            # The legacy API exposes no presence score for a reported hand (those below
            # min_tracking_confidence are already dropped); its handedness confidence is the one
            # score it gives.
            score = handedness[k].classification[0].score if k < len(handedness) else 1.0
            yield pts, float(np.clip(score, 0.0, 1.0))

    def close(self) -> None:
        for solution in self._solutions.values():
            solution.close()
        self._solutions.clear()


# ---------------------------------------------------------------------------------------------
# ONNX (YOLOv5 format) backend
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class OnnxConfig:
    """Settings of the onnx backend (config/hands.yaml, section ``onnx``).

    Attributes:
        weights: path of the YOLOv5-format .onnx file (not shipped; e.g. the paper's hand weights
            exported with yolov5's export.py). A relative path is taken from the current directory.
        input_width, input_height: network input size [px] (the export's --img size).
        score_threshold: minimum objectness x class score 0..1.
        nms_iou: IoU above which the lower-scored of two boxes is suppressed.
        hand_class: class index that means "hand", or -1 for the best class of each box.
        max_detections: most hands reported per image.
        pad_value: grey level of the letterbox padding (YOLOv5 uses 114).
    """

    weights: str = ""
    input_width: int = 640
    input_height: int = 640
    score_threshold: float = 0.4
    nms_iou: float = 0.45
    hand_class: int = -1
    max_detections: int = 10
    pad_value: int = 114

    def __post_init__(self):
        if not self.weights:
            raise ValueError("onnx backend needs 'weights': the path of a YOLOv5-format .onnx file")
        for name in ("input_width", "input_height", "max_detections"):
            if int(check_positive(getattr(self, name), name)) != getattr(self, name):
                raise ValueError(f"{name} must be a positive integer, got {getattr(self, name)!r}")
        for name in ("score_threshold", "nms_iou"):
            value = check_finite_scalar(getattr(self, name), name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if int(self.hand_class) < -1:
            raise ValueError(f"hand_class must be -1 (best class) or a class index, got {self.hand_class}")
        if not 0 <= int(self.pad_value) <= 255:
            raise ValueError(f"pad_value must be in 0..255, got {self.pad_value}")


def letterbox(image, size: Tuple[int, int], pad_value: int = 114) -> Tuple[np.ndarray, float, Tuple[int, int]]:
    """Resize ``image`` keeping its aspect ratio to fit ``size`` = (width, height) [px] and pad it
    with ``pad_value`` to exactly that size, the image centred.

    Returns:
        (out, scale, (pad_x, pad_y)): a pixel (u, v) of ``image`` lands at
        (u * scale + pad_x, v * scale + pad_y) in ``out`` (to within half a pixel of rounding).
    """
    if not isinstance(image, np.ndarray) or image.ndim not in (2, 3) or min(image.shape[:2]) == 0:
        raise ValueError(f"image must be a non-empty (H, W[, C]) array, got "
                         f"{getattr(image, 'shape', type(image).__name__)}")
    out_w, out_h = (int(check_positive(s, "size")) for s in size)
    height, width = image.shape[:2]
    scale = min(out_w / width, out_h / height)
    new_w, new_h = max(1, int(round(width * scale))), max(1, int(round(height * scale)))
    interpolation = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
    resized = image
    if (new_w, new_h) != (width, height):
        resized = cv2.resize(image, (new_w, new_h), interpolation=interpolation)
    pad_x, pad_y = (out_w - new_w) // 2, (out_h - new_h) // 2
    out = cv2.copyMakeBorder(resized, pad_y, out_h - new_h - pad_y, pad_x, out_w - new_w - pad_x,
                             cv2.BORDER_CONSTANT, value=(pad_value,) * 3)
    return out, scale, (pad_x, pad_y)


def decode_yolo(output, score_threshold: float, hand_class: int = -1) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Candidate boxes of a YOLOv5 output (1, N, 5 + nc) or (N, 5 + nc) rows (cx, cy, w, h, obj,
    class scores...) in network-input pixels.

    The score of a row is objectness x the class score (of ``hand_class``, or the best class
    when it is -1); rows scoring below ``score_threshold`` are dropped.

    Returns:
        (boxes (M, 4) u_min v_min u_max v_max [input px], scores (M,), classes (M,) int).
    """
    out = check_finite_array(output, "output")
    if out.ndim == 3 and out.shape[0] == 1:
        out = out[0]
    if out.ndim != 2 or out.shape[1] < 6:
        raise ValueError(f"YOLO output must have shape (1, N, 5 + nc) with nc >= 1, got {np.shape(output)}")
    threshold = check_finite_scalar(score_threshold, "score_threshold")
    nc = out.shape[1] - 5
    hand_class = int(hand_class)
    if not -1 <= hand_class < nc:
        raise ValueError(f"hand_class must be -1 or in 0..{nc - 1} for this model, got {hand_class}")
    class_scores = out[:, 5:]
    classes = np.argmax(class_scores, axis=1) if hand_class < 0 else np.full(len(out), hand_class)
    scores = out[:, 4] * class_scores[np.arange(len(out)), classes]
    keep = scores >= threshold
    cx, cy, w, h = (out[keep, i] for i in range(4))
    boxes = np.stack([cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0], axis=1)
    return boxes.reshape(-1, 4), scores[keep], classes[keep].astype(int)


def unletterbox_boxes(boxes, scale: float, pad: Tuple[float, float], width: int, height: int) -> np.ndarray:
    """Map boxes (N, 4) from letterboxed input pixels back to the original ``width`` x ``height``
    image [px] (inverse of :func:`letterbox`), clipped to the image."""
    b = check_finite_array(boxes, "boxes", shape=(None, 4))
    scale = check_positive(scale, "scale")
    pad_x, pad_y = (check_finite_scalar(p, "pad") for p in pad)
    width, height = check_positive(width, "width"), check_positive(height, "height")
    out = (b - [pad_x, pad_y, pad_x, pad_y]) / scale
    return np.clip(out, 0.0, [width - 1.0, height - 1.0, width - 1.0, height - 1.0])


def non_max_suppression(boxes, scores, score_threshold: float, iou_threshold: float,
                        max_detections: int = 0) -> List[int]:
    """Indices of the boxes (N, 4) u_min v_min u_max v_max kept by OpenCV's NMS (cv2.dnn.NMSBoxes),
    best score first; at most ``max_detections`` when it is > 0."""
    b = check_finite_array(boxes, "boxes", shape=(None, 4))
    s = check_finite_array(scores, "scores", shape=(len(b),))
    if len(b) == 0:
        return []
    xywh = np.column_stack([b[:, 0], b[:, 1], b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]])
    keep = cv2.dnn.NMSBoxes(xywh.tolist(), s.tolist(), float(score_threshold), float(iou_threshold))
    keep = sorted((int(i) for i in np.asarray(keep).reshape(-1)), key=lambda i: -s[i])
    return keep[:max_detections] if max_detections > 0 else keep


class OnnxHandDetector(HandDetector):
    """A YOLOv5-format hand detector (.onnx) run with OpenCV DNN on the CPU.

    The centre of each hand is its box centre (a YOLO box has no landmarks).

    Raises:
        ValueError: the weights file is missing or OpenCV cannot read it.
    """

    backend = "onnx"

    def __init__(self, config: OnnxConfig):
        self.config = config
        path = Path(config.weights).expanduser()
        if not path.is_file():
            raise ValueError(f"onnx hand detector weights not found: {path}")
        try:
            self._net = cv2.dnn.readNetFromONNX(str(path))
        except cv2.error as exc:
            raise ValueError(f"OpenCV DNN cannot read the ONNX model {path}: {exc}") from None
        self._net.setPreferableBackend(cv2.dnn.DNN_BACKEND_OPENCV)
        self._net.setPreferableTarget(cv2.dnn.DNN_TARGET_CPU)

    def raw_output(self, bgr) -> Tuple[np.ndarray, float, Tuple[int, int]]:
        """The network's output for ``bgr`` with the letterbox scale and padding used."""
        image = check_bgr_image(bgr, "bgr")
        size = (self.config.input_width, self.config.input_height)
        boxed, scale, pad = letterbox(image, size, self.config.pad_value)
        # YOLOv5 input: RGB, 0..1, NCHW.
        blob = cv2.dnn.blobFromImage(boxed, scalefactor=1.0 / 255.0, size=size, swapRB=True, crop=False)
        self._net.setInput(blob)
        return self._net.forward(), scale, pad

    def _detect(self, bgr: np.ndarray, regions: Optional[List[SearchRegion]] = None) -> List[Hand]:
        # regions are not used: the network sees the whole letterboxed frame once
        height, width = bgr.shape[:2]
        output, scale, pad = self.raw_output(bgr)
        boxes, scores, _ = decode_yolo(output, self.config.score_threshold, self.config.hand_class)
        boxes = unletterbox_boxes(boxes, scale, pad, width, height)
        keep = non_max_suppression(boxes, scores, self.config.score_threshold, self.config.nms_iou,
                                   self.config.max_detections)
        return [Hand(boxes[i], (boxes[i, :2] + boxes[i, 2:]) / 2.0, float(np.clip(scores[i], 0.0, 1.0)), self.backend)
                for i in keep]
