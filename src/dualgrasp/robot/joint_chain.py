"""An arm's chain split at some of its joints, so that those joints' zeros can be moved after the
fact (pure: no rospy).

The hand camera calibration estimates the left arm's joint zero offsets d (a real arm's zeros
drift between calibrations); whoever then needs the camera's pose must place the hand where the
URDF has it at q + d instead of q. tf gives the URDF's pose at q; split at the offset joints it
gives, at one instant,

    T_base_tip(d) = S_0 @ R(a_0, d_0) @ S_1 @ R(a_1, d_1) @ ... @ R(a_{n-1}, d_{n-1}) @ S_n

with ``S_0 = T_base_c0`` (c_k: the child link of offset joint k), ``S_k = T_c(k-1)_ck`` and
``S_n = T_c(n-1)_tip``, each as tf has it (the joint's own rotation q_k included), and ``a_k`` the
joint's axis in its child frame: a revolute joint's transform is ``origin @ R(a, q)``, and
``R(a, q) @ R(a, d) = R(a, q + d)``. :class:`ChainSample` holds the S_k and a_k of one instant;
:func:`chain_links` names the tf lookups that give them, :func:`sample_from_model` computes them
from joint angles (the simulation, tests).

Frames and units: ``base``, the URDF's links, metres and radians.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, List, Mapping, Sequence, Tuple

import numpy as np

from dualgrasp.transforms import axis_rotation, invert_transform
from dualgrasp.validation import check_finite_array, check_transform

__all__ = ["ChainLinks", "ChainSample", "chain_links", "sample_from_lookup", "sample_from_base_poses",
           "sample_from_model"]


@dataclass(frozen=True)
class ChainLinks:
    """The lookups of a split chain: ``pairs`` ((parent, child) frame names, n + 1 of them,
    :func:`chain_links`), ``joints`` (the n offset joints' names, chain order) and ``axes``
    (n, 3): each joint's unit axis in its child frame."""

    pairs: Tuple[Tuple[str, str], ...]
    joints: Tuple[str, ...]
    axes: np.ndarray

    @property
    def frames(self) -> Tuple[str, ...]:
        """The frames whose ``base -> frame`` poses give the sample (:func:`sample_from_base_poses`):
        each offset joint's child link, then the tip."""
        return tuple(child for _, child in self.pairs)


@dataclass(frozen=True)
class ChainSample:
    """One instant of a split chain: ``segments`` (n + 1 transforms (4, 4)), ``axes`` (n, 3) and
    ``joints`` (the n joints' names, chain order; may be empty when unnamed)."""

    segments: Tuple[np.ndarray, ...]
    axes: np.ndarray
    joints: Tuple[str, ...] = ()

    def __post_init__(self):
        segments = tuple(check_transform(S, "segment") for S in self.segments)
        axes = check_finite_array(self.axes, "axes").reshape(-1, 3)
        if len(segments) != len(axes) + 1:
            raise ValueError(f"a chain of {len(axes)} joints needs {len(axes) + 1} segments, got {len(segments)}")
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "axes", axes / np.linalg.norm(axes, axis=1, keepdims=True))
        joints = tuple(str(j) for j in self.joints)
        if joints and len(joints) != len(axes):
            raise ValueError(f"{len(joints)} joint names for a chain of {len(axes)} joints")
        object.__setattr__(self, "joints", joints)

    @property
    def n_joints(self) -> int:
        return len(self.axes)

    def restricted(self, joints: Sequence[str]) -> "ChainSample":
        """The same instant split at only ``joints`` (names, a subset of :attr:`joints`; any
        order): the segments around each dropped joint are multiplied together (its offset is 0).

        Raises:
            ValueError: a joint this sample is not split at, or an unnamed sample.
        """
        wanted = set(str(j) for j in joints)
        if not self.joints or not wanted <= set(self.joints):
            raise ValueError(f"this chain is split at {list(self.joints)}, not at all of {sorted(wanted)}")
        segments, axes, names = [self.segments[0]], [], []
        for axis, name, S in zip(self.axes, self.joints, self.segments[1:]):
            if name in wanted:
                axes.append(axis)
                names.append(name)
                segments.append(S)
            else:
                segments[-1] = segments[-1] @ S
        return ChainSample(tuple(segments), np.array(axes, float).reshape(-1, 3), tuple(names))

    def pose(self, offsets=None) -> np.ndarray:
        """``T_base_tip`` (4, 4) with the joints' zeros moved by ``offsets`` (n,) [rad]; None or
        zeros: the chain as sampled (tf's pose)."""
        if offsets is None:
            d = np.zeros(self.n_joints)
        else:
            d = check_finite_array(offsets, "offsets", shape=(self.n_joints,))
        T = self.segments[0].copy()
        for axis, angle, S in zip(self.axes, d, self.segments[1:]):
            T = T @ axis_rotation(axis, angle) @ S
        return T


