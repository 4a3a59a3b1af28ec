"""Grasp targets from markers, paper section 3.3: pairing, left/right assignment, Eq. 11 (pure).

* :func:`pair_markers`: the paper's rule (ids in ascending order, two consecutive markers from the
  first one form one object; an unpaired extra marker is ignored), or explicit
  :class:`ObjectDefinition`s from config/markers.yaml ``objects:`` which override it. With grasp
  points and an object width, pairs whose 3-D distance does not match the width are rejected, and
  when an id could pair with several others the width-consistent pairing is chosen: an
  interference marker (paper Table 2, NL3) is left out instead of breaking the object.
* :func:`assign_left_right`: by base y (left arm gets the larger y; independent of how the camera
  is turned; default) or by the paper's pixel rule (the right arm's u is the smaller one).
* :func:`pixel_box` and :class:`HandSelector`: Eq. 11, the object whose pixel box holds the hand
  centre for k consecutive frames (k = 3 in the paper); a single object is T_1 immediately.
* :class:`SelectionTracker`: Eq. 11 on two streams (targets at the camera rate, hands at the
  detector's lower rate): objects are known by their marker ids, so the selection survives a
  target that is missing from one frame and is reported as an index into each new target list.

Units: base positions [m], pixels [px], stamps and ages [s].
"""
from __future__ import annotations

import inspect
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from dualgrasp.validation import as_points2d, as_points3d, check_finite_array, check_finite_scalar, check_positive

__all__ = [
    "ObjectDefinition",
    "objects_from_config",
    "MarkerPair",
    "Pairing",
    "pair_markers",
    "assign_left_right",
    "ASSIGN_MODES",
    "pixel_box",
    "HandSelector",
    "SelectionTracker",
]

ASSIGN_MODES = ("base_y", "pixel")

#: Above this many markers the exhaustive width-consistent pairing search is not attempted.
MAX_MARKERS_FOR_SEARCH = 16


@dataclass(frozen=True)
class ObjectDefinition:
    """One object of config/markers.yaml ``objects:``.

    Attributes:
        name: object name.
        marker_ids: the two marker ids; with ``ordered`` they are [left-end id, right-end id] of
            the object as printed (its x axis runs from the first to the second), else unordered.
        width: distance between the two grasp points (marker centres) [m].
        ordered: whether marker_ids is [left end, right end].
    """

    name: str
    marker_ids: Tuple[int, int]
    width: float
    ordered: bool = False

    def __post_init__(self):
        ids = tuple(int(i) for i in self.marker_ids)
        if len(ids) != 2 or ids[0] == ids[1]:
            raise ValueError(f"object {self.name!r}: marker_ids must be two different ids, "
                             f"got {list(self.marker_ids)}")
        object.__setattr__(self, "marker_ids", ids)
        object.__setattr__(self, "width", check_positive(self.width, f"object {self.name!r} width"))


def objects_from_config(entries) -> List[ObjectDefinition]:
    """Object definitions from the YAML list ``objects:`` of config/markers.yaml.

    Each entry: ``name``, ``width`` [m], and either ``marker_ids: [left_end, right_end]``
    (ordered) or ``markers: [a, b]`` (unordered pair). An id may belong to one object only.

    Raises:
        ValueError: a malformed entry or an id used by two objects.
    """
    if entries is None:
        return []
    if not isinstance(entries, Sequence) or isinstance(entries, (str, bytes)):
        raise ValueError(f"objects must be a list, got {type(entries).__name__}")
    out, seen = [], {}
    for k, e in enumerate(entries):
        if not isinstance(e, Mapping):
            raise ValueError(f"objects[{k}] must be a mapping, got {type(e).__name__}")
        name = str(e.get("name", f"object_{k}"))
        if ("marker_ids" in e) == ("markers" in e):
            raise ValueError(f"object {name!r}: give exactly one of marker_ids (ordered) or markers (unordered)")
        if "width" not in e:
            raise ValueError(f"object {name!r}: width [m] is required")
        ordered = "marker_ids" in e
        ids = e["marker_ids"] if ordered else e["markers"]
        if not isinstance(ids, Sequence) or len(ids) != 2:
            raise ValueError(f"object {name!r}: needs exactly two marker ids, got {ids!r}")
        obj = ObjectDefinition(name=name, marker_ids=tuple(ids), width=e["width"], ordered=ordered)
        for i in obj.marker_ids:
            if i in seen:
                raise ValueError(f"marker id {i} is used by objects {seen[i]!r} and {name!r}")
            seen[i] = name
        out.append(obj)
    return out


