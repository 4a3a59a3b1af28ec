"""Small helpers on 4x4 homogeneous rigid transforms and ROS quaternions (pure, no rospy).

Naming: ``T_a_b`` maps points expressed in frame ``b`` to frame ``a`` (``p_a = T_a_b @ p_b``), so
``T_base_cam`` takes camera-frame points to ``base`` and ``T_a_c = compose(T_a_b, T_b_c)``. This is
the transform tf2's ``lookup_transform(target_frame=a, source_frame=b)`` returns.

Units: metres and radians (REP-103). Quaternions are (x, y, z, w), the ROS order, which is also
scipy's ``Rotation.as_quat()`` order (pytransform3d and Eigen's constructor are w-first: beware).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from dualgrasp.validation import as_points3d, check_finite_array, check_finite_scalar, check_transform

__all__ = [
    "make_transform",
    "axis_rotation",
    "invert_transform",
    "compose",
    "transform_points",
    "rotation_from_quaternion",
    "wrap_angle",
    "quaternion_from_yaw",
    "yaw_from_quaternion",
    "transform_from_pose",
]


def _check_rotation(R, name: str) -> np.ndarray:
    R = check_finite_array(R, name, shape=(3, 3))
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) <= 0:
        raise ValueError(f"{name} is not a proper rotation matrix (R R^T != I or det <= 0)")
    return R


def make_transform(R, t) -> np.ndarray:
    """The (4, 4) transform with rotation ``R`` (3, 3) and translation ``t`` (3,) [m].

    Raises:
        ValueError: R is not a rotation matrix, t is not 3 finite numbers.
    """
    R = _check_rotation(R, "R")
    t = check_finite_array(t, "t").reshape(-1)
    if t.size != 3:
        raise ValueError(f"t must have 3 elements, got {t.size}")
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def axis_rotation(axis, angle: float) -> np.ndarray:
    """(4, 4) rotation by ``angle`` [rad] about ``axis`` (3,) (normalised; through the origin): a
    revolute joint's motion in its own frame."""
    a = check_finite_array(axis, "axis", shape=(3,))
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(float(angle) * a / np.linalg.norm(a)).as_matrix()
    return T


def invert_transform(T_a_b) -> np.ndarray:
    """``T_b_a`` from ``T_a_b`` (rigid inverse: R^T, -R^T t)."""
    T = check_transform(T_a_b, "T_a_b")
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def compose(*transforms) -> np.ndarray:
    """Product of transforms left to right: ``compose(T_a_b, T_b_c) = T_a_c``.

    Raises:
        ValueError: no transform given, or one is not a rigid (4, 4) transform.
    """
    if not transforms:
        raise ValueError("compose needs at least one transform")
    out = np.eye(4)
    for i, T in enumerate(transforms):
        out = out @ check_transform(T, f"transforms[{i}]")
    return out


def transform_points(T_a_b, points_b) -> np.ndarray:
    """Points (N, 3) or (3,) in frame b [m] expressed in frame a; the output has the input's shape."""
    T = check_transform(T_a_b, "T_a_b")
    single = np.ndim(points_b) == 1
    P = as_points3d(points_b, "points_b")
    out = P @ T[:3, :3].T + T[:3, 3]
    return out[0] if single else out


def rotation_from_quaternion(quat_xyzw) -> np.ndarray:
    """(3, 3) rotation matrix of a quaternion (x, y, z, w); it is normalised first.

    Raises:
        ValueError: not 4 finite numbers, or of (near) zero norm.
    """
    q = check_finite_array(quat_xyzw, "quat_xyzw").reshape(-1)
    if q.size != 4:
        raise ValueError(f"quat_xyzw must have 4 elements (x, y, z, w), got {q.size}")
    norm = np.linalg.norm(q)
    if norm < 1e-9:
        raise ValueError("quat_xyzw has zero norm")
    return Rotation.from_quat(q / norm).as_matrix()


def wrap_angle(angle):
    """Angle(s) [rad] wrapped into (-pi, pi]; scalar in, float out, array in, array out."""
    a = check_finite_array(angle, "angle")
    out = np.arctan2(np.sin(a), np.cos(a))
    return float(out) if out.ndim == 0 else out


def quaternion_from_yaw(yaw) -> np.ndarray:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` [rad] about +z."""
    yaw = check_finite_scalar(yaw, "yaw")
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def yaw_from_quaternion(quat_xyzw) -> float:
    """Yaw [rad] in (-pi, pi] of a quaternion (x, y, z, w): the heading of the rotated x axis
    about +z (the z angle of the static-axes x-y-z Euler decomposition, as tf's euler_from_quaternion)."""
    R = rotation_from_quaternion(quat_xyzw)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def transform_from_pose(position, quat_xyzw) -> np.ndarray:
    """``T_parent_child`` from a geometry_msgs/Pose-like position (3,) [m] and quaternion (x, y, z, w)."""
    return make_transform(rotation_from_quaternion(quat_xyzw), position)
