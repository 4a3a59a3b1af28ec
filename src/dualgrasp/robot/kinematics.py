"""Baxter kinematics on KDL, built from the URDF (pure: no rospy).

The URDF (``urdf/baxter.urdf``, or a robot's own ``/robot_description`` through
:meth:`RobotModel.from_xml`) is the one source of the geometry: it is parsed with Python's XML
parser and turned into PyKDL chains, and KDL does forward kinematics
(``ChainFkSolverPos_recursive``), Jacobians (``ChainJntToJacSolver``) and numeric inverse
kinematics (``ChainIkSolverPos_LMA``, what Baxter's simulator and baxter_pykdl use).

Conventions: metres, radians (REP-103). ``T_a_b`` is a (4, 4) homogeneous transform mapping
points in frame ``b`` to frame ``a`` (as ``dualgrasp.transforms``); the root frame is ``base``.
Arm joint vectors are (7,) in SDK order s0 s1 e0 e1 w0 w1 w2 (``left_s0`` ... ``left_w2``).
Quaternions, where any appear, are (x, y, z, w).

Typical use::

    model = load_urdf()
    T_base_grip = model.fk("left", NEUTRAL_Q)              # left_gripper in base
    res = model.ik("left", T_base_grip, seed=NEUTRAL_Q)    # IKResult(success=True, q=...)

Tool offsets: ``RobotModel.from_xml(robot_xml, tool_offsets={"left": 0.1327})`` (or
``model.with_tool_offsets(...)``) moves ``<side>_gripper`` that far along the hand's z, so a
real robot's URDF without a gripper fragment (``<side>_gripper`` 0.025 m past the hand) plans
with the fingertips as tip; :mod:`dualgrasp.robot.tool_frame` checks the result.

Mount corrections: ``model.with_mount_correction({"right": Z})`` moves the
``<side>_torso_arm_mount`` origin so that every frame of that arm is ``Z @`` its URDF pose in
``base`` (Z = T_seen_urdf, an arm alignment: the arm as the left hand camera sees it); FK, the
Jacobian and IK of that arm then refer to the corrected arm (``fk' = Z @ fk``,
``ik'(T) = ik(inv(Z) @ T)``). Tool offsets and mount corrections compose in either order.
"""
from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import PyKDL as kdl
from scipy.spatial.transform import Rotation

from dualgrasp.errors import KinematicsError
from dualgrasp.resources import package_file
from dualgrasp.robot.spec import ARM_JOINT_SUFFIXES, SIDES, arm_mount_joint
from dualgrasp.transforms import axis_rotation, invert_transform
from dualgrasp.validation import check_finite_array, check_finite_scalar, check_positive, check_transform

__all__ = [
    "NEUTRAL_Q",
    "DEFAULT_URDF_PATH",
    "JointSpec",
    "IKResult",
    "RobotModel",
    "load_urdf",
    "parse_joints",
    "pose_errors",
]

#: baxter_interface ``Limb.move_to_neutral`` angles [rad], the same for both arms.
NEUTRAL_Q = np.array([0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])
DEFAULT_URDF_PATH = package_file("urdf", "baxter.urdf")

_MOVING_TYPES = ("revolute", "continuous", "prismatic")
_SUPPORTED_TYPES = _MOVING_TYPES + ("fixed",)
# A joint value this far outside its limits is treated as on the limit (numerical noise).
_LIMIT_SLACK_RAD = 1e-9
# LMA weights of the task-space error (x y z [m], rx ry rz [rad]): rotation is weighted less
# than KDL's unit weight so that the solver reaches position first (as KDL's own default does),
# but not so little that a converged solution misses the 1e-3 rad rotation tolerance.
_LMA_WEIGHTS = np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1])
_LMA_EPS = 1e-6
_LMA_MAX_ITER = 200
# LMA ignores joint limits: an out-of-limit answer is clipped and re-solved this many times.
_PROJECTION_ROUNDS = 3
# IK restarts 1.._NEAR_SEED_RESTARTS-1 start near the seed, later ones uniformly within limits.
_NEAR_SEED_RESTARTS = 7
# KDL SolverI::E_NOERROR (PyKDL does not export the error codes).
_KDL_E_NOERROR = 0