@dataclass(frozen=True)
class MarkerPair:
    """Two markers that form one object.

    Attributes:
        ids: (a, b) ascending, or (left end, right end) for an ordered definition.
        name: the object definition's name, or "" for ascending-id pairing.
        width: measured 3-D distance of the grasp points [m], NaN when no positions were given.
        width_error: measured minus expected width [m], NaN when unchecked.
    """

    ids: Tuple[int, int]
    name: str = ""
    width: float = float("nan")
    width_error: float = float("nan")


@dataclass
class Pairing:
    """Result of :func:`pair_markers`: the objects, and what was left out and why."""

    pairs: List[MarkerPair] = field(default_factory=list)
    unpaired: List[int] = field(default_factory=list)
    rejected: List[Tuple[Tuple[int, ...], str]] = field(default_factory=list)


def _positions_by_id(ids: List[int], positions) -> Optional[Dict[int, np.ndarray]]:
    if positions is None:
        return None
    if isinstance(positions, Mapping):
        return {int(k): check_finite_array(v, f"positions[{k}]", shape=(3,)) for k, v in positions.items()}
    P = as_points3d(positions, "positions")
    if len(P) != len(ids):
        raise ValueError(f"positions must have one row per id ({len(ids)}), got {len(P)}")
    return {i: p for i, p in zip(ids, P)}


def pair_markers(ids: Iterable[int], positions=None, objects: Optional[Sequence[ObjectDefinition]] = None,
                 width: Optional[float] = None, width_tolerance: float = 0.02) -> Pairing:
    """Group detected markers into objects (two grasp points each).

    Args:
        ids: detected marker ids of one frame (duplicates allowed: they are refused).
        positions: grasp points in base [m]: (N, 3) aligned with ``ids`` or a mapping id -> (3,).
            Needed for the width check; without it pairing uses ids only.
        objects: explicit definitions (override the ascending-id rule). Markers in no
            definition are reported in ``unpaired``.
        width: expected object width [m] for the ascending-id rule (None: no width check, the
            paper's rule exactly).
        width_tolerance: allowed |measured - expected| width [m].
    Returns:
        :class:`Pairing`. Duplicate ids are refused with a reason ("seen twice": which of the
        two is the object's marker cannot be told), so is an object whose width is off.
    Raises:
        ValueError: non-integer ids, bad positions, width/tolerance not positive.
    """
    try:
        id_list = [int(i) for i in ids]
    except (TypeError, ValueError):
        raise ValueError(f"ids must be integers, got {ids!r}") from None
    pos = _positions_by_id(id_list, positions)
    tol = check_positive(width_tolerance, "width_tolerance")
    if width is not None:
        width = check_positive(width, "width")
    result = Pairing()
    counts = Counter(id_list)
    duplicates = sorted(i for i, c in counts.items() if c > 1)
    unique = sorted(i for i, c in counts.items() if c == 1)
    for i in duplicates:
        result.rejected.append(((i,), f"marker id {i} seen {counts[i]} times in one frame: ambiguous"))

    def measured(a, b):
        if pos is None or a not in pos or b not in pos:
            return float("nan")
        return float(np.linalg.norm(pos[a] - pos[b]))

    if objects:
        claimed = set()
        for obj in objects:
            a, b = obj.marker_ids
            claimed.update(obj.marker_ids)
            missing = [i for i in obj.marker_ids if i not in counts]
            if missing:
                result.rejected.append((obj.marker_ids, f"object {obj.name!r}: marker(s) {missing} not seen"))
                continue
            if any(i in duplicates for i in obj.marker_ids):
                result.rejected.append((obj.marker_ids, f"object {obj.name!r}: a marker id is duplicated"))
                continue
            w = measured(a, b)
            err = w - obj.width
            if np.isfinite(err) and abs(err) > tol:
                result.rejected.append((obj.marker_ids, f"object {obj.name!r}: width {w:.3f} m differs from "
                                        f"{obj.width:.3f} m by more than {tol:.3f} m"))
                continue
            ids_out = obj.marker_ids if obj.ordered else tuple(sorted(obj.marker_ids))
            result.pairs.append(MarkerPair(ids=ids_out, name=obj.name, width=w, width_error=err))
        result.unpaired = [i for i in unique if i not in claimed]
        return result

    if width is None or pos is None:
        # The paper's rule: sorted ids, (0, 1), (2, 3), ...; an odd last marker is ignored. A
        # duplicated id keeps its place in the order (so it does not shift the other pairs) but
        # its object is refused.
        distinct = sorted(counts)
        for k in range(0, len(distinct) - 1, 2):
            a, b = distinct[k], distinct[k + 1]
            if a in duplicates or b in duplicates:
                result.rejected.append(((a, b), f"object ({a}, {b}) refused: a marker id is duplicated"))
                continue
            result.pairs.append(MarkerPair(ids=(a, b), width=measured(a, b)))
        if len(distinct) % 2 and distinct[-1] not in duplicates:
            result.unpaired.append(distinct[-1])
        return result

    if len(unique) > MAX_MARKERS_FOR_SEARCH:
        raise ValueError(f"{len(unique)} markers: too many for width-consistent pairing "
                         f"(max {MAX_MARKERS_FOR_SEARCH}); define the objects explicitly")
    pairs, left_out = _width_consistent_pairing(tuple(unique), measured, width, tol)
    for a, b in pairs:
        w = measured(a, b)
        result.pairs.append(MarkerPair(ids=(a, b), width=w, width_error=w - width))
    for i in left_out:
        result.unpaired.append(i)
        result.rejected.append(((i,), f"marker {i} pairs with no other marker at width {width:.3f} +- {tol:.3f} m"))
    return result


