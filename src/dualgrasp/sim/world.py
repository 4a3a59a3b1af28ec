"""Grasp physics of the simulated workcell and the trial judge (pure: no rospy, time injected).

The paper grasps a bar with "locally graspable features" next to each marker (Fig. 8): the
marker's left/right edges run along a graspable edge, and the plane gripper closes across it.
Model used here (state it in any result):

* **Graspable edge** of each bar end: a rib centred under the end's marker (at the marker centre
  in the top-face plane), ``thickness`` thick along the marker's x axis (the closing direction),
  ``length`` long along the marker's y axis (default: the bar's width), reaching from the top face
  down to the table. Frame of an edge ("end frame"): origin at the rib's top centre, x across the
  rib, y along it, z up. An end without a marker gets a rib 0.04 m inward from the bar's end.
* **Gripper** ``<side>_gripper`` (finger-tip frame of the URDF): z out of the fingers (down in a
  top grasp), fingers closing along its y axis, finger gap 0 .. ``max_gap`` (Baxter's electric
  gripper: 2 x 0.020833 m), narrow fingers ``finger_width`` wide.
* **In the fingers**: an edge is between a gripper's fingers when every check passes (each failing
  check is reported by name with its value and limit): ``tilt`` (gripper z vs -z of the edge),
  ``yaw`` (closing axis vs the rib normal, modulo pi: symmetric fingers), ``lateral`` (tip offset
  across the rib; the rib's footprint along the closing axis, widened by the yaw, must fit in the
  open gap), ``along`` (the whole finger pad on the rib), ``height`` (pads engaged at least
  ``min_engagement`` below the top, tip not below the table).
* **Clamped**: an edge in the fingers when the gap closes to the rib's thickness (+ ``contact_eps``).
  Closing pushes the rib to the fingers' centre, so at the grasp the bar shifts along its ends'
  x axes by the mean of the two lateral offsets; what is left (the difference of the gripper
  distance from the rib distance) is **strain**, taken up by the rubber pads.
* **Held**: both ends of one bar clamped by the two grippers. A held bar moves rigidly with the
  left gripper (``T_leftgripper_object`` fixed at the grasp) while the right gripper must keep its
  grasp-time pose relative to the left one: a **stretch** of the gripper distance beyond
  ``stretch_tolerance`` pulls the bar out of the right gripper (dropped: it falls flat where it
  is); a **squeeze** beyond ``squeeze_tolerance`` or a relative rotation beyond
  ``rotation_tolerance`` makes the bar pivot in the grip (dragged, still carried).
* **Compliance** (issue 15, :class:`~dualgrasp.sim.errors.WorldErrors`): the gripper poses given
  to :meth:`World.step` are the arms' true free poses. While both hold one bar, each gripper's
  pose implies a bar pose (``T_gripper_object`` fixed at the grasp); the arms (series-elastic)
  and the pads share the mismatch like springs in series: the pads keep ``strain_share`` of it,
  each arm gives way by half the rest, moving its bar estimate towards the mean of the two (on
  the SE(3) geodesic, so rotations turn about the bar). The stretch, squeeze and rotation checks
  below then measure the pads' part on the corrected poses (:meth:`World.gripper_pose`); with the
  ideal profile (no arm compliance) the pads take all of it, as before.
  **Pad shifts**: with an error profile the bar also shifts along the gripper's closing axis by a
  seeded normal amount when a gripper clamps it and when one opens (the pads' elasticity).
* **One gripper clamped** on a bar that is not held (the other missed or let go): the clamped end
  follows that gripper's horizontal motion, pivoting about the other end on the table; dragged
  once it moved ``drag_tolerance`` or was lifted ``drag_tolerance``.
* **Release** (a gripper opening past the clamp): the bar rests where it is released, projected
  onto the table (z = table + bar height for the top-face frame, roll = pitch = 0). Then, while
  that gripper's tip is still below the edge's top face, its finger keeps contact (the paper's
  NRS: "the plane gripper will take one end of the target away from the desktop") if
  (a) the strain at the grasp exceeded ``strain_tolerance`` (the compressed pad springs back and
  sticks to the rib), or (b) the fingers are not open by ``release_clearance`` on each side of the
  rib, or (c) the tip moved across the rib by more than the open clearance (the retreat drags the
  finger sideways into it). In (a) and (b) the end is carried up with the finger until the tip
  rose ``stick_lift`` above its release height, in (c) pushed while the tip is below the top;
  the end lands displaced by the tip's horizontal motion while in contact plus the foreshortening
  of the lifted bar, pivoting about the other end. Either way the trial is NRS (dragged).

The :class:`Judge` (``World.judge``) reports per trial SG (held by both grippers and lifted at
least ``lift_min`` above the table), RS (SG, then placed on the table by both grippers without
being dragged or dropped), the final pose error against the intended place pose (position [m],
yaw [rad]) and why a trial failed. For safety checks it also reports, while the bar was held,
the largest stretch and squeeze of the gripper distance [m] and relative rotation [rad] (how
close it came to being torn), and ``release_lift``: the bar's lift above its rest height when a
gripper first let go of the held bar [m] (a release well above the table is a drop; the model
itself just puts the bar back on the table).

Frames and units: ``base`` (REP-103): metres, radians, time in seconds; ``T_a_b`` maps points of
frame b into frame a; object frames as in scene.py (centre of the bar's top face, x along it).
"""
from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass, field, fields
from typing import Dict, List, Mapping, Optional, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

from dualgrasp.robot.spec import FINGER_TRAVEL_M, other_side  # the travel: one finger's (the mock's gripper)
from dualgrasp.sim.errors import WorldErrors
from dualgrasp.sim.scene import BarObject, Scene
from dualgrasp.transforms import compose, invert_transform, make_transform, wrap_angle
from dualgrasp.validation import check_finite_scalar, check_positive, check_transform

__all__ = [
    "SIDES",
    "GripperGeometry",
    "GraspTolerances",
    "GripperInput",
    "GraspEnd",
    "Check",
    "EndCheck",
    "ObjectStatus",
    "EventKind",
    "WorldEvent",
    "ObjectState",
    "World",
    "TrialVerdict",
    "gap_from_position",
    "ends_of",
    "check_end",
    "rest_pose",
    "yaw_of",
    "intended_place",
    "share_strain",
    "interpolate_pose",
]

SIDES = ("left", "right")
_UNMARKED_END_INSET_M = 0.04
_LATCH_RADIUS_M = 0.15  # an end farther than this from a tip cannot pass the checks (rib + finger sizes)