@dataclass(frozen=True)
class JointSpec:
    """One URDF joint.

    ``origin`` is ``T_parent_jointframe`` (4, 4) at zero joint value; ``axis`` (3,) is in the joint
    frame; limits are in rad (or m for prismatic joints), velocity in rad/s (m/s), effort in Nm
    (N). ``mimic`` is ``(master_joint_name, multiplier, offset)`` or None.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    velocity: float
    effort: float
    mimic: Optional[Tuple[str, float, float]] = None

    @property
    def is_fixed(self) -> bool:
        return self.type == "fixed"


@dataclass(frozen=True)
class IKResult:
    """Outcome of :meth:`RobotModel.ik`.

    ``success`` is True only when FK of ``q`` matches the target within the tolerances and ``q`` is
    within the joint limits. On failure ``q`` is the closest attempt (within limits) and is NOT a
    solution: never command it. ``position_error`` [m] and ``orientation_error`` [rad] are those
    of ``q``; ``iterations`` counts solver attempts (1 + restarts used); ``branch_jump`` is
    max |q - seed| [rad] and ``branch_changed`` is ``branch_jump > branch_threshold``: the
    solution lies on a different arm configuration than the seed (the paper's A->B / B->A flip).
    """

    success: bool
    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    branch_jump: float
    branch_changed: bool
    message: str


# ----------------------------------------------------------------------------- URDF parsing

def _floats(text: Optional[str], n: int, what: str) -> np.ndarray:
    if text is None:
        return np.zeros(n)
    try:
        vals = np.array([float(x) for x in text.split()])
    except ValueError:
        raise ValueError(f"URDF: {what} must be {n} numbers, got {text!r}") from None
    if vals.size != n or not np.all(np.isfinite(vals)):
        raise ValueError(f"URDF: {what} must be {n} finite numbers, got {text!r}")
    return vals


def _origin_matrix(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    # URDF rpy is fixed-axis roll about x, then pitch about y, then yaw about z: R = Rz Ry Rx.
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


def _parse_joint(elem: ET.Element) -> JointSpec:
    name = elem.get("name")
    jtype = elem.get("type")
    if not name or not jtype:
        raise ValueError("URDF: a <joint> lacks its name or type attribute")
    parent, child = elem.find("parent"), elem.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise ValueError(f"URDF: joint {name!r} lacks <parent link> or <child link>")
    origin_el = elem.find("origin")
    xyz = _floats(origin_el.get("xyz") if origin_el is not None else None, 3, f"joint {name} origin xyz")
    rpy = _floats(origin_el.get("rpy") if origin_el is not None else None, 3, f"joint {name} origin rpy")
    axis_el = elem.find("axis")
    axis = _floats(axis_el.get("xyz"), 3, f"joint {name} axis") if axis_el is not None else np.array([1.0, 0, 0])
    lower, upper, velocity, effort = -math.inf, math.inf, math.inf, math.inf
    limit_el = elem.find("limit")
    if limit_el is not None:
        lower = float(limit_el.get("lower", 0.0))
        upper = float(limit_el.get("upper", 0.0))
        velocity = float(limit_el.get("velocity", math.inf))
        effort = float(limit_el.get("effort", math.inf))
    if jtype == "continuous":
        lower, upper = -math.inf, math.inf
    elif jtype in ("revolute", "prismatic") and limit_el is None:
        raise ValueError(f"URDF: {jtype} joint {name!r} needs a <limit>")
    mimic = None
    mimic_el = elem.find("mimic")
    if mimic_el is not None:
        mimic = (mimic_el.get("joint"), float(mimic_el.get("multiplier", 1.0)), float(mimic_el.get("offset", 0.0)))
    if jtype in _MOVING_TYPES:
        norm = np.linalg.norm(axis)
        if norm < 1e-12:
            raise ValueError(f"URDF: joint {name!r} has a zero axis")
        axis = axis / norm
    return JointSpec(name, jtype, parent.get("link"), child.get("link"), _origin_matrix(xyz, rpy),
                     axis, lower, upper, velocity, effort, mimic)


# ----------------------------------------------------------------------------- KDL helpers

def _kdl_frame(T: np.ndarray) -> kdl.Frame:
    R = T[:3, :3]
    rot = kdl.Rotation(R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2])
    return kdl.Frame(rot, kdl.Vector(T[0, 3], T[1, 3], T[2, 3]))


def _numpy_frame(F: kdl.Frame) -> np.ndarray:
    T = np.eye(4)
    for i in range(3):
        for j in range(3):
            T[i, j] = F.M[i, j]
        T[i, 3] = F.p[i]
    return T


def _kdl_segment(j: JointSpec) -> kdl.Segment:
    """The KDL segment of a URDF joint: pose(q) = origin * motion(q about/along axis)."""
    f_tip = _kdl_frame(j.origin)
    if j.is_fixed:
        return kdl.Segment(j.child, kdl.Joint(j.name, kdl.Joint.Fixed), f_tip)
    # KDL wants the axis in the parent frame, through the joint origin.
    axis_parent = j.origin[:3, :3] @ j.axis
    jtype = kdl.Joint.TransAxis if j.type == "prismatic" else kdl.Joint.RotAxis
    joint = kdl.Joint(j.name, f_tip.p, kdl.Vector(*axis_parent), jtype)
    return kdl.Segment(j.child, joint, f_tip)


def _jnt_array(values: Sequence[float]) -> kdl.JntArray:
    arr = kdl.JntArray(len(values))
    for i, v in enumerate(values):
        arr[i] = float(v)
    return arr


def pose_errors(T_target, T_actual) -> Tuple[float, float]:
    """(position error [m], orientation error [rad]) between two (4, 4) transforms in one frame.

    Raises:
        ValueError: either is not a rigid transform.
    """
    A = check_transform(T_target, "T_target")
    B = check_transform(T_actual, "T_actual")
    pos = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    cos_angle = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0
    # acos loses precision near 0; use the skew part for small angles.
    skew = A[:3, :3].T @ B[:3, :3]
    sin_angle = 0.5 * np.linalg.norm([skew[2, 1] - skew[1, 2], skew[0, 2] - skew[2, 0], skew[1, 0] - skew[0, 1]])
    return pos, float(math.atan2(sin_angle, cos_angle))


def _needs_polish(pos_err: float, rot_err: float, pos_tol: float, rot_tol: float) -> bool:
    """True when an IK answer is near the goal (within 100x the tolerances) but not well inside
    them (more than a tenth of a tolerance off)."""
    near = pos_err < 100 * pos_tol and rot_err < 100 * rot_tol
    return near and (pos_err > 0.1 * pos_tol or rot_err > 0.1 * rot_tol)


class _ChainSolvers:
    """KDL chain from one frame to another with its solvers, and the URDF joints it moves."""

    def __init__(self, chain: kdl.Chain, joint_specs: List[JointSpec]):
        self.chain = chain
        self.joints = joint_specs  # moving joints in chain order
        self.fk = kdl.ChainFkSolverPos_recursive(chain)
        self.jac = kdl.ChainJntToJacSolver(chain)
        self._ik = None

    @property
    def ik(self) -> kdl.ChainIkSolverPos_LMA:
        if self._ik is None:
            self._ik = kdl.ChainIkSolverPos_LMA(self.chain, _LMA_WEIGHTS, _LMA_EPS, _LMA_MAX_ITER)
        return self._ik

    def pose(self, q: Sequence[float]) -> np.ndarray:
        F = kdl.Frame()
        ret = self.fk.JntToCart(_jnt_array(q), F)
        if ret < 0:
            raise KinematicsError(f"KDL forward kinematics failed (error {ret})")
        return _numpy_frame(F)


# ----------------------------------------------------------------------------- the model

class RobotModel:
    """Kinematic tree of a URDF (Baxter's) with KDL FK, Jacobian and IK for the two arms.

    Build it with :func:`load_urdf` (file) or :meth:`from_xml` (a ``/robot_description`` string).
    Instances are not thread-safe (KDL solvers keep internal state): use one per thread.
    """

    def __init__(self, joints: Sequence[JointSpec], links: Sequence[str], name: str = "robot",
                 tool_offsets: Optional[Mapping[str, float]] = None,
                 mount_corrections: Optional[Mapping[str, np.ndarray]] = None,
                 joint_offsets: Optional[Mapping[str, np.ndarray]] = None):
        self.name = name
        self._urdf_joints = list(joints)
        self._joints: Dict[str, JointSpec] = {}
        self._parent_joint: Dict[str, JointSpec] = {}
        self._links = list(links)
        for j in joints:
            if j.name in self._joints:
                raise ValueError(f"URDF: duplicate joint {j.name!r}")
            if j.child in self._parent_joint:
                raise ValueError(f"URDF: link {j.child!r} has two parent joints")
            if j.type not in _SUPPORTED_TYPES:
                raise ValueError(f"URDF: joint {j.name!r} has unsupported type {j.type!r}")
            self._joints[j.name] = j
            self._parent_joint[j.child] = j
        link_set = set(self._links)
        for j in joints:
            for link in (j.parent, j.child):
                if link not in link_set:
                    raise ValueError(f"URDF: joint {j.name!r} refers to unknown link {link!r}")
            if j.mimic is not None and j.mimic[0] not in self._joints:
                raise ValueError(f"URDF: joint {j.name!r} mimics unknown joint {j.mimic[0]!r}")
        roots = [link for link in self._links if link not in self._parent_joint]
        if len(roots) != 1:
            raise ValueError(f"URDF: expected one root link, found {roots}")
        self.root = roots[0]
        self._tool_offsets = self._shift_tool_frames(tool_offsets or {})
        self._mount_corrections = self._correct_mounts(mount_corrections or {})
        self._joint_offsets = self._offset_joints(joint_offsets or {})
        self._segments = {name: _kdl_segment(j) for name, j in self._joints.items()}
        self._chains: Dict[Tuple[str, str], _ChainSolvers] = {}
        self._reach_cache: Dict[Tuple[str, str], Tuple[np.ndarray, float, np.ndarray]] = {}

    def _shift_tool_frames(self, tool_offsets: Mapping[str, float]) -> Dict[str, float]:
        """Move each ``<side>_gripper`` ``tool_offsets[side]`` m along ``<side>_hand``'s z by
        changing the origin of its (fixed) parent joint; returns the offsets per side."""
        offsets = {}
        for side, offset in dict(tool_offsets).items():
            self._check_side(side)
            d = check_finite_scalar(offset, f"tool_offsets[{side!r}]")
            offsets[side] = d
            if d == 0.0:
                continue
            hand, tip = f"{side}_hand", f"{side}_gripper"
            if tip not in self._parent_joint:
                raise ValueError(f"tool offset for {side}: the URDF has no frame {tip!r}")
            path = self._path_joints(hand, tip)
            if any(not j.is_fixed for j in path):
                raise ValueError(f"tool offset for {side}: {hand} -> {tip} moves joints "
                                 f"{[j.name for j in path if not j.is_fixed]}")
            T_hand_parent = np.eye(4)
            for j in path[:-1]:
                T_hand_parent = T_hand_parent @ j.origin
            shift = np.eye(4)
            shift[2, 3] = d
            endpoint = path[-1]
            origin = invert_transform(T_hand_parent) @ shift @ T_hand_parent @ endpoint.origin
            moved = replace(endpoint, origin=origin)
            self._joints[endpoint.name] = moved
            self._parent_joint[endpoint.child] = moved
        return offsets

    def _correct_mounts(self, corrections: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
        """Move each ``<side>_torso_arm_mount`` origin so that the arm's frames are
        ``corrections[side] @`` their URDF poses in base; returns the corrections per side.

        With ``T_base_parent`` the (fixed) pose of the mount joint's parent link in base, the new
        origin is ``inv(T_base_parent) @ Z @ T_base_parent @ origin``: then
        ``T_base_mount' = T_base_parent @ origin' = Z @ T_base_mount``, and every frame below
        the mount follows."""
        if not isinstance(corrections, Mapping):
            raise ValueError(f"mount corrections must be a mapping side -> (4, 4), got {type(corrections).__name__}")
        out = {}
        for side, Z in corrections.items():
            self._check_side(side)
            Z = check_transform(Z, f"mount_corrections[{side!r}]").copy()
            Z[:3, :3] = Rotation.from_matrix(Z[:3, :3]).as_matrix()  # exactly orthonormal for KDL
            out[side] = Z
            if np.array_equal(Z, np.eye(4)):
                continue
            name = arm_mount_joint(side)
            if name not in self._joints:
                raise ValueError(f"mount correction for {side}: the URDF has no joint {name!r}")
            mount = self._joints[name]
            path = self._path_joints(self.base_frame, mount.parent)
            if any(not j.is_fixed for j in path):
                raise ValueError(f"mount correction for {side}: {self.base_frame} -> {mount.parent} moves joints "
                                 f"{[j.name for j in path if not j.is_fixed]}")
            T_base_parent = np.eye(4)
            for j in path:
                T_base_parent = T_base_parent @ j.origin
            origin = invert_transform(T_base_parent) @ Z @ T_base_parent @ mount.origin
            moved = replace(mount, origin=origin)
            self._joints[name] = moved
            self._parent_joint[mount.child] = moved
        return out

    def _offset_joints(self, offsets: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
        """Turn each arm joint's zero by ``offsets[side][i]`` [rad] (SDK order s0 .. w2): its
        origin becomes ``origin @ R(axis, d)``, so that the joint at q is placed where the URDF's
        is at q + d (rotations about one axis commute); returns the offsets per side."""
        if not isinstance(offsets, Mapping):
            raise ValueError(f"joint offsets must be a mapping side -> (7,), got {type(offsets).__name__}")
        out = {}
        for side, d in offsets.items():
            self._check_side(side)
            d = check_finite_array(d, f"joint_offsets[{side!r}]", shape=(7,)).copy()
            out[side] = d
            for name, value in zip(self.arm_joint_names(side), d):
                if value == 0.0:
                    continue
                if name not in self._joints:
                    raise ValueError(f"joint offset for {side}: the URDF has no joint {name!r}")
                joint = self._joints[name]
                if joint.type not in ("revolute", "continuous"):
                    raise ValueError(f"joint offset for {side}: joint {name!r} is {joint.type}, not revolute")
                moved = replace(joint, origin=joint.origin @ axis_rotation(joint.axis, value))
                self._joints[name] = moved
                self._parent_joint[joint.child] = moved
        return out

    # --------------------------------------------------------------- construction
    @classmethod
    def from_xml(cls, xml: str, tool_offsets: Optional[Mapping[str, float]] = None) -> "RobotModel":
        """Model of a URDF XML string (e.g. the ``/robot_description`` parameter).

        ``tool_offsets`` ({side: m}) moves ``<side>_gripper`` that far along ``<side>_hand``'s z
        (see :meth:`with_tool_offsets`).

        Raises:
            ValueError: not valid XML, not a <robot>, or an inconsistent/unsupported tree; an
                offset for a side without a ``<side>_gripper`` fixed to its hand.
        """
        if not isinstance(xml, (str, bytes)) or not xml:
            raise ValueError("URDF xml must be a non-empty string")
        try:
            root = ET.fromstring(xml)
        except ET.ParseError as exc:
            raise ValueError(f"URDF is not valid XML: {exc}") from None
        if root.tag != "robot":
            raise ValueError(f"URDF root element must be <robot>, got <{root.tag}>")
        links = [el.get("name") for el in root.findall("link")]
        if any(not n for n in links):
            raise ValueError("URDF: a <link> lacks its name")
        joints = [_parse_joint(el) for el in root.findall("joint")]
        return cls(joints, links, name=root.get("name", "robot"), tool_offsets=tool_offsets)

    def with_tool_offsets(self, tool_offsets: Mapping[str, float]) -> "RobotModel":
        """A model of the same URDF whose ``<side>_gripper`` frames sit ``tool_offsets[side]`` m
        further along ``<side>_hand``'s z (offsets replace, not add to, this model's; its mount
        corrections, :meth:`with_mount_correction`, are kept).

        So a planner can use a real robot's ``/robot_description`` (calibrated arm mounts, but
        ``<side>_gripper`` only 0.025 m past the hand when no gripper fragment was sent) with the
        fingertips as its tip: FK, Jacobian, IK, frame_transform and all_transforms of
        ``<side>_gripper`` all refer to the moved frame. The robot's own ``<side>_gripper`` (tf,
        endpoint_state, the IK service) stays where the robot's URDF has it: convert with
        :meth:`tool_offset` when talking to those.

        Raises:
            ValueError: bad side, non-finite offset, no ``<side>_gripper`` fixed to the hand.
        """
        return RobotModel(self._urdf_joints, self._links, name=self.name, tool_offsets=tool_offsets,
                          mount_corrections=self._mount_corrections, joint_offsets=self._joint_offsets)

    def with_mount_correction(self, corrections: Mapping[str, np.ndarray]) -> "RobotModel":
        """A model of the same URDF whose arms are moved rigidly in ``base``: every frame of arm
        ``side`` (``<side>_arm_mount``, its links, hand, gripper, hand camera, fingers) is
        ``corrections[side] @`` its URDF pose (``corrections[side]`` = Z = ``T_seen_urdf``
        (4, 4), e.g. an arm alignment: the arm's poses as the left hand camera sees them).

        Done by moving the origin of ``<side>_torso_arm_mount`` (whatever its parent link), so
        FK, Jacobian, IK, frame_transform and all_transforms agree: ``fk'(q) = Z @ fk(q)`` and
        ``ik'(T) = ik(inv(Z) @ T)``. Frame names, joint limits and this model's tool offsets are
        kept (the two compose in either order); ``corrections`` replace, not add to, this
        model's (a side left out is uncorrected; the identity leaves the URDF as it is).

        Raises:
            ValueError: bad side, a correction that is not a rigid (4, 4) transform, no
                ``<side>_torso_arm_mount``, or one whose parent moves relative to base.
        """
        return RobotModel(self._urdf_joints, self._links, name=self.name, tool_offsets=self._tool_offsets,
                          mount_corrections=corrections, joint_offsets=self._joint_offsets)

    def with_joint_offsets(self, offsets: Mapping[str, np.ndarray]) -> "RobotModel":
        """A model of the same URDF whose arm joints have their zeros moved: joint i of arm
        ``side`` at angle q sits where the URDF's sits at ``q + offsets[side][i]`` (``offsets``:
        {side: (7,) [rad], SDK order s0 .. w2}, e.g. the left arm's joint zeros that
        calibrate_hand_camera estimates). So ``fk'(q) = fk(q + d)`` and ``ik'(T) = ik(T) - d``
        for every frame below the joint (hand, gripper, hand camera); the joint limits stay the
        robot's (they bound the angles the robot reads and is commanded). Tool offsets and mount
        corrections are kept; ``offsets`` replace, not add to, this model's.

        Raises:
            ValueError: bad side, not 7 finite numbers, a joint missing or not revolute.
        """
        return RobotModel(self._urdf_joints, self._links, name=self.name, tool_offsets=self._tool_offsets,
                          mount_corrections=self._mount_corrections, joint_offsets=offsets)

    def joint_offsets(self, side: str) -> np.ndarray:
        """The offsets (7,) [rad] of :meth:`with_joint_offsets` for ``side`` (a copy; zeros: none)."""
        d = self._joint_offsets.get(self._check_side(side))
        return np.zeros(7) if d is None else d.copy()

    def mount_correction(self, side: str) -> np.ndarray:
        """Z (4, 4) of :meth:`with_mount_correction` for ``side`` (a copy; the identity: none)."""
        Z = self._mount_corrections.get(self._check_side(side))
        return np.eye(4) if Z is None else Z.copy()

    def tool_offset(self, side: str) -> float:
        """How far this model moved ``<side>_gripper`` along the hand's z from the URDF [m] (0: not)."""
        return self._tool_offsets.get(self._check_side(side), 0.0)

    def tool_transform(self, side: str) -> np.ndarray:
        """``T_urdfgripper_tip`` (4, 4): this model's ``<side>_gripper`` (the planner's tip) in the
        URDF's own ``<side>_gripper`` (the robot's: tf, endpoint_state, the IK service). The
        identity without a tool offset; with offset d it is the hand's z shift by d expressed in
        the URDF gripper frame. A pose of the tip ``T_base_tip`` is the robot's gripper at
        ``T_base_tip @ inv(tool_transform(side))``; with a mount correction Z (which this
        transform, a hand-local one, does not include) the robot's gripper as its own URDF has it
        is at ``inv(Z) @ T_base_tip @ inv(tool_transform(side))``.

        Raises:
            ValueError: bad side; the URDF has no ``<side>_gripper`` fixed to ``<side>_hand``.
        """
        side = self._check_side(side)
        d = self.tool_offset(side)
        if d == 0.0:
            return np.eye(4)
        original = {j.name: j for j in self._urdf_joints}
        T_hand_grip = np.eye(4)
        for j in self._path_joints(f"{side}_hand", f"{side}_gripper"):
            T_hand_grip = T_hand_grip @ original[j.name].origin
        shift = np.eye(4)
        shift[2, 3] = d
        return invert_transform(T_hand_grip) @ shift @ T_hand_grip

    # --------------------------------------------------------------- introspection
    @property
    def frames(self) -> List[str]:
        """All link (frame) names, in URDF order."""
        return list(self._links)

    @property
    def base_frame(self) -> str:
        """Frame of fk/jacobian/ik poses: ``base`` (the tree root if there is no ``base``)."""
        return "base" if "base" in self._parent_joint or self.root == "base" else self.root

    @property
    def joints(self) -> List[JointSpec]:
        """All joints, in URDF order."""
        return list(self._joints.values())

    def joint(self, name: str) -> JointSpec:
        """The joint ``name``. Raises ValueError for an unknown name."""
        try:
            return self._joints[name]
        except KeyError:
            raise ValueError(f"unknown joint {name!r}") from None

    def movable_joint_names(self, include_mimic: bool = False) -> List[str]:
        """Names of the non-fixed joints (mimic joints only if ``include_mimic``), URDF order."""
        return [j.name for j in self._joints.values()
                if not j.is_fixed and (include_mimic or j.mimic is None)]

    @staticmethod
    def _check_side(side: str) -> str:
        if side not in SIDES:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        return side

    def arm_joint_names(self, side: str) -> List[str]:
        """``['<side>_s0', ..., '<side>_w2']`` in SDK order. Raises ValueError for a bad side."""
        self._check_side(side)
        names = [f"{side}_{s}" for s in ARM_JOINT_SUFFIXES]
        missing = [n for n in names if n not in self._joints]
        if missing:
            raise ValueError(f"URDF has no arm joints {missing}")
        return names

    def joint_limits(self, side: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower (7,) [rad], upper (7,) [rad], velocity (7,) [rad/s]) of one arm, SDK order."""
        specs = [self._joints[n] for n in self.arm_joint_names(side)]
        return (np.array([j.lower for j in specs]), np.array([j.upper for j in specs]),
                np.array([j.velocity for j in specs]))

    def resolve_frame(self, side: Optional[str], tip: str) -> str:
        """Frame name for ``tip``: ``'<side>_<tip>'`` if that frame exists, else ``tip`` itself.

        Raises:
            ValueError: neither is a frame of the model.
        """
        if not isinstance(tip, str) or not tip:
            raise ValueError(f"tip must be a non-empty frame name or suffix, got {tip!r}")
        tip = tip.lstrip("/")  # the real robot's camera frame_ids carry a leading slash
        if side is not None:
            candidate = f"{self._check_side(side)}_{tip}"
            if candidate in self._parent_joint or candidate == self.root:
                return candidate
        if tip in self._parent_joint or tip == self.root:
            return tip
        raise ValueError(f"unknown frame {tip!r}" + (f" (nor {side}_{tip})" if side else ""))

    # --------------------------------------------------------------- chains
    def _path_joints(self, root: str, tip: str) -> List[JointSpec]:
        """Joints from ``root`` down to ``tip``; ``root`` must be an ancestor of ``tip``."""
        path = []
        link = tip
        while link != root:
            j = self._parent_joint.get(link)
            if j is None:
                raise ValueError(f"frame {root!r} is not an ancestor of {tip!r}")
            path.append(j)
            link = j.parent
        return path[::-1]

    def _chain(self, root: str, tip: str) -> _ChainSolvers:
        key = (root, tip)
        if key not in self._chains:
            chain = kdl.Chain()
            moving = []
            for j in self._path_joints(root, tip):
                chain.addSegment(self._segments[j.name])
                if not j.is_fixed:
                    moving.append(j)
            self._chains[key] = _ChainSolvers(chain, moving)
        return self._chains[key]

    def _arm_chain(self, side: str, tip: str) -> Tuple[_ChainSolvers, str]:
        """Chain base -> tip of one arm; its moving joints must be a prefix of the arm joints."""
        frame = self.resolve_frame(side, tip)
        arm = self.arm_joint_names(side)
        solver = self._chain(self.base_frame, frame)
        names = [j.name for j in solver.joints]
        if names != arm[:len(names)]:
            raise ValueError(f"frame {frame!r} is not on the {side} arm chain (its path moves {names}); "
                             "use frame_transform() with a joint dict")
        return solver, frame

    def _check_q(self, q, name: str = "q") -> np.ndarray:
        return check_finite_array(q, name, shape=(7,))

    # --------------------------------------------------------------- kinematics
    def fk(self, side: str, q, tip: str = "gripper") -> np.ndarray:
        """``T_base_tip`` (4, 4) of an arm frame for arm angles ``q`` (7,) [rad], SDK order.

        ``tip`` is a frame suffix ('gripper', 'gripper_base', 'hand', 'hand_camera', 'wrist',
        'lower_elbow', ...) or a full frame name on that arm's chain.

        Raises:
            ValueError: bad side, q not 7 finite numbers, unknown frame or one off the arm chain.
        """
        q = self._check_q(q)
        solver, _ = self._arm_chain(side, tip)
        return solver.pose(q[:len(solver.joints)])

    def jacobian(self, side: str, q, tip: str = "gripper") -> np.ndarray:
        """Geometric Jacobian (6, 7) of ``tip`` in ``base``: rows vx vy vz [m/s] wx wy wz [rad/s]
        per joint rate [rad/s], reference point at the tip's origin (KDL's convention). Columns of
        joints beyond the tip (e.g. w2 for 'lower_forearm') are zero.

        Raises:
            ValueError: as :meth:`fk`.
        """
        q = self._check_q(q)
        solver, _ = self._arm_chain(side, tip)
        n = len(solver.joints)
        J = np.zeros((6, 7))
        if n == 0:
            return J
        jac = kdl.Jacobian(n)
        ret = solver.jac.JntToJac(_jnt_array(q[:n]), jac)
        if ret < 0:
            raise KinematicsError(f"KDL Jacobian failed (error {ret})")
        for r in range(6):
            for c in range(n):
                J[r, c] = jac[r, c]
        return J

    def _joint_value(self, j: JointSpec, joint_positions: Mapping[str, float]) -> Optional[float]:
        if j.mimic is not None:
            master, mult, offset = j.mimic
            if master not in joint_positions:
                return None
            return mult * float(joint_positions[master]) + offset
        if j.name not in joint_positions:
            return None
        return float(joint_positions[j.name])

    @staticmethod
    def _check_joint_dict(joint_positions) -> Dict[str, float]:
        if not isinstance(joint_positions, Mapping):
            raise ValueError(f"joint_positions must be a dict name -> value, got {type(joint_positions).__name__}")
        return {str(k): check_finite_scalar(v, f"joint_positions[{k!r}]") for k, v in joint_positions.items()}

    def _tree_pose(self, joint_positions: Mapping[str, float], frame: str) -> np.ndarray:
        solver = self._chain(self.root, frame)
        values, missing = [], []
        for j in solver.joints:
            v = self._joint_value(j, joint_positions)
            if v is None:
                missing.append(j.mimic[0] if j.mimic else j.name)
            values.append(v)
        if missing:
            raise ValueError(f"joint_positions lacks {sorted(set(missing))}, needed for frame {frame!r}")
        return solver.pose(values)

    def frame_transform(self, joint_positions: Mapping[str, float], frame: str, root: str = "base") -> np.ndarray:
        """``T_root_frame`` (4, 4) for any two frames of the tree (head, cameras, fingers, ...).

        ``joint_positions`` maps joint names to values [rad or m] (a JointState as a dict; extra
        names are ignored; mimic joints follow their master). Every moving joint between the
        tree root and the two frames must be present.

        Raises:
            ValueError: unknown frame, a needed joint missing, a non-finite value.
        """
        jp = self._check_joint_dict(joint_positions)
        frame = self.resolve_frame(None, frame)
        root = self.resolve_frame(None, root)
        T_tree_frame = self._tree_pose(jp, frame)
        if root == self.root:
            return T_tree_frame
        return invert_transform(self._tree_pose(jp, root)) @ T_tree_frame

    def all_transforms(self, joint_positions: Mapping[str, float]) -> List[Tuple[str, str, np.ndarray, bool]]:
        """Every joint's ``(parent, child, T_parent_child (4, 4), is_fixed)``, URDF order: what
        robot_state_publisher publishes (fixed joints on /tf_static, moving ones on /tf). Moving
        joints absent from ``joint_positions`` (and mimics of absent masters) are left out, as
        robot_state_publisher does.

        Raises:
            ValueError: a non-finite value.
        """
        jp = self._check_joint_dict(joint_positions)
        out = []
        for name, j in self._joints.items():
            if j.is_fixed:
                out.append((j.parent, j.child, j.origin.copy(), True))
                continue
            v = self._joint_value(j, jp)
            if v is None:
                continue
            out.append((j.parent, j.child, _numpy_frame(self._segments[name].pose(v)), False))
        return out

    # --------------------------------------------------------------- inverse kinematics
    def _wrap_into_limits(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Shift each angle by multiples of 2 pi towards its limits (LMA ignores them), then clip
        values within numerical noise of a limit; values still outside stay outside."""
        q = q.copy()
        two_pi = 2.0 * math.pi
        for i in range(q.size):
            if q[i] > upper[i]:
                q[i] -= two_pi * math.ceil((q[i] - upper[i]) / two_pi)
            elif q[i] < lower[i]:
                q[i] += two_pi * math.ceil((lower[i] - q[i]) / two_pi)
        near = (q > upper) & (q <= upper + _LIMIT_SLACK_RAD) | (q < lower) & (q >= lower - _LIMIT_SLACK_RAD)
        q[near] = np.clip(q[near], lower[near], upper[near])
        return q

    def _reach(self, side: str, frame: str) -> Tuple[np.ndarray, float, np.ndarray]:
        """(shoulder point in base (3,) [m], reach bound [m], T_wrist_tip (4, 4)).

        The shoulder point is the origin of the s0 joint (on its axis, so it never moves). The
        wrist point is the origin of the w2 joint's child frame (on the w2 axis); ``T_wrist_tip``
        is the fixed transform from there to ``frame``. By the triangle inequality
        |wrist - shoulder| <= the sum of the joint offsets from s1 to w2: a rigorous bound."""
        key = (side, frame)
        if key not in self._reach_cache:
            path = self._path_joints(self.base_frame, frame)
            names = [j.name for j in path]
            i_s0, i_w2 = names.index(f"{side}_s0"), names.index(f"{side}_w2")
            T = np.eye(4)
            for j in path[:i_s0 + 1]:
                T = T @ j.origin
            shoulder = T[:3, 3]
            reach = sum(float(np.linalg.norm(j.origin[:3, 3])) for j in path[i_s0 + 1:i_w2 + 1])
            T_wrist_tip = np.eye(4)
            for j in path[i_w2 + 1:]:
                T_wrist_tip = T_wrist_tip @ j.origin
            self._reach_cache[key] = (shoulder, reach, T_wrist_tip)
        return self._reach_cache[key]

    def _lma_within_limits(self, solver: _ChainSolvers, goal: kdl.Frame, q_init: np.ndarray,
                           lower: np.ndarray, upper: np.ndarray) -> Tuple[np.ndarray, bool]:
        """LMA from ``q_init``; a converged answer outside the limits is clipped into them and
        solved again (up to _PROJECTION_ROUNDS times), which recovers most targets near a limit.
        Returns (q, within_limits)."""
        q = q_init
        for _ in range(_PROJECTION_ROUNDS):
            q_out = kdl.JntArray(7)
            ret = solver.ik.CartToJnt(_jnt_array(q), goal, q_out)
            q = self._wrap_into_limits(np.array([q_out[i] for i in range(7)]), lower, upper)
            if np.all(q >= lower) and np.all(q <= upper):
                return q, True
            q = np.clip(q, lower, upper)
            if ret != _KDL_E_NOERROR:
                break  # not converged: re-solving from the clipped angles rarely helps
        return q, False

    def ik(self, side: str, T_base_tip, seed, tip: str = "gripper", pos_tol: float = 1e-4,
           rot_tol: float = 1e-3, max_restarts: int = 60, branch_threshold: float = 1.0,
           random_seed: int = 0, timeout_s: Optional[float] = None) -> IKResult:
        """Joint angles (7,) [rad] that put ``tip`` at ``T_base_tip`` (4, 4, full 6-DoF pose).

        KDL's Levenberg-Marquardt solver starts from ``seed`` (7,) [rad] (clipped into the limits);
        an answer outside the joint limits (after 2 pi wrapping) or off the pose is rejected and
        the solver restarts from random angles within the limits, drawn around the seed with a
        spread that grows per restart (deterministic for a given ``random_seed``). Success is
        decided by FK of the answer: position error <= ``pos_tol`` [m] and orientation error <=
        ``rot_tol`` [rad], within limits. Out-of-reach poses return ``success=False``: at once
        when the wrist point the pose implies is beyond the arm's length, else after the
        restarts. ``timeout_s`` [s],
        if given, stops the restarts once that much wall time has passed (the attempt under way
        finishes; one LMA attempt takes about 1 ms).

        Raises:
            ValueError: bad side, T not a rigid transform, seed not 7 finite numbers, tolerances
                not positive, tip not on the arm chain or not distal to w2.
        """
        T_goal = check_transform(T_base_tip, "T_base_tip")
        seed = self._check_q(seed, "seed")
        pos_tol = check_positive(pos_tol, "pos_tol")
        rot_tol = check_positive(rot_tol, "rot_tol")
        branch_threshold = check_positive(branch_threshold, "branch_threshold")
        if int(max_restarts) != max_restarts or max_restarts < 0:
            raise ValueError(f"max_restarts must be an integer >= 0, got {max_restarts!r}")
        if timeout_s is not None:
            timeout_s = check_positive(timeout_s, "timeout_s")
        t_start = time.perf_counter()
        solver, frame = self._arm_chain(side, tip)
        if len(solver.joints) != 7:
            raise ValueError(f"ik needs a tip distal to {side}_w2, got {frame!r}")
        lower, upper, _ = self.joint_limits(side)
        start = np.clip(seed, lower, upper)
        shoulder, reach, T_wrist_tip = self._reach(side, frame)
        wrist = (T_goal @ invert_transform(T_wrist_tip))[:3, 3]
        distance = float(np.linalg.norm(wrist - shoulder))
        if distance > reach:
            # Cheaper and clearer than letting every restart fail on a pose nothing can reach.
            pos_err, rot_err = pose_errors(T_goal, solver.pose(start))
            return self._ik_result(False, start, pos_err, rot_err, 0, seed, branch_threshold,
                                   f"out of reach: the {side} wrist would be {distance:.3f} m from the "
                                   f"shoulder, the arm reaches at most {reach:.3f} m")
        goal = _kdl_frame(T_goal)
        rng = np.random.default_rng(random_seed)
        span = upper - lower

        best = None  # (score, q, pos_err, rot_err)
        attempts = 0
        for attempt in range(int(max_restarts) + 1):
            attempts += 1
            if attempt == 0:
                q_init = start
            elif attempt < _NEAR_SEED_RESTARTS:
                # Spread grows from 1/8 to 3/4 of each joint range: configurations near the seed
                # first (they keep the branch), ...
                sigma = span * 0.125 * attempt
                q_init = np.clip(start + rng.normal(0.0, 1.0, 7) * sigma, lower, upper)
            else:
                # ... then anywhere within the limits.
                q_init = rng.uniform(lower, upper)
            q, within = self._lma_within_limits(solver, goal, q_init, lower, upper)
            q_eval = q if within else np.clip(q, lower, upper)
            pos_err, rot_err = pose_errors(T_goal, solver.pose(q_eval))
            if within and _needs_polish(pos_err, rot_err, pos_tol, rot_tol):
                # LMA stopped at its iteration cap close to the goal: one more run from there
                # usually converges fully, leaving margin below the tolerances.
                q2, within2 = self._lma_within_limits(solver, goal, q_eval, lower, upper)
                if within2:
                    pos2, rot2 = pose_errors(T_goal, solver.pose(q2))
                    if pos2 + 0.1 * rot2 < pos_err + 0.1 * rot_err:
                        q_eval, pos_err, rot_err = q2, pos2, rot2
            if within and pos_err <= pos_tol and rot_err <= rot_tol:
                return self._ik_result(True, q_eval, pos_err, rot_err, attempts, seed, branch_threshold,
                                       f"solved in {attempts} attempt(s)")
            score = pos_err + 0.1 * rot_err
            if best is None or score < best[0]:
                best = (score, q_eval, pos_err, rot_err)
            if timeout_s is not None and time.perf_counter() - t_start > timeout_s:
                break
        _, q_best, pos_err, rot_err = best
        return self._ik_result(False, q_best, pos_err, rot_err, attempts, seed, branch_threshold,
                               f"no solution within limits after {attempts} attempt(s): best position error "
                               f"{pos_err:.4g} m, orientation error {rot_err:.4g} rad (pose out of reach?)")

    @staticmethod
    def _ik_result(success, q, pos_err, rot_err, attempts, seed, branch_threshold, message) -> IKResult:
        jump = float(np.max(np.abs(q - seed)))
        return IKResult(success=success, q=q, position_error=pos_err, orientation_error=rot_err,
                        iterations=attempts, branch_jump=jump, branch_changed=jump > branch_threshold,
                        message=message)


def parse_joints(xml: str) -> List[JointSpec]:
    """The ``<joint>`` elements of a URDF document (or a URDF fragment, whose root joint's parent
    link is outside it), in document order.

    Raises:
        ValueError: not valid XML, or a joint the model would refuse (no name, bad origin, ...).
    """
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ValueError(f"URDF is not valid XML: {exc}") from None
    return [_parse_joint(el) for el in root.findall("joint")]


def load_urdf(path=None, tool_offsets: Optional[Mapping[str, float]] = None) -> RobotModel:
    """RobotModel of a URDF file; default: this package's ``urdf/baxter.urdf``.

    ``tool_offsets`` ({side: m}): see :meth:`RobotModel.with_tool_offsets`.

    Raises:
        ValueError: the file is missing or not a valid URDF.
    """
    p = Path(path) if path is not None else DEFAULT_URDF_PATH
    if not p.is_file():
        raise ValueError(f"URDF file not found: {p}")
    return RobotModel.from_xml(p.read_text(), tool_offsets=tool_offsets)