def _width_consistent_pairing(ids: Tuple[int, ...], measured, width: float, tol: float):
    """Most width-consistent pairs; ties broken toward the ascending-id rule (pairs of
    neighbours in id order), then toward the smaller total width error."""
    rank = {i: k for k, i in enumerate(ids)}

    @lru_cache(maxsize=None)
    def best(rest: Tuple[int, ...]):
        # -> (score, pairs, left_out); score = (n_pairs, -rank gaps, -width error), larger is better.
        if len(rest) < 2:
            return (0, 0, 0.0), (), rest
        first, others = rest[0], rest[1:]
        s, p, lo = best(others)
        options = [((s[0], s[1], s[2]), p, (first,) + lo)]
        for k, j in enumerate(others):
            err = abs(measured(first, j) - width)
            if not err <= tol:
                continue
            s2, p2, lo2 = best(others[:k] + others[k + 1:])
            gap = rank[j] - rank[first] - 1
            options.append(((s2[0] + 1, s2[1] - gap, s2[2] - err), ((first, j),) + p2, lo2))
        return max(options, key=lambda o: o[0])

    _, pairs, left_out = best(ids)
    return sorted(pairs), sorted(left_out)


def assign_left_right(id_a: int, id_b: int, positions_base=None, pixels=None,
                      assign_by: str = "base_y") -> Tuple[int, int]:
    """Which of two grasp points goes to the left arm and which to the right arm.

    Args:
        id_a, id_b: the two marker ids.
        positions_base: mapping id -> (3,) base position [m] (``base_y``).
        pixels: mapping id -> (2,) centre pixel (u, v) [px] (``pixel``).
        assign_by: ``base_y``: the left arm gets the point with the larger base y (Baxter's y
            points to its left; independent of the camera's roll). ``pixel``: the paper's rule,
            "the pixel coordinate value of the right arm is smaller than the value of the left
            arm" on u: the right arm gets the smaller u (holds only for the paper's camera pose).
    Returns:
        (left_id, right_id).
    Raises:
        ValueError: unknown mode, missing or non-finite data, or a tie (equal y or u).
    """
    if assign_by not in ASSIGN_MODES:
        raise ValueError(f"assign_by must be one of {ASSIGN_MODES}, got {assign_by!r}")
    src, axis, name = (positions_base, 1, "positions_base") if assign_by == "base_y" else (pixels, 0, "pixels")
    if src is None or id_a not in src or id_b not in src:
        raise ValueError(f"assign_by={assign_by} needs {name} for ids {id_a} and {id_b}")
    ca = check_finite_array(src[id_a], f"{name}[{id_a}]").reshape(-1)
    cb = check_finite_array(src[id_b], f"{name}[{id_b}]").reshape(-1)
    if ca[axis] == cb[axis]:
        raise ValueError(f"cannot assign arms: ids {id_a} and {id_b} have the same "
                         f"{'base y' if axis == 1 else 'u'} ({ca[axis]})")
    if assign_by == "base_y":
        return (id_a, id_b) if ca[1] > cb[1] else (id_b, id_a)
    return (id_b, id_a) if ca[0] < cb[0] else (id_a, id_b)