# ---------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class GripperGeometry:
    """Electric gripper with narrow extended fingers.

    Attributes:
        max_gap: finger gap fully open [m] (2 x 0.020833, the finger joints' travel).
        finger_width: width of a finger pad along the rib [m] (narrow fingers: ~1.5 cm; an
            assumption, Rethink publishes no pad drawing).
    """

    max_gap: float = 2 * FINGER_TRAVEL_M
    finger_width: float = 0.015

    def __post_init__(self):
        check_positive(self.max_gap, "max_gap")
        check_positive(self.finger_width, "finger_width")


@dataclass(frozen=True)
class GraspTolerances:
    """Rib geometry and the tolerances of the grasp physics (see the module docstring).

    Attributes:
        edge_thickness: rib thickness along the closing axis [m] (default 0.02: half the gap,
            leaving ~1.1 cm of play on each side of a centred rib).
        edge_length: rib length along its edge [m]; None: the bar's width.
        min_engagement: the pads must reach this far below the rib's top [m].
        yaw: largest closing-axis misalignment the rubber pads comply with [rad] (10 deg).
        tilt: largest tilt of the gripper axis from vertical [rad] (10 deg).
        contact_eps: gap above the rib thickness still counted as clamped [m].
        stretch_tolerance: gripper distance increase while held before the bar pulls out [m]
            (rubber pad compliance: ~2 mm per pad).
        squeeze_tolerance: gripper distance decrease before the bar pivots in the grip [m].
        rotation_tolerance: relative rotation change of the grippers while held [rad] (3 deg).
        strain_tolerance: distance mismatch (grippers vs ribs) at the grasp that the pads take up
            without sticking to the rib on release [m] (the paper's NRS cause).
        release_clearance: free gap needed on each side of the rib for a clean release [m].
        stick_lift: height a sticking finger carries an end before it falls back [m].
        drag_tolerance: end displacement (or lift) counted as dragged [m].
        lift_min: lift of a held bar that counts as a successful grasp (SG) [m].
    """

    edge_thickness: float = 0.02
    edge_length: Optional[float] = None
    min_engagement: float = 0.005
    yaw: float = math.radians(10.0)
    tilt: float = math.radians(10.0)
    contact_eps: float = 0.001
    stretch_tolerance: float = 0.004
    squeeze_tolerance: float = 0.004
    rotation_tolerance: float = math.radians(3.0)
    strain_tolerance: float = 0.004
    release_clearance: float = 0.002
    stick_lift: float = 0.03
    drag_tolerance: float = 0.002
    lift_min: float = 0.02

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None and f.name == "edge_length":
                continue
            check_positive(v, f.name)

    @classmethod
    def from_dict(cls, d: Optional[Mapping]) -> "GraspTolerances":
        """From a mapping (e.g. a ROS parameter dict); unknown keys raise ValueError."""
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown grasp tolerance keys {unknown}; known: {sorted(known)}")
        return cls(**{k: (None if v is None else float(v)) for k, v in d.items()})


def gap_from_position(position_pct: float, geometry: GripperGeometry = GripperGeometry()) -> float:
    """Finger gap [m] of an electric gripper at ``position_pct`` (0 closed .. 100 open)."""
    p = check_finite_scalar(position_pct, "gripper position")
    return geometry.max_gap * float(np.clip(p, 0.0, 100.0)) / 100.0


@dataclass(frozen=True)
class GripperInput:
    """One gripper at one instant: finger-tip pose ``T_base_gripper`` (4, 4) and gap [m]."""

    T_base_gripper: np.ndarray
    gap: float


# ---------------------------------------------------------------------------- ends and checks
@dataclass(frozen=True)
class GraspEnd:
    """The graspable edge (rib) of one bar end.

    Attributes:
        object_name, index: the bar and its end (0 or 1).
        T_object_end: (4, 4) end frame in the object frame (origin on the top face).
        thickness, length [m]: rib size across / along; depth [m]: rib height (= bar height).
    """

    object_name: str
    index: int
    T_object_end: np.ndarray
    thickness: float
    length: float
    depth: float


def ends_of(obj: BarObject, tol: GraspTolerances) -> Tuple[GraspEnd, GraspEnd]:
    """The two graspable ends of a scene bar (ribs under its markers, see the module docstring)."""
    T_obj_base = invert_transform(obj.T_base_object)
    out = []
    for index in (0, 1):
        marker = next((m for m in obj.markers if m.end == index), None)
        if marker is not None:
            T = compose(T_obj_base, marker.T_base_marker)
            T[2, 3] = 0.0  # rib top = top face
        else:
            sign = -1.0 if index == 0 else 1.0
            T = make_transform(np.eye(3), [sign * (obj.length / 2.0 - _UNMARKED_END_INSET_M), 0.0, 0.0])
        length = obj.width if tol.edge_length is None else tol.edge_length
        out.append(GraspEnd(obj.name, index, T, tol.edge_thickness, length, obj.height))
    return out[0], out[1]


@dataclass(frozen=True)
class Check:
    """One named check of a grasp: measured value, limit, and whether it passed."""

    name: str
    value: float
    limit: float
    ok: bool

    def describe(self) -> str:
        unit = "rad" if self.name in ("yaw", "tilt") else "m"
        rel = "<=" if self.ok else ">"
        if self.name == "height":
            return f"height: {self.value:+.4f} m ({'ok' if self.ok else 'outside'} {self.limit})"
        return f"{self.name}: {self.value:.4f} {unit} {rel} {self.limit:.4f} {unit}"


@dataclass(frozen=True)
class EndCheck:
    """Whether a gripper has an end between its fingers, with every check.

    Attributes: end, checks (tilt, yaw, lateral, along, height), offset (3,) = tip in the end
    frame [m] (x across the rib, y along it, z up: the tip depth is -z), yaw_error [rad].
    """

    end: GraspEnd
    checks: Tuple[Check, ...]
    offset: np.ndarray
    yaw_error: float

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failures(self) -> List[Check]:
        return [c for c in self.checks if not c.ok]

    def describe_failures(self) -> str:
        return "; ".join(c.describe() for c in self.failures) or "ok"