def chain_links(model, side: str, joints: Sequence[str], tip: str = "hand") -> ChainLinks:
    """The lookups that sample ``model``'s (a RobotModel) arm ``side`` split at ``joints`` (names
    of that arm's revolute joints, in any order: they are put in chain order), ending at ``tip``
    (a frame suffix or name, :meth:`RobotModel.resolve_frame`).

    Raises:
        ValueError: a joint not on that arm or not revolute, an unknown tip, no joints.
    """
    arm = model.arm_joint_names(side)
    unknown = [j for j in joints if j not in arm]
    if unknown or not joints:
        raise ValueError(f"offset joints must be some of {arm}, got {list(joints)}")
    ordered = [j for j in arm if j in set(joints)]
    specs = [model.joint(j) for j in ordered]
    for spec in specs:
        if spec.type not in ("revolute", "continuous"):
            raise ValueError(f"joint {spec.name!r} is {spec.type}, not revolute")
    tip_frame = model.resolve_frame(side, tip)
    children = [s.child for s in specs]
    frames = [model.base_frame] + children + [tip_frame]
    return ChainLinks(pairs=tuple(zip(frames[:-1], frames[1:])), joints=tuple(ordered),
                      axes=np.array([s.axis for s in specs], float))


def sample_from_lookup(links: ChainLinks, lookup: Callable[[str, str], np.ndarray]) -> ChainSample:
    """The sample of ``links`` from ``lookup(parent, child) -> T_parent_child`` (4, 4) (tf at one
    stamp). Exceptions of ``lookup`` propagate."""
    return ChainSample(tuple(lookup(parent, child) for parent, child in links.pairs), links.axes, links.joints)


def sample_from_base_poses(links: ChainLinks, poses: Mapping[str, np.ndarray]) -> ChainSample:
    """The sample of ``links`` from ``poses`` {frame: T_base_frame (4, 4)} of :attr:`ChainLinks.frames`
    at one stamp (tf's ``base -> frame`` lookups): ``S_k = inv(T_base_parent) @ T_base_child``.

    Raises:
        KeyError: a frame missing from ``poses``.
    """
    base = links.pairs[0][0]
    placed = dict(poses)
    placed.setdefault(base, np.eye(4))
    segments = tuple(invert_transform(check_transform(placed[parent], parent)) @ check_transform(placed[child], child)
                     for parent, child in links.pairs)
    return ChainSample(segments, links.axes, links.joints)


def sample_from_model(model, side: str, q, links: ChainLinks) -> ChainSample:
    """The sample of ``links`` of ``model``'s arm ``side`` at angles ``q`` (7,) [rad], what tf
    would give with the robot at q."""
    joints = dict(zip(model.arm_joint_names(side), check_finite_array(q, "q", shape=(7,))))
    poses: List[np.ndarray] = [model.frame_transform(joints, child, root=parent) for parent, child in links.pairs]
    return ChainSample(tuple(poses), links.axes, links.joints)