# ---------------------------------------------------------------------------- Eq. 11
def pixel_box(c1, c2, margin: float = 0.0) -> np.ndarray:
    """Eq. 11's box: the rectangle with the two marker centres (u, v) [px] as diagonal corners.

    Returns (u_min, v_min, u_max, v_max), grown by ``margin`` [px] on every side (0 = the paper's
    box; a bar lying along u has a box of almost zero height, so a margin helps in practice).

    Raises:
        ValueError: non-finite centres, negative margin.
    """
    a = check_finite_array(c1, "c1", shape=(2,))
    b = check_finite_array(c2, "c2", shape=(2,))
    m = check_finite_scalar(margin, "margin")
    if m < 0:
        raise ValueError(f"margin must be >= 0, got {m}")
    lo, hi = np.minimum(a, b) - m, np.maximum(a, b) + m
    return np.array([lo[0], lo[1], hi[0], hi[1]])


class HandSelector:
    """Eq. 11: choose the object the operator's hand points at, held for k consecutive frames.

    ``update`` is called once per hand-detector frame. The rule:

    * one object: T_1 is selected immediately (no hand needed);
    * several: the candidate is the object whose box holds the hand centre; it is selected when
      the same candidate is seen in ``k`` consecutive frames. A frame with no hand, a hand over no
      box, or a hand inside two boxes (ambiguous) resets the count; a different candidate restarts
      it at 1;
    * stale frames (``now - stamp > max_age_s``) and frames not newer than the previous one are
      ignored: they neither count nor reset.
    * with ``latch`` the selection holds until :meth:`reset` (the paper determines the object
      once, then grasps).

    ``reason`` tells why the last update selected nothing; ``count`` is the current run length.
    """

    def __init__(self, k: int = 3, max_age_s: float = 0.5, latch: bool = True):
        if isinstance(k, bool) or not float(k).is_integer() or int(k) < 1:
            raise ValueError(f"k must be a positive integer number of frames, got {k!r}")
        self.k = int(k)
        self.max_age_s = check_positive(max_age_s, "max_age_s")
        self.latch = bool(latch)
        self.reset()

    def reset(self) -> None:
        """Forget the candidate, the count and any selection."""
        self.count = 0
        self.candidate: Optional[int] = None
        self.selected: Optional[int] = None
        self.reason = "no frame yet"
        self._last_stamp: Optional[float] = None

    def _miss(self, reason: str) -> Optional[int]:
        self.count, self.candidate, self.reason = 0, None, reason
        return self.selected if self.latch else None

    def update(self, stamp: float, hand_centres, boxes, now: Optional[float] = None) -> Optional[int]:
        """One frame: hand centres (M, 2) [px] (M may be 0), object boxes (N, 4) from
        :func:`pixel_box`, the frame's stamp [s] and optionally the current time [s].

        Returns:
            the selected object index, or None (see ``reason``).
        Raises:
            ValueError: non-finite stamps, malformed centres or boxes.
        """
        stamp = check_finite_scalar(stamp, "stamp")
        hands = as_points2d(hand_centres, "hand_centres")
        B = check_finite_array(boxes, "boxes")
        if B.size == 0:
            B = B.reshape(0, 4)
        if B.ndim == 1 and B.size == 4:
            B = B.reshape(1, 4)
        if B.ndim != 2 or B.shape[1] != 4:
            raise ValueError(f"boxes must have shape (N, 4) (u_min, v_min, u_max, v_max), got {B.shape}")
        if now is not None and check_finite_scalar(now, "now") - stamp > self.max_age_s:
            self.reason = f"hand frame is stale ({now - stamp:.3f} s > {self.max_age_s:.3f} s): ignored"
            return self.selected if self.latch else None
        if self._last_stamp is not None and stamp <= self._last_stamp:
            self.reason = "hand frame not newer than the previous one: ignored"
            return self.selected if self.latch else None
        self._last_stamp = stamp
        if self.latch and self.selected is not None:
            self.reason = "selection latched"
            return self.selected
        if len(B) == 0:
            return self._miss("no objects")
        if len(B) == 1:
            self.selected, self.count, self.candidate, self.reason = 0, self.k, 0, "single object (T_1)"
            return 0
        if len(hands) == 0:
            return self._miss("no hand detected")
        inside = ((hands[:, None, 0] >= B[None, :, 0]) & (hands[:, None, 0] <= B[None, :, 2])
                  & (hands[:, None, 1] >= B[None, :, 1]) & (hands[:, None, 1] <= B[None, :, 3]))
        hit = sorted(set(np.nonzero(inside)[1].tolist()))
        if not hit:
            return self._miss("hand over no object box")
        if len(hit) > 1:
            return self._miss(f"ambiguous: hand inside boxes {hit}")
        idx = hit[0]
        self.count = self.count + 1 if self.candidate == idx else 1
        self.candidate = idx
        if self.count >= self.k:
            self.selected, self.reason = idx, f"hand on object {idx} for {self.count} frames"
            return idx
        self.reason = f"hand on object {idx}: {self.count}/{self.k} frames"
        self.selected = None
        return None