def check_end(T_base_gripper, gap: float, T_base_end, end: GraspEnd, geometry: GripperGeometry,
              tol: GraspTolerances) -> EndCheck:
    """Every check of "``end`` is between the fingers of a gripper at ``T_base_gripper`` whose
    fingers are ``gap`` [m] apart" (see the module docstring for the model).

    ``height`` passes when ``min_engagement <= depth <= end.depth`` (the tip between the
    engagement level and the table); its reported value is the tip depth below the rib's top and
    its limit the allowed (min, max) interval.
    """
    return _end_check(check_transform(T_base_gripper, "T_base_gripper"), check_finite_scalar(gap, "gap"),
                      check_transform(T_base_end, "T_base_end"), end, geometry, tol)


def _inv(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform already known to be valid (hot path: no re-validation)."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _end_check(T_g: np.ndarray, gap: float, T_e: np.ndarray, end: GraspEnd, geometry: GripperGeometry,
               tol: GraspTolerances) -> EndCheck:
    p = _inv(T_e) @ np.append(T_g[:3, 3], 1.0)
    R_eg = T_e[:3, :3].T @ T_g[:3, :3]
    tilt = float(math.acos(float(np.clip(-R_eg[2, 2], -1.0, 1.0))))
    closing = R_eg[:, 1]
    # closing axis vs the rib normal (end x), modulo pi: the fingers are symmetric
    yaw_err = float(wrap_angle(2.0 * math.atan2(closing[1], closing[0])) / 2.0)
    a = min(abs(yaw_err), math.radians(89.0))
    footprint = end.thickness / math.cos(a) + geometry.finger_width * math.sin(a)
    lateral_limit = max(0.0, (min(gap, geometry.max_gap) - footprint) / 2.0)
    along_limit = max(0.0, (end.length - geometry.finger_width) / 2.0)
    depth = float(-p[2])
    height_ok = tol.min_engagement <= depth <= end.depth
    checks = (
        Check("tilt", tilt, tol.tilt, tilt <= tol.tilt),
        Check("yaw", abs(yaw_err), tol.yaw, abs(yaw_err) <= tol.yaw),
        Check("lateral", abs(float(p[0])), lateral_limit, abs(float(p[0])) <= lateral_limit),
        Check("along", abs(float(p[1])), along_limit, abs(float(p[1])) <= along_limit),
        Check("height", depth, (tol.min_engagement, end.depth), height_ok),
    )
    return EndCheck(end=end, checks=checks, offset=p[:3].copy(), yaw_error=yaw_err)


# ---------------------------------------------------------------------------- poses
def yaw_of(T) -> float:
    """Heading [rad] of the frame's x axis about base z."""
    return float(math.atan2(T[1, 0], T[0, 0]))


def rest_pose(T_base_object, table_z: float, height: float) -> np.ndarray:
    """The bar lying on the table where it is: top-face frame at z = table_z + height, roll =
    pitch = 0, x, y and yaw kept."""
    T = check_transform(T_base_object, "T_base_object")
    c, s = math.cos(yaw_of(T)), math.sin(yaw_of(T))
    return make_transform([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], [T[0, 3], T[1, 3], table_z + height])


def _pose_from_ends(p0_xy, p1_xy, T_obj_e0, T_obj_e1, z: float) -> np.ndarray:
    """Flat bar pose whose end frames' origins lie at ``p0_xy``, ``p1_xy`` (as nearly as the
    rigid bar allows: the segment direction and midpoint are kept)."""
    d_obj = T_obj_e1[:2, 3] - T_obj_e0[:2, 3]
    d_base = np.asarray(p1_xy, float) - np.asarray(p0_xy, float)
    yaw = math.atan2(d_base[1], d_base[0]) - math.atan2(d_obj[1], d_obj[0])
    c, s = math.cos(yaw), math.sin(yaw)
    R2 = np.array([[c, -s], [s, c]])
    mid_obj = (T_obj_e0[:2, 3] + T_obj_e1[:2, 3]) / 2.0
    mid_base = (np.asarray(p0_xy, float) + np.asarray(p1_xy, float)) / 2.0
    t = mid_base - R2 @ mid_obj
    return make_transform([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], [t[0], t[1], z])


def _relative_rotation_angle(R_a, R_b) -> float:
    return float(Rotation.from_matrix(R_a.T @ R_b).magnitude())


def interpolate_pose(T_a, T_b, fraction: float) -> np.ndarray:
    """The pose ``fraction`` of the way from ``T_a`` to ``T_b`` (positions linearly, rotations on
    the geodesic); 0 gives ``T_a``, 1 gives ``T_b``."""
    R_ab = Rotation.from_matrix(T_a[:3, :3].T @ T_b[:3, :3])
    R = T_a[:3, :3] @ Rotation.from_rotvec(R_ab.as_rotvec() * fraction).as_matrix()
    return make_transform(R, T_a[:3, 3] + fraction * (T_b[:3, 3] - T_a[:3, 3]))


def share_strain(T_left, T_right, T_left_object, T_right_object, pad_share: float) -> Tuple[np.ndarray, np.ndarray]:
    """The gripper poses when two compliant arms hold one rigid object (see the module docstring).

    Args:
        T_left, T_right: the arms' free gripper poses (4, 4) in base (where they would be without
            the object).
        T_left_object, T_right_object: the object in each gripper's frame, fixed at the grasp.
        pad_share: fraction of the mismatch the pads keep (:func:`~dualgrasp.sim.errors.strain_share`).
    Returns:
        (T_left', T_right'): each gripper moved so that its object estimate lies ``(1 - pad_share) / 2``
        of the way to the other's; the two estimates are then ``pad_share`` of their free mismatch apart.
    """
    O_left, O_right = T_left @ T_left_object, T_right @ T_right_object
    give = (1.0 - float(pad_share)) / 2.0
    if give <= 0.0:
        return T_left, T_right
    O_left2 = interpolate_pose(O_left, O_right, give)
    O_right2 = interpolate_pose(O_right, O_left, give)
    return O_left2 @ _inv(T_left_object), O_right2 @ _inv(T_right_object)


# ---------------------------------------------------------------------------- state
@dataclass
class _Clamp:
    """A gripper's hold (or approach) on one end."""

    end: GraspEnd
    latched_gap: float          # gap when the end came between the fingers [m]
    clamped: bool = False
    offset_at_clamp: Optional[np.ndarray] = None   # tip in the end frame at the clamp [m]
    tip_at_clamp: Optional[np.ndarray] = None       # tip position in base at the clamp [m]


@dataclass
class _Contact:
    """A released finger still touching its end (see the module docstring, release)."""

    end: GraspEnd
    cause: str
    tip_start: np.ndarray       # tip position in base when the contact began [m]
    end_start_xy: np.ndarray    # end position (xy) then
    other_xy: np.ndarray        # the other end's position (xy) then
    sticky: bool                # carried up with the finger (causes a, b)
    pushing: bool = False       # pushed sideways while the tip is below the top (cause c)


