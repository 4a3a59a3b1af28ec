"""Eq. 11 target selection by a pointing hand (pure: no rospy).

- :func:`pixel_box`: an object's box from its two marker centres [px].
- :class:`HandSelector`: the object holding the hand centre for k consecutive hand frames; what
  each frame did is a :class:`HandVerdict`.
- :class:`SelectionTracker`: the selector on the live stream (targets and hand frames arriving
  separately, stamps in seconds), as the localizer node runs it; its settings
  (:class:`SelectionSettings`) are perception.yaml's ``selection`` section, where their defaults
  live.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from dualgrasp.config import check_keys, dataclass_from_mapping, dataclass_keys, deep_merge, shipped_config
from dualgrasp.errors import ConfigError
from dualgrasp.validation import (as_points2d, check_finite_array, check_finite_scalar, check_non_negative,
                                  check_positive)

__all__ = ["pixel_box", "HandVerdict", "HandSelector", "SelectionSettings", "SelectionTracker"]

#: The file whose ``selection`` section holds the tracker's defaults.
SETTINGS_FILE = "perception.yaml"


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


class HandVerdict(enum.Enum):
    """What one hand frame did in :meth:`HandSelector.update`."""

    NO_FRAME = "no frame yet"
    STALE = "stale frame ignored"
    NOT_NEWER = "out-of-order frame ignored"
    LATCHED = "selection latched"
    NO_OBJECTS = "no objects"
    SINGLE_OBJECT = "single object (T_1)"
    NO_HAND = "no hand detected"
    NO_BOX = "hand over no object box"
    AMBIGUOUS = "hand inside several boxes"
    COUNTING = "hand on one object, fewer than k frames"
    SELECTED = "hand on one object for k frames"

    @property
    def ignored(self) -> bool:
        """The frame neither counted nor reset the count (stale or out of order)."""
        return self in (HandVerdict.STALE, HandVerdict.NOT_NEWER)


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

    ``verdict`` says what the last update did and ``reason`` says it in words (why nothing was
    selected, or how the selection was made); ``count`` is the current run length.

    Args:
        k: consecutive hand frames on one object (the paper's 3).
        max_age_s: hand frames older than this on arrival are ignored [s].
        latch: keep the selection until :meth:`reset`.
    """

    def __init__(self, k: int, max_age_s: float, latch: bool):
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
        self.verdict = HandVerdict.NO_FRAME
        self.hits: Tuple[int, ...] = ()
        self._age = 0.0
        self._last_stamp: Optional[float] = None

    @property
    def reason(self) -> str:
        """The last verdict in words, objects named by their index."""
        return self.describe()

    def describe(self, name: Optional[Callable[[int], str]] = None) -> str:
        """The last verdict in words; ``name(index)`` names an object (default: its index)."""
        v = self.verdict
        if v is HandVerdict.STALE:
            return f"hand frame is stale ({self._age:.3f} s > {self.max_age_s:.3f} s): ignored"
        if v is HandVerdict.NOT_NEWER:
            return "hand frame not newer than the previous one: ignored"
        if v is HandVerdict.AMBIGUOUS:
            boxes = str(list(self.hits)) if name is None else "of " + ", ".join(name(i) for i in self.hits)
            return f"ambiguous: hand inside boxes {boxes}"
        if v in (HandVerdict.COUNTING, HandVerdict.SELECTED):
            obj = str(self.candidate) if name is None else name(self.candidate)
            if v is HandVerdict.COUNTING:
                return f"hand on object {obj}: {self.count}/{self.k} frames"
            return f"hand on object {obj} for {self.count} frames"
        return v.value

    def _miss(self, verdict: HandVerdict) -> Optional[int]:
        self.count, self.candidate, self.verdict = 0, None, verdict
        return self.selected if self.latch else None

    def update(self, stamp: float, hand_centres, boxes, now: Optional[float] = None) -> Optional[int]:
        """One frame: hand centres (M, 2) [px] (M may be 0), object boxes (N, 4) from
        :func:`pixel_box`, the frame's stamp [s] and optionally the current time [s].

        Returns:
            the selected object index, or None (see ``verdict`` and ``reason``).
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
        self.hits = ()
        if now is not None and check_finite_scalar(now, "now") - stamp > self.max_age_s:
            self.verdict, self._age = HandVerdict.STALE, now - stamp
            return self.selected if self.latch else None
        if self._last_stamp is not None and stamp <= self._last_stamp:
            self.verdict = HandVerdict.NOT_NEWER
            return self.selected if self.latch else None
        self._last_stamp = stamp
        if self.latch and self.selected is not None:
            self.verdict = HandVerdict.LATCHED
            return self.selected
        if len(B) == 0:
            return self._miss(HandVerdict.NO_OBJECTS)
        if len(B) == 1:
            self.selected, self.count, self.candidate, self.verdict = 0, self.k, 0, HandVerdict.SINGLE_OBJECT
            return 0
        if len(hands) == 0:
            return self._miss(HandVerdict.NO_HAND)
        inside = ((hands[:, None, 0] >= B[None, :, 0]) & (hands[:, None, 0] <= B[None, :, 2])
                  & (hands[:, None, 1] >= B[None, :, 1]) & (hands[:, None, 1] <= B[None, :, 3]))
        hit = sorted(set(np.nonzero(inside)[1].tolist()))
        if not hit:
            return self._miss(HandVerdict.NO_BOX)
        if len(hit) > 1:
            self._miss(HandVerdict.AMBIGUOUS)
            self.hits = tuple(hit)
            return self.selected if self.latch else None
        idx = hit[0]
        self.count = self.count + 1 if self.candidate == idx else 1
        self.candidate = idx
        if self.count >= self.k:
            self.selected, self.verdict = idx, HandVerdict.SELECTED
            return idx
        self.verdict = HandVerdict.COUNTING
        self.selected = None
        return None


@dataclass(frozen=True)
class SelectionSettings:
    """The Eq. 11 tracker's settings: config/perception.yaml ``selection`` (their defaults live
    there; see :meth:`SelectionTracker.from_config`).

    Attributes:
        k: consecutive hand frames on one object (Eq. 11; the paper's 3).
        max_age_s: hand frames older than this when they arrive are ignored [s].
        box_margin_px: the boxes are grown by this on every side [px] (0 = the paper's box).
        latch: keep the selection until reset (the paper selects once, then grasps).
        forget_after_s: an object unseen this long is no longer a candidate [s].
        hand_timeout_s: a pending selection (:attr:`SelectionTracker.pending`) with no hand
            frame for this long is warned about [s] (0: never; the localizer's check).
    """

    k: int
    max_age_s: float
    box_margin_px: float
    latch: bool
    forget_after_s: float
    hand_timeout_s: float

    def __post_init__(self):
        object.__setattr__(self, "hand_timeout_s", check_non_negative(self.hand_timeout_s, "hand_timeout_s"))

    @classmethod
    def from_mapping(cls, values: Optional[Mapping] = None, source: str = "",
                     prefix: str = "selection") -> "SelectionSettings":
        """``values`` (any of the fields) laid over the shipped perception.yaml ``selection``.

        Raises:
            ConfigError: an unknown key (named with ``prefix`` and ``source``) or a bad value.
        """
        given = check_keys(values, dataclass_keys(cls), source, prefix)
        merged = deep_merge(shipped_config(SETTINGS_FILE)["selection"], given)
        settings = dataclass_from_mapping(cls, merged, source, prefix)
        SelectionTracker.from_settings(settings, source)  # validates the values
        return settings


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

    Args (the fields of :class:`SelectionSettings`; :meth:`from_config` takes their defaults from
    perception.yaml):
        k: consecutive hand frames on one object (Eq. 11; the paper's 3).
        max_age_s: hand frames older than this when they arrive are ignored [s].
        box_margin_px: the boxes are grown by this on every side [px] (0 = the paper's box).
        latch: keep the selection until :meth:`reset` (the paper selects once, then grasps);
            False: a miss drops it.
        forget_after_s: an object unseen this long is no longer a candidate [s].
    """

    def __init__(self, k: int, max_age_s: float, box_margin_px: float, latch: bool, forget_after_s: float):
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
    def from_config(cls, values: Optional[Mapping] = None, source: str = "") -> "SelectionTracker":
        """A tracker from a perception.yaml ``selection`` mapping: any of the constructor's
        arguments, the others from the shipped perception.yaml.

        Raises:
            ConfigError: an unknown key (``selection.<key>``) or a bad value.
        """
        return cls.from_settings(SelectionSettings.from_mapping(values, source), source)

    @classmethod
    def from_settings(cls, settings: SelectionSettings, source: str = "") -> "SelectionTracker":
        """A tracker from :class:`SelectionSettings`.

        Raises:
            ConfigError: a value the tracker refuses.
        """
        try:
            return cls(k=settings.k, max_age_s=settings.max_age_s, box_margin_px=settings.box_margin_px,
                       latch=settings.latch, forget_after_s=settings.forget_after_s)
        except ValueError as exc:
            raise ConfigError(f"selection: {exc}", source=source, key="selection") from None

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

    def _object_name(self, index: int) -> str:
        """An object of the HandSelector's box list named by its marker ids."""
        return str(list(self._order[index])) if 0 <= index < len(self._order) else str(index)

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
        self._reason = self.selector.describe(self._object_name)
        if idx is not None:
            self._selected = self._order[idx]
        elif not self.latch and not self.selector.verdict.ignored:
            self._selected = None
        return self._selected

    @property
    def pending(self) -> bool:
        """A selection is awaited: objects are known, but none is chosen and T_1 does not apply
        (the operator's hand must choose)."""
        return bool(self._order) and self.selected_index(self._order) < 0

    def selected_index(self, marker_ids: Sequence[Sequence[int]]) -> int:
        """Index of the selected object in a target list (ids per target), -1 if none is selected
        or it is not in this list. A list of one target is T_1 (Eq. 11) while no other object has
        been known since the last reset."""
        keys = [tuple(sorted(int(i) for i in ids)) for ids in marker_ids]
        if len(keys) == 1 and self._most_known <= 1 and len(self._order) <= 1:
            return 0
        sel = self._selected
        return keys.index(sel) if sel is not None and sel in keys else -1

    def state(self, stamp: float, selected_index: int) -> dict:
        """The selection as published on /dualgrasp/selection (JSON-ready): the image ``stamp``
        [s], the index of the selected object in the newest targets (-1: none), the selected and
        candidate objects' marker ids, the hand count, k and the reason."""
        return {"stamp": float(stamp), "selected_index": int(selected_index),
                "selected_ids": list(self.selected_ids) if self.selected_ids is not None else None,
                "candidate_ids": list(self.candidate_ids) if self.candidate_ids is not None else None,
                "count": self.count, "k": self.k, "reason": self.reason}