class SelectionTracker:
    """Eq. 11 across the target stream and the hand stream, objects keyed by their marker ids.

    The localizer calls :meth:`update_targets` with every target list it publishes (ids and
    Eq. 11 boxes of one image) and :meth:`update_hands` with every hand-detector frame;
    :meth:`selected_index` maps the selection onto a target list.

    * An object stays known for ``forget_after_s`` after it was last seen, so a frame that misses
      a marker neither drops the object nor shifts the other objects' indices. When the set of
      known objects changes the hand count restarts (the boxes it was counted against changed);
      a latched selection survives as long as its object is known.
    * T_1 (one object, no hand needed) applies only while at most one object has been known
      since the last :meth:`reset`: when one of two objects is hidden, the other is not taken
      for the operator's choice.
    * Hand frames stamped before the last reset (still in flight) are ignored; a target stamp
      that jumps back by more than ``forget_after_s`` (a bag loop, a simulation restart) clears
      the objects.

    Args:
        k: consecutive hand frames on one object (Eq. 11; the paper's 3).
        max_age_s: hand frames older than this when they arrive are ignored [s].
        box_margin_px: the boxes are grown by this on every side [px] (0 = the paper's box).
        latch: keep the selection until :meth:`reset` (the paper selects once, then grasps);
            False: a miss drops it.
        forget_after_s: an object unseen this long is no longer a candidate [s].
    """

    def __init__(self, k: int = 3, max_age_s: float = 0.5, box_margin_px: float = 0.0, latch: bool = True,
                 forget_after_s: float = 1.0):
        self.selector = HandSelector(k=k, max_age_s=max_age_s, latch=False)
        self.latch = bool(latch)
        margin = check_finite_scalar(box_margin_px, "box_margin_px")
        if margin < 0:
            raise ValueError(f"box_margin_px must be >= 0, got {margin}")
        self.box_margin_px = margin
        self.forget_after_s = check_positive(forget_after_s, "forget_after_s")
        self._objects: Dict[Tuple[int, ...], Tuple[np.ndarray, float]] = {}  # ids -> (box, last seen)
        self._order: List[Tuple[int, ...]] = []
        self._selected: Optional[Tuple[int, ...]] = None
        self._most_known = 0
        self._cutoff = -math.inf
        self._reason = "no frame yet"

    @classmethod
    def from_config(cls, values: Optional[Mapping] = None) -> "SelectionTracker":
        """A tracker from perception.yaml's ``selection`` mapping (any of the constructor's
        arguments; the others keep their defaults). Raises ValueError on an unknown key."""
        values = dict(values or {})
        known = set(inspect.signature(cls).parameters)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown selection key(s) {unknown}; known: {sorted(known)}")
        return cls(**values)

    @property
    def k(self) -> int:
        return self.selector.k

    @property
    def count(self) -> int:
        """Consecutive hand frames on the current candidate."""
        return self.selector.count

    @property
    def reason(self) -> str:
        """Why nothing is selected (or how the selection was made), objects named by their ids."""
        return self._reason

    @property
    def selected_ids(self) -> Optional[Tuple[int, ...]]:
        """Marker ids of the object chosen by the hand, or None (see :meth:`selected_index` for T_1)."""
        return self._selected

    @property
    def candidate_ids(self) -> Optional[Tuple[int, ...]]:
        idx = self.selector.candidate
        return self._order[idx] if idx is not None and idx < len(self._order) else None

    def known_objects(self) -> List[Tuple[int, ...]]:
        return list(self._order)

    def reset(self, reason: str = "selection reset", stamp: Optional[float] = None) -> None:
        """Forget the count and the selection (the known objects stay); hand frames stamped
        before ``stamp`` [s] (default: none) are ignored from now on."""
        self.selector.reset()
        self._selected = None
        self._most_known = len(self._order)
        if stamp is not None:
            self._cutoff = check_finite_scalar(stamp, "stamp")
        self._reason = reason

    def clear(self, reason: str = "no objects") -> None:
        """Forget the objects too (the targets were cleared)."""
        self._objects.clear()
        self._order = []
        self.reset(reason)

    def _named(self, text: str) -> str:
        """HandSelector's reason with object indices replaced by marker ids."""
        order = list(self._order)
        text = re.sub(r"object (\d+)", lambda m: f"object {list(order[int(m.group(1))])}"
                      if int(m.group(1)) < len(order) else m.group(0), text)
        return re.sub(r"boxes \[([0-9, ]+)\]", lambda m: "boxes of " + ", ".join(
            str(list(order[int(i)])) for i in m.group(1).split(",") if int(i) < len(order)), text)

    def _refresh(self, stamp: float) -> None:
        alive = {ids: v for ids, v in self._objects.items() if stamp - v[1] <= self.forget_after_s}
        order = sorted(alive)
        if order != self._order:
            self.selector.reset()
            if self._selected is not None and self._selected not in alive:
                self._selected = None
                self._reason = "the selected object is no longer seen: selection dropped"
            else:
                self._reason = "the objects in view changed: count restarted"
        self._objects, self._order = alive, order
        self._most_known = max(self._most_known, len(order))

    def update_targets(self, stamp: float, marker_ids: Sequence[Sequence[int]], boxes) -> None:
        """One published target list: marker ids per target and Eq. 11 boxes (N, 4) [px] of the
        image at ``stamp`` [s]."""
        stamp = check_finite_scalar(stamp, "stamp")
        B = check_finite_array(boxes, "boxes").reshape(-1, 4) if len(marker_ids) else np.zeros((0, 4))
        if len(B) != len(marker_ids):
            raise ValueError(f"{len(marker_ids)} targets but {len(B)} boxes")
        if self._objects and stamp < max(v[1] for v in self._objects.values()) - self.forget_after_s:
            self.clear("target stamps jumped back: objects forgotten")
            self._cutoff = -math.inf
        for ids, box in zip(marker_ids, B):
            self._objects[tuple(sorted(int(i) for i in ids))] = (box, stamp)
        self._refresh(stamp)

    def update_hands(self, stamp: float, hand_centres, now: Optional[float] = None) -> Optional[Tuple[int, ...]]:
        """One hand-detector frame (centres (M, 2) [px], M may be 0) at image ``stamp`` [s];
        ``now`` [s] for the staleness check. Returns the selected object's ids or None."""
        stamp = check_finite_scalar(stamp, "stamp")
        if stamp < self._cutoff:
            self._reason = "hand frame from before the last reset: ignored"
            return self._selected
        if self.latch and self._selected is not None:
            self._reason = f"selection latched on object {list(self._selected)}"
            return self._selected
        m = self.box_margin_px
        boxes = np.array([self._objects[ids][0] + [-m, -m, m, m] for ids in self._order]).reshape(-1, 4)
        if len(boxes) == 1 and self._most_known > 1:
            # one of several objects hidden: the HandSelector would take the visible one as T_1
            self.selector.reset()
            self._reason = "only one of the objects seen since the reset is in view: no selection"
            return self._selected if self.latch else None
        idx = self.selector.update(stamp, hand_centres, boxes, now=now)
        self._reason = self._named(self.selector.reason)
        if idx is not None:
            self._selected = self._order[idx]
        elif not self.latch and not self.selector.reason.endswith("ignored"):
            self._selected = None
        return self._selected

    def selected_index(self, marker_ids: Sequence[Sequence[int]]) -> int:
        """Index of the selected object in a target list (ids per target), -1 if none is selected
        or it is not in this list. A list of one target is T_1 (Eq. 11) while no other object has
        been known since the last reset."""
        keys = [tuple(sorted(int(i) for i in ids)) for ids in marker_ids]
        if len(keys) == 1 and self._most_known <= 1 and len(self._order) <= 1:
            return 0
        sel = self._selected
        return keys.index(sel) if sel is not None and sel in keys else -1