class ObjectStatus(str, enum.Enum):
    """Where a bar is (its value is what the truth document says)."""

    RESTING = "resting"   # on the table
    HELD = "held"         # clamped by both grippers, carried by the left one
    SINGLE = "single"     # one gripper clamped on it, not held


class EventKind(enum.Enum):
    """What a :class:`WorldEvent` reports."""

    CLAMPED = "clamped"       # a gripper closed on an end
    HELD = "held"             # both grippers on one bar
    LIFTED = "lifted"         # lifted lift_min while held (SG)
    DROPPED = "dropped"       # pulled out of the right gripper
    DRAGGED = "dragged"       # pivoted in the grip, pushed or carried by one finger (NRS)
    RELEASED = "released"     # a gripper opened past its clamp


@dataclass(frozen=True)
class WorldEvent:
    """One thing that happened to a bar in a :meth:`World.step`; ``str()`` is ``"<object>: <text>"``."""

    object: str
    kind: EventKind
    text: str

    def __str__(self) -> str:
        return f"{self.object}: {self.text}"


@dataclass
class ObjectState:
    """A bar's state: pose (top-face frame in base), status (:class:`ObjectStatus`) and the
    trial's record (``events``: "t=<s>s <object>: <text>"; ``first_events``: the first event of
    each kind, for the judge's reason)."""

    name: str
    T_base_object: np.ndarray
    status: ObjectStatus = ObjectStatus.RESTING
    sg: bool = False
    max_lift: float = 0.0
    dragged: bool = False
    dropped: bool = False
    placed: bool = False
    grasp_time: Optional[float] = None
    release_time: Optional[float] = None
    strain: float = 0.0
    T_left_object: Optional[np.ndarray] = None
    T_left_right: Optional[np.ndarray] = None
    grasp_distance: float = 0.0
    single_side: Optional[str] = None
    single_start: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None  # tip, end xy, other end xy
    events: List[str] = field(default_factory=list)
    first_events: Dict[EventKind, WorldEvent] = field(default_factory=dict)
    #: {side: tip in the end frame (lateral, along, height) [m]} at each gripper's first clamp
    clamp_offsets: Dict[str, np.ndarray] = field(default_factory=dict)
    max_stretch: float = 0.0        # largest gripper-distance increase while held [m]
    max_squeeze: float = 0.0        # largest gripper-distance decrease while held [m]
    max_hold_rotation: float = 0.0  # largest relative rotation of the grippers while held [rad]
    release_lift: Optional[float] = None  # lift above the rest height when a gripper let go of the held bar [m]
    #: {side: tip in the end frame at the clamp [x across the rib, y along it, z up] [m]} (the grasp error)
    clamp_offsets: Dict[str, List[float]] = field(default_factory=dict)


@dataclass(frozen=True)
class TrialVerdict:
    """The judge's verdict on one trial (see :meth:`World.judge`)."""

    object: str
    sg: bool
    rs: bool
    grasped: bool
    lifted: float
    dragged: bool
    dropped: bool
    placed: bool
    final_pose: Dict[str, float]
    intended_pose: Optional[Dict[str, float]]
    position_error: Optional[float]
    yaw_error: Optional[float]
    reason: str
    events: Tuple[str, ...]
    #: truth-based grasp errors: {side: [lateral, along, height]} of the TRUE gripper tip in its
    #: rib's end frame when it clamped (x across the rib, y along it, z up from the rib's top) [m]
    clamp_offsets: Dict[str, List[float]] = field(default_factory=dict)
    #: gripper distance minus rib distance when both held the bar [m] (the pads' strain)
    strain: Optional[float] = None
    #: as clamp_offsets, for a gripper that closed on nothing: its tip in the nearest rib's end frame
    missed_offsets: Dict[str, List[float]] = field(default_factory=dict)
    max_stretch: float = 0.0
    max_squeeze: float = 0.0
    max_hold_rotation: float = 0.0
    release_lift: Optional[float] = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["events"] = list(self.events)
        return d


# ---------------------------------------------------------------------------- the world
class World:
    """Objects of a scene on its table, gripped and carried by the two grippers.

    Args:
        scene: the scene (table height, bars; markers define the ribs).
        geometry: gripper geometry; tolerances: rib size and tolerances.
        errors: compliance and pad shifts of an error profile
            (:meth:`~dualgrasp.sim.errors.WorldErrors.from_profile`); None: none (rigid arms, exact pads).
    Call :meth:`step` with both grippers' true poses and gaps at increasing times (e.g. 50 Hz).
    """

    def __init__(self, scene: Scene, geometry: GripperGeometry = GripperGeometry(),
                 tolerances: GraspTolerances = GraspTolerances(), errors: Optional[WorldErrors] = None):
        if not isinstance(scene, Scene):
            raise ValueError(f"scene must be a dualgrasp.sim.scene.Scene, got {type(scene).__name__}")
        if errors is not None and not isinstance(errors, WorldErrors):
            raise ValueError(f"errors must be a dualgrasp.sim.errors.WorldErrors, got {type(errors).__name__}")
        self.scene = scene
        self.geometry = geometry
        self.tol = tolerances
        self.errors = errors
        # one stream for the world's life: trial k after construction is the same for the same seed
        self._rng = errors.rng() if errors is not None else None
        self.table_z = float(scene.table.z)
        self._bars = {o.name: o for o in scene.objects}
        self._ends = {o.name: ends_of(o, tolerances) for o in scene.objects}
        self.reset()

    # ------------------------------------------------------------------ public
    def reset(self, object_poses: Optional[Mapping[str, object]] = None) -> None:
        """Every bar back on the table (at the scene's pose or ``object_poses``: name ->
        (4, 4) T_base_object or (x, y, yaw)), grippers empty, trial record cleared."""
        poses = {o.name: o.T_base_object.copy() for o in self.scene.objects}
        for name, pose in (object_poses or {}).items():
            if name not in poses:
                raise ValueError(f"unknown object {name!r}; known: {sorted(poses)}")
            poses[name] = self._pose_arg(name, pose)
        self.objects: Dict[str, ObjectState] = {
            n: ObjectState(n, rest_pose(T, self.table_z, self._bars[n].height)) for n, T in poses.items()}
        #: {name: T_base_object} at this reset: where the trial started (the place is relative to it)
        self.reset_poses: Dict[str, np.ndarray] = self.object_poses()
        self._clamps: Dict[str, Optional[_Clamp]] = {s: None for s in SIDES}
        self._contacts: Dict[str, Optional[_Contact]] = {s: None for s in SIDES}
        self._last_miss: Dict[str, Optional[str]] = {s: None for s in SIDES}
        #: {side: tip in the nearest end's frame} when that gripper first closed on nothing
        self._miss_offsets: Dict[str, np.ndarray] = {}
        self._prev_gap: Dict[str, Optional[float]] = {s: None for s in SIDES}
        self._time: Optional[float] = None
        self._t0: Optional[float] = None  # first step after the reset: event times are relative to it
        self._inputs: Dict[str, GripperInput] = {}
        self._corrections: Dict[str, np.ndarray] = {s: np.eye(4) for s in SIDES}

    def object_pose(self, name: str) -> np.ndarray:
        """Current T_base_object (4, 4) of a bar (copy)."""
        if name not in self.objects:
            raise ValueError(f"unknown object {name!r}; known: {sorted(self.objects)}")
        return self.objects[name].T_base_object.copy()

    def object_poses(self) -> Dict[str, np.ndarray]:
        """{name: T_base_object} of every bar (copies)."""
        return {n: s.T_base_object.copy() for n, s in self.objects.items()}

    def end_pose(self, name: str, index: int) -> np.ndarray:
        """Current pose (4, 4) of a bar's end frame in base."""
        return self.objects[name].T_base_object @ self._ends[name][index].T_object_end

    def gripper_pose(self, side: str) -> Optional[np.ndarray]:
        """The gripper's pose (4, 4) at the last step as the world used it (the true pose, after
        the compliance of a held object), or None before the first step."""
        gi = self._inputs.get(_side(side))
        return None if gi is None else gi.T_base_gripper.copy()

    def gripper_correction(self, side: str) -> np.ndarray:
        """``C`` (4, 4) with ``T_used = C @ T_given`` for the gripper at the last step: how far
        the compliance of a held object moved that arm (identity when nothing is held). The hand
        and its camera move with it (``C @ T_base_camera``)."""
        return self._corrections[_side(side)].copy()

    def width_between_fingers(self, side: str) -> float:
        """Rib thickness [m] between ``side``'s fingers (what the mock gripper closes on), 0 if none."""
        clamp = self._clamps[_side(side)]
        return 0.0 if clamp is None else clamp.end.thickness

    def holding(self, side: str) -> Optional[str]:
        """Name of the bar ``side``'s gripper is clamped on, or None."""
        clamp = self._clamps[_side(side)]
        return clamp.end.object_name if clamp is not None and clamp.clamped else None

    def nearest_end_check(self, side: str, gripper: GripperInput) -> Optional[EndCheck]:
        """The check of the end nearest the gripper tip (with the gripper fully open), or None."""
        best = None
        for name in self.objects:
            for end in self._ends[name]:
                T_e = self.end_pose(name, end.index)
                dist = float(np.linalg.norm(T_e[:3, 3] - gripper.T_base_gripper[:3, 3]))
                if best is None or dist < best[0]:
                    best = (dist, end, T_e)
        if best is None:
            return None
        return _end_check(gripper.T_base_gripper, self.geometry.max_gap, best[2], best[1], self.geometry, self.tol)

    def step(self, t: float, grippers: Mapping[str, GripperInput]) -> List[WorldEvent]:
        """Advance the world to time ``t`` [s] given both grippers; returns the new events
        (``str(event)``: "<object>: what happened"; the object's record keeps them as "t=<s since
        the first step after the reset>s <event>")."""
        t = check_finite_scalar(t, "t")
        if self._time is not None and t < self._time:
            raise ValueError(f"time went backwards: {t} < {self._time}")
        missing = [s for s in SIDES if s not in grippers]
        if missing:
            raise ValueError(f"grippers missing for sides {missing}")
        g = {s: GripperInput(check_transform(grippers[s].T_base_gripper, f"{s} T_base_gripper"),
                             check_finite_scalar(grippers[s].gap, f"{s} gap")) for s in SIDES}
        g = self._comply(g)
        if self._t0 is None:
            self._t0 = t
        self._time = t
        self._inputs = g
        events: List[WorldEvent] = []
        for s in SIDES:
            self._update_clamp(s, g[s], t, events)
        for state in self.objects.values():
            self._update_object(state, g, t, events)
        for s in SIDES:
            self._update_contact(s, g[s], events)
        for s in SIDES:
            self._prev_gap[s] = g[s].gap
        for e in events:
            st = self.objects[e.object]
            st.events.append(f"t={t - self._t0:.2f}s {e}")
            st.first_events.setdefault(e.kind, e)
        return events

    def judged_object(self, object_name: Optional[str] = None) -> str:
        """``object_name``, or by default the bar that was grasped, else the first one.

        Raises:
            ValueError: an unknown name, or a scene without bars.
        """
        if object_name is None:
            grasped = [n for n, s in self.objects.items() if s.grasp_time is not None]
            object_name = grasped[0] if grasped else next(iter(self.objects), None)
        if object_name not in self.objects:
            raise ValueError(f"unknown object {object_name!r}; known: {sorted(self.objects)}")
        return object_name

    def judge_place(self, place_offset, object_name: Optional[str] = None) -> TrialVerdict:
        """Verdict of the trial with the intended place = the judged bar's pose at the reset moved
        by ``place_offset`` (dx, dy[, dyaw]) in base [m, rad] (the grasp goal's place offset)."""
        name = self.judged_object(object_name)
        return self.judge(name, intended_place(self.reset_poses[name], place_offset))

    def judge(self, object_name: Optional[str] = None, intended_pose=None) -> TrialVerdict:
        """Verdict of the trial so far.

        Args:
            object_name: the bar judged; default the one that was grasped, else the first.
            intended_pose: where it should have been placed: (x, y, yaw) or (4, 4), or None.
        """
        object_name = self.judged_object(object_name)
        st = self.objects[object_name]
        T = st.T_base_object
        final = {"x": float(T[0, 3]), "y": float(T[1, 3]), "z": float(T[2, 3]), "yaw": yaw_of(T)}
        intended = pos_err = yaw_err = None
        if intended_pose is not None:
            Ti = self._pose_arg(object_name, intended_pose)
            intended = {"x": float(Ti[0, 3]), "y": float(Ti[1, 3]), "yaw": yaw_of(Ti)}
            pos_err = float(np.linalg.norm(T[:2, 3] - Ti[:2, 3]))
            yaw_err = abs(float(wrap_angle(yaw_of(T) - yaw_of(Ti))))
        rs = bool(st.sg and st.placed and not st.dragged and not st.dropped)
        return TrialVerdict(object=object_name, sg=bool(st.sg), rs=rs, grasped=st.grasp_time is not None,
                            lifted=float(st.max_lift), dragged=bool(st.dragged), dropped=bool(st.dropped),
                            placed=bool(st.placed), final_pose=final, intended_pose=intended,
                            position_error=pos_err, yaw_error=yaw_err, reason=self._reason(st),
                            events=tuple(st.events),
                            clamp_offsets={k: [float(x) for x in v] for k, v in st.clamp_offsets.items()},
                            strain=float(st.strain) if st.grasp_time is not None else None,
                            missed_offsets={k: [float(x) for x in v] for k, v in self._miss_offsets.items()
                                            if k not in st.clamp_offsets},
                            max_stretch=float(st.max_stretch), max_squeeze=float(st.max_squeeze),
                            max_hold_rotation=float(st.max_hold_rotation), release_lift=st.release_lift)

    # ------------------------------------------------------------------ internals
    def _comply(self, g: Dict[str, GripperInput]) -> Dict[str, GripperInput]:
        """The gripper inputs after a held bar's compliance (see :func:`share_strain`)."""
        self._corrections = {s: np.eye(4) for s in SIDES}
        if self.errors is None or self.errors.strain_share >= 1.0:
            return g
        for st in self.objects.values():
            if st.status is not ObjectStatus.HELD or st.T_left_object is None:
                continue
            T_right_object = _inv(st.T_left_right) @ st.T_left_object
            T_l, T_r = share_strain(g["left"].T_base_gripper, g["right"].T_base_gripper, st.T_left_object,
                                    T_right_object, self.errors.strain_share)
            self._corrections = {"left": T_l @ _inv(g["left"].T_base_gripper),
                                 "right": T_r @ _inv(g["right"].T_base_gripper)}
            return {"left": GripperInput(T_l, g["left"].gap), "right": GripperInput(T_r, g["right"].gap)}
        return g

    def _pad_shift(self, st: ObjectState, gi: GripperInput, sd: float) -> None:
        """Shift a bar along a gripper's closing axis (its y, made horizontal) by a seeded normal
        amount of standard deviation ``sd`` [m] (the pads' push on clamping or release)."""
        if self._rng is None or sd <= 0:
            return
        axis = gi.T_base_gripper[:3, 1].copy()
        axis[2] = 0.0
        n = float(np.linalg.norm(axis))
        shift = float(self._rng.normal(0.0, sd))
        if n < 1e-9:
            return
        st.T_base_object = st.T_base_object.copy()
        st.T_base_object[:3, 3] += axis / n * shift

    def _pose_arg(self, name: str, pose) -> np.ndarray:
        arr = np.asarray(pose, dtype=float)
        if arr.shape == (3,):
            x, y, yaw = (check_finite_scalar(v, f"{name} pose") for v in arr)
            c, s = math.cos(yaw), math.sin(yaw)
            return make_transform([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
                                  [x, y, self.table_z + self._bars[name].height])
        if arr.shape == (4, 4):
            return check_transform(arr, f"{name} pose")
        raise ValueError(f"pose of {name!r} must be (x, y, yaw) or a (4, 4) transform, got shape {arr.shape}")

    def _reason(self, st: ObjectState) -> str:
        if st.grasp_time is None:
            misses = [f"{s} gripper: {m}" for s, m in self._last_miss.items() if m]
            return "not grasped" + (": " + " | ".join(misses) if misses else " (grippers never closed on both ends)")
        if st.dropped:
            return str(st.first_events.get(EventKind.DROPPED, "dropped"))
        if not st.sg:
            return f"grasped but not lifted {self.tol.lift_min:.3f} m (max lift {st.max_lift:.3f} m)"
        if st.dragged:
            return str(st.first_events.get(EventKind.DRAGGED, "dragged"))
        if not st.placed:
            return "not placed (still held)" if st.status is ObjectStatus.HELD else "not placed"
        return ""

    def _update_clamp(self, side: str, gi: GripperInput, t: float, events: List[WorldEvent]) -> None:
        clamp = self._clamps[side]
        gap, thick_eps = gi.gap, self.tol.contact_eps
        if clamp is not None and clamp.clamped:
            if gap > clamp.end.thickness + thick_eps:
                self._clamps[side] = None
                self._release(side, clamp, gi, t, events)
            return
        if clamp is not None:  # latched, not yet clamped: still between the fingers?
            T_e = self.end_pose(clamp.end.object_name, clamp.end.index)
            chk = _end_check(gi.T_base_gripper, clamp.latched_gap, T_e, clamp.end, self.geometry, self.tol)
            if not chk.ok:
                self._clamps[side] = clamp = None
            elif gap <= clamp.end.thickness + thick_eps:
                clamp.clamped = True
                clamp.offset_at_clamp = chk.offset
                self.objects[clamp.end.object_name].clamp_offsets.setdefault(side, chk.offset.copy())
                clamp.tip_at_clamp = gi.T_base_gripper[:3, 3].copy()
                self._last_miss[side] = None
                events.append(WorldEvent(
                    clamp.end.object_name, EventKind.CLAMPED,
                    f"{side} gripper clamped end {clamp.end.index} (lateral {chk.offset[0] * 1000:+.1f} mm, along "
                    f"{chk.offset[1] * 1000:+.1f} mm, depth {-chk.offset[2] * 1000:.1f} mm, yaw "
                    f"{math.degrees(chk.yaw_error):+.1f} deg)"))
                self._on_clamp(side, clamp, gi, t, events)
                return
        if self._clamps[side] is None:
            self._try_latch(side, gi)
            prev = self._prev_gap[side]
            closing_past = prev is not None and prev > self.tol.edge_thickness >= gi.gap
            if self._clamps[side] is None and closing_past:
                chk = self.nearest_end_check(side, gi)
                if chk is not None:
                    self._miss_offsets.setdefault(side, chk.offset.copy())  # the first close on nothing
                self._last_miss[side] = ("closed on nothing" if chk is None else
                                         f"closed on nothing near {chk.end.object_name} end {chk.end.index}: "
                                         f"{chk.describe_failures()}")

    def _try_latch(self, side: str, gi: GripperInput) -> None:
        if gi.gap < self.tol.edge_thickness:
            return  # the fingers are too closed to straddle any rib
        other = self._clamps[other_side(side)]
        for name, st in self.objects.items():
            for end in self._ends[name]:
                if other is not None and other.end is end:
                    continue
                T_e = self.end_pose(name, end.index)
                if np.linalg.norm(T_e[:3, 3] - gi.T_base_gripper[:3, 3]) > _LATCH_RADIUS_M:
                    continue  # far away: no need for the full check
                chk = _end_check(gi.T_base_gripper, gi.gap, T_e, end, self.geometry, self.tol)
                if chk.ok:
                    self._clamps[side] = _Clamp(end=end, latched_gap=gi.gap)
                    return

    def _on_clamp(self, side: str, clamp: _Clamp, gi: GripperInput, t: float, events: List[WorldEvent]) -> None:
        st = self.objects[clamp.end.object_name]
        if self.errors is not None:
            self._pad_shift(st, gi, self.errors.object_shift_close_sd_m)
        other = self._clamps[other_side(side)]
        both = other is not None and other.clamped and other.end.object_name == st.name
        if not both:
            if st.status is ObjectStatus.RESTING:
                st.status, st.single_side = ObjectStatus.SINGLE, side
                st.single_start = self._single_start(st, clamp, gi)
            return
        # both ends clamped: the ribs centre in the fingers; the rest is strain
        left = clamp if side == "left" else other
        right = other if side == "left" else clamp
        shift = np.zeros(3)
        for c in (left, right):
            R_be = self.end_pose(st.name, c.end.index)[:3, :3]
            shift += R_be[:, 0] * c.offset_at_clamp[0] / 2.0
        shift[2] = 0.0
        st.T_base_object = st.T_base_object.copy()
        st.T_base_object[:3, 3] += shift
        tip_dist = float(np.linalg.norm((left.tip_at_clamp - right.tip_at_clamp)[:2]))
        ribs = [self.end_pose(st.name, c.end.index)[:2, 3] for c in (left, right)]
        st.strain = tip_dist - float(np.linalg.norm(ribs[0] - ribs[1]))
        st.status, st.single_side, st.single_start = ObjectStatus.HELD, None, None
        st.grasp_time = t
        events.append(WorldEvent(st.name, EventKind.HELD, f"held by both grippers (strain {st.strain * 1000:+.1f} mm)"))

    def _single_start(self, st, clamp, gi):
        other_end = self._ends[st.name][1 - clamp.end.index]
        return (gi.T_base_gripper[:3, 3].copy(), self.end_pose(st.name, clamp.end.index)[:2, 3].copy(),
                self.end_pose(st.name, other_end.index)[:2, 3].copy())

    def _update_object(self, st: ObjectState, g: Mapping[str, GripperInput], t: float,
                       events: List[WorldEvent]) -> None:
        bar = self._bars[st.name]
        if st.status is ObjectStatus.HELD and st.T_left_object is None:
            T_l, T_r = g["left"].T_base_gripper, g["right"].T_base_gripper
            st.T_left_object = compose(invert_transform(T_l), st.T_base_object)
            st.T_left_right = compose(invert_transform(T_l), T_r)
            st.grasp_distance = float(np.linalg.norm(T_r[:3, 3] - T_l[:3, 3]))
        if st.status is ObjectStatus.HELD:
            T_l, T_r = g["left"].T_base_gripper, g["right"].T_base_gripper
            st.T_base_object = T_l @ st.T_left_object
            lift = float(st.T_base_object[2, 3] - (self.table_z + bar.height))
            st.max_lift = max(st.max_lift, lift)
            if st.max_lift >= self.tol.lift_min and not st.sg:
                st.sg = True
                events.append(WorldEvent(st.name, EventKind.LIFTED,
                                         f"lifted {self.tol.lift_min * 1000:.0f} mm while held (SG)"))
            d = float(np.linalg.norm(T_r[:3, 3] - T_l[:3, 3])) - st.grasp_distance
            rot = _relative_rotation_angle(st.T_left_right[:3, :3], T_l[:3, :3].T @ T_r[:3, :3])
            st.max_stretch, st.max_squeeze = max(st.max_stretch, d), max(st.max_squeeze, -d)
            st.max_hold_rotation = max(st.max_hold_rotation, rot)
            if d > self.tol.stretch_tolerance:
                st.dropped = True
                events.append(WorldEvent(st.name, EventKind.DROPPED,
                                         f"dropped: gripper distance grew {d * 1000:.1f} mm > "
                                         f"{self.tol.stretch_tolerance * 1000:.1f} mm, pulled out of the right "
                                         "gripper"))
                self._clamps["right"] = None
                self._fall(st)
                return
            if not st.dragged and d < -self.tol.squeeze_tolerance:
                st.dragged = True
                events.append(WorldEvent(st.name, EventKind.DRAGGED,
                                         f"dragged: gripper distance shrank {-d * 1000:.1f} mm > "
                                         f"{self.tol.squeeze_tolerance * 1000:.1f} mm, the bar pivots in the grip"))
            if not st.dragged and rot > self.tol.rotation_tolerance:
                st.dragged = True
                events.append(WorldEvent(st.name, EventKind.DRAGGED,
                                         f"dragged: grippers rotated {math.degrees(rot):.1f} deg relative to "
                                         f"each other (> {math.degrees(self.tol.rotation_tolerance):.1f} deg)"))
        elif st.status is ObjectStatus.SINGLE:
            self._drag_single(st, g[st.single_side], events)

    def _drag_single(self, st: ObjectState, gi: GripperInput, events: List[WorldEvent]) -> None:
        clamp = self._clamps[st.single_side]
        tip0, end0_xy, pivot_xy = st.single_start
        tip = gi.T_base_gripper[:3, 3]
        moved = tip - tip0
        new_end = end0_xy + moved[:2]
        self._place_end(st, clamp.end.index, new_end, pivot_xy)
        disp = max(float(np.linalg.norm(moved[:2])), float(moved[2]))
        if not st.dragged and disp > self.tol.drag_tolerance:
            st.dragged = True
            events.append(WorldEvent(st.name, EventKind.DRAGGED,
                                     f"dragged: only the {st.single_side} gripper holds end "
                                     f"{clamp.end.index}; it moved the end {disp * 1000:.1f} mm"))

    def _place_end(self, st: ObjectState, index: int, end_xy, other_xy) -> None:
        """Bar flat on the table with end ``index`` moved to ``end_xy``; the other end, which was
        at ``other_xy``, is pulled along the bar's new direction (a rigid bar dragged by one end)."""
        ends = self._ends[st.name]
        span = float(np.linalg.norm(ends[1].T_object_end[:2, 3] - ends[0].T_object_end[:2, 3]))
        p_end = np.asarray(end_xy, float)
        v = np.asarray(other_xy, float) - p_end
        n = float(np.linalg.norm(v))
        if n < 1e-9 or span < 1e-9:
            return
        pts = {index: p_end, 1 - index: p_end + v / n * span}
        z = self.table_z + self._bars[st.name].height
        st.T_base_object = _pose_from_ends(pts[0], pts[1], ends[0].T_object_end, ends[1].T_object_end, z)

    def _fall(self, st: ObjectState) -> None:
        st.T_base_object = rest_pose(st.T_base_object, self.table_z, self._bars[st.name].height)
        st.status, st.T_left_object, st.T_left_right = ObjectStatus.RESTING, None, None
        for s in SIDES:
            c = self._clamps[s]
            if c is not None and c.end.object_name == st.name:
                self._clamps[s] = None

    def _release(self, side: str, clamp: _Clamp, gi: GripperInput, t: float, events: List[WorldEvent]) -> None:
        st = self.objects[clamp.end.object_name]
        events.append(WorldEvent(st.name, EventKind.RELEASED, f"{side} gripper released end {clamp.end.index}"))
        if self.errors is not None:
            self._pad_shift(st, gi, self.errors.object_shift_open_sd_m)
        if st.status is ObjectStatus.HELD:
            if st.release_lift is None:
                st.release_lift = float(st.T_base_object[2, 3] - (self.table_z + self._bars[st.name].height))
            st.T_base_object = rest_pose(st.T_base_object, self.table_z, self._bars[st.name].height)
            st.T_left_object = st.T_left_right = None
            other = self._clamps[other_side(side)]
            if other is not None and other.clamped and other.end.object_name == st.name:
                st.status, st.single_side = ObjectStatus.SINGLE, other_side(side)
                st.single_start = self._single_start(st, other, self._inputs[other_side(side)])
            else:
                st.status = ObjectStatus.RESTING
            st.release_time = t
            st.placed = st.status is ObjectStatus.RESTING
        elif st.status is ObjectStatus.SINGLE and st.single_side == side:
            st.status, st.single_side, st.single_start = ObjectStatus.RESTING, None, None
            st.placed = st.grasp_time is not None
        self._start_contact(side, clamp, st, gi, events)

    def _start_contact(self, side: str, clamp: _Clamp, st: ObjectState, gi: GripperInput,
                       events: List[WorldEvent]) -> None:
        strained = st.grasp_time is not None and abs(st.strain) > self.tol.strain_tolerance
        cause = (f"grasp strain {abs(st.strain) * 1000:.1f} mm > {self.tol.strain_tolerance * 1000:.1f} mm: "
                 f"the {side} pad sticks to the rib on release") if strained else ""
        other_end = self._ends[st.name][1 - clamp.end.index]
        self._contacts[side] = _Contact(end=clamp.end, cause=cause, tip_start=gi.T_base_gripper[:3, 3].copy(),
                                        end_start_xy=self.end_pose(st.name, clamp.end.index)[:2, 3].copy(),
                                        other_xy=self.end_pose(st.name, other_end.index)[:2, 3].copy(),
                                        sticky=strained)

    def _update_contact(self, side: str, gi: GripperInput, events: List[WorldEvent]) -> None:
        c = self._contacts[side]
        if c is None:
            return
        st = self.objects[c.end.object_name]
        if st.status is ObjectStatus.HELD:  # grasped again: the clamp logic owns it
            self._contacts[side] = None
            return
        p = _inv(self.end_pose(st.name, c.end.index)) @ np.append(gi.T_base_gripper[:3, 3], 1.0)
        tip = gi.T_base_gripper[:3, 3]
        below_top = float(-p[2]) > 0.0
        if not c.sticky and not c.pushing and below_top:
            clearance = (gi.gap - c.end.thickness) / 2.0
            left_its_place = float(np.linalg.norm(tip - c.tip_start)) > self.tol.contact_eps
            if clearance < self.tol.release_clearance and left_its_place:
                c.sticky, c.tip_start = True, tip.copy()
                c.cause = (f"the {side} fingers were not open ({clearance * 1000:.1f} mm clearance < "
                           f"{self.tol.release_clearance * 1000:.1f} mm) as the gripper left")
            elif abs(float(p[0])) > clearance + self.tol.contact_eps:
                c.pushing, c.tip_start = True, tip.copy()
                c.cause = f"the {side} retreat moved the finger sideways into the rib"
        moved = tip - c.tip_start
        if c.sticky or (c.pushing and below_top):
            self._place_end(st, c.end.index, c.end_start_xy + moved[:2], c.other_xy)
            rise = float(moved[2]) if c.sticky else 0.0
            if not st.dragged and max(rise, float(np.linalg.norm(moved[:2]))) > self.tol.drag_tolerance:
                st.dragged = True
                events.append(WorldEvent(st.name, EventKind.DRAGGED,
                                         f"dragged: {c.cause}; end {c.end.index} carried {max(rise, 0.0) * 1000:.0f} "
                                         f"mm up, {np.linalg.norm(moved[:2]) * 1000:.1f} mm sideways"))
            if c.sticky and rise >= self.tol.stick_lift:
                self._contacts[side] = None  # the end falls back where it is
                return
        if not below_top and not c.sticky:
            self._contacts[side] = None


def intended_place(T_start: np.ndarray, place_offset) -> Tuple[float, float, float]:
    """(x, y, yaw) in base [m, rad] of a bar that started at ``T_start`` (4, 4) and is to be
    placed ``place_offset`` = (dx, dy) or (dx, dy, dyaw) away from it (the offset is in base, not
    in the bar's frame: the grasp goal's place_offset)."""
    T_start = check_transform(T_start, "T_start")
    offset = np.asarray(place_offset, dtype=float).reshape(-1)
    if offset.size not in (2, 3) or not np.all(np.isfinite(offset)):
        raise ValueError(f"place_offset must be 2 or 3 finite numbers (dx, dy[, dyaw]), got {place_offset!r}")
    dyaw = float(offset[2]) if offset.size == 3 else 0.0
    return float(T_start[0, 3] + offset[0]), float(T_start[1, 3] + offset[1]), yaw_of(T_start) + dyaw


def _side(side: str) -> str:
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return side
