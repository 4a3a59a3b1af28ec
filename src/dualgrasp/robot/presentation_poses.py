"""Poses of an arm that present the tag on its gripper to the other arm's hand camera (pure: no
rospy). Used by the arm alignment (``calibrate_arm_alignment``): the left hand camera holds still
at its view pose, the right gripper shows its tag at N poses below it.

:func:`generate_presentation_poses` gives N reachable poses:

- the tag's centre lies ``height`` below the camera (a range, ``height_range_m``: depths vary,
  so the fit sees the tag near and far) at a point of the base xy plane ``center_offset_m`` from
  the camera's foot point, moved by up to ``aim_spread_m`` (the tag crosses the image, and the
  correction's rotation gets a lever);
- the tag faces up (its normal along base +z, towards a camera looking down), its x axis along
  base +x, turned by ``yaw`` about its normal (up to ``max_yaw_deg``) and tilted about its own x
  and y axes (up to ``max_tilt_deg``): rotations about several axes of the gripper are what tell
  the tag's mount on the gripper from the arm's correction;
- the gripper pose is the tag pose through the NOMINAL tag mount (config ``tag_in_gripper``; the
  fit estimates the true one); each is solved by IK on the nominal model, seeded by the nearest
  pose already solved; a candidate that does not solve, or whose tag the ``visible`` predicate
  rejects (the caller projects the tag's corners with the camera model), is skipped;
- the candidates are a Halton sequence over (yaw, tilt x, tilt y, height, aim x, aim y); the N
  poses are picked by farthest-point sampling over all six (:func:`~dualgrasp.robot.view_poses.select_spread`)
  and ordered by a nearest-neighbour tour in joint space.

Nothing here checks the arms for collision: the right gripper passes below the left hand; the
height range keeps it ``height_range_m[0]`` below the camera. Frames: ``base`` (REP-103), the
tag frame (z out of its printed face), ``<side>_gripper``. Metres, radians (degrees where a name
says so).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Mapping, Optional, Union

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import qmc

from dualgrasp.config import check_keys, dataclass_from_mapping, deep_merge, load_yaml, section, shipped_config
from dualgrasp.errors import KinematicsError
from dualgrasp.robot.kinematics import RobotModel
from dualgrasp.robot.view_poses import check_selection_counts, joint_tour, select_spread
from dualgrasp.transforms import invert_transform, make_transform
from dualgrasp.validation import check_finite_array, check_non_negative, check_positive, check_transform

__all__ = ["SETTINGS_FILE", "PresentationSettings", "load_presentation_settings", "PresentationPose",
           "presented_tag_pose", "generate_presentation_poses"]

#: The shipped file whose ``views`` section holds every default of PresentationSettings.
SETTINGS_FILE = "arm_alignment.yaml"


@dataclass(frozen=True)
class PresentationSettings:
    """config/arm_alignment.yaml ``views`` (see the file)."""

    count: int
    center_offset_m: tuple
    aim_spread_m: float
    height_range_m: tuple
    max_yaw_deg: float
    max_tilt_deg: float
    candidates: int

    def __post_init__(self):
        check_selection_counts(self.count, self.candidates)
        offset = check_finite_array(self.center_offset_m, "center_offset_m", shape=(2,))
        heights = check_finite_array(self.height_range_m, "height_range_m", shape=(2,))
        if not 0.0 < heights[0] <= heights[1]:
            raise ValueError(f"height_range_m must be [low, high] with 0 < low <= high, got {heights.tolist()}")
        object.__setattr__(self, "center_offset_m", tuple(float(v) for v in offset))
        object.__setattr__(self, "height_range_m", tuple(float(v) for v in heights))
        check_non_negative(self.aim_spread_m, "aim_spread_m")
        if not 0.0 <= check_non_negative(self.max_yaw_deg, "max_yaw_deg") <= 180.0:
            raise ValueError(f"max_yaw_deg must be in [0, 180], got {self.max_yaw_deg}")
        if not 0.0 <= check_non_negative(self.max_tilt_deg, "max_tilt_deg") < 60.0:
            raise ValueError(f"max_tilt_deg must be in [0, 60), got {self.max_tilt_deg}")


def load_presentation_settings(path: Union[str, Path, None] = None, mapping: Optional[Mapping] = None,
                               **overrides) -> PresentationSettings:
    """``views`` of ``path`` (or ``mapping``: a whole arm alignment settings document) laid over the
    shipped config/arm_alignment.yaml; keyword ``overrides`` (e.g. ``count=8``) last. The file's
    other sections belong to :mod:`dualgrasp.perception.arm_alignment` and are not read here.

    Raises:
        ConfigError: an unknown key of ``views`` (dotted, with the file) or a bad value.
    """
    source = str(path) if path is not None else ("<mapping>" if mapping is not None else SETTINGS_FILE)
    given = load_yaml(path) if path is not None else dict(mapping or {})
    shipped = shipped_config(SETTINGS_FILE)
    check_keys(given, list(shipped), source)
    views = section(deep_merge(shipped, given), "views", source)
    return dataclass_from_mapping(PresentationSettings, deep_merge(views, overrides), source, prefix="views")


@dataclass(frozen=True)
class PresentationPose:
    """One presentation: joint angles ``q`` (7,) [rad] (SDK order) that put the gripper at
    ``T_base_gripper`` (4, 4) on the nominal model, the tag there at ``T_base_tag`` (4, 4) through
    the nominal mount; ``yaw_deg``, ``tilt_deg`` (2,) and ``height_m`` below the camera;
    ``rank``: its place in the farthest-point selection."""

    q: np.ndarray
    T_base_gripper: np.ndarray
    T_base_tag: np.ndarray
    yaw_deg: float
    tilt_deg: np.ndarray
    height_m: float
    rank: int = 0


def presented_tag_pose(T_base_camera, offset_xy, height_m: float, yaw: float, tilt_x: float,
                       tilt_y: float) -> np.ndarray:
    """(4, 4) tag pose in base: its centre ``height_m`` below the camera's origin and ``offset_xy``
    (2,) [m] from its foot point in the base xy plane; facing up (z = base +z) with x along base
    +x, turned by ``yaw`` about z then tilted by ``tilt_x``, ``tilt_y`` about its own x, y [rad]
    (intrinsic z-x-y)."""
    T_base_camera = check_transform(T_base_camera, "T_base_camera")
    offset_xy = check_finite_array(offset_xy, "offset_xy", shape=(2,))
    centre = T_base_camera[:3, 3] + np.array([offset_xy[0], offset_xy[1], -check_positive(height_m, "height_m")])
    R = Rotation.from_euler("ZXY", [yaw, tilt_x, tilt_y]).as_matrix()
    return make_transform(R, centre)


def _candidates(settings: PresentationSettings) -> np.ndarray:
    """(candidates, 6) in [-1, 1]: yaw, tilt x, tilt y, height, aim x, aim y (the middle of every
    range first)."""
    halton = qmc.Halton(d=6, scramble=False).random(settings.candidates)
    return np.vstack([np.zeros(6), 2.0 * halton[1:] - 1.0])


def generate_presentation_poses(model: RobotModel, T_base_camera, T_gripper_tag, settings: PresentationSettings,
                                seed_q, visible: Optional[Callable[[np.ndarray], bool]] = None,
                                side: str = "right") -> List[PresentationPose]:
    """``settings.count`` reachable presentations of the tag on ``side``'s gripper below the camera
    at ``T_base_camera`` (4, 4, the optical frame in base), ordered for short moves (see the
    module docstring).

    Args:
        model: the nominal robot model (what IK on the robot uses).
        T_gripper_tag: (4, 4) the nominal tag mount in the gripper frame.
        seed_q: (7,) joint angles of ``side`` to seed the first IK with (e.g. its start pose).
        visible: ``T_base_tag -> bool``, whether the camera sees the whole tag there (None: all).
    Raises:
        KinematicsError: fewer than ``count`` candidates were reachable and visible.
    """
    T_base_camera = check_transform(T_base_camera, "T_base_camera")
    T_tag_gripper = invert_transform(check_transform(T_gripper_tag, "T_gripper_tag"))
    seed_q = check_finite_array(seed_q, "seed_q", shape=(7,))
    cands = _candidates(settings)
    yaw, tilt = math.radians(settings.max_yaw_deg), math.radians(settings.max_tilt_deg)
    low, high = settings.height_range_m

    def solve(i, chosen, solved):
        c = cands[i]
        angles = np.array([c[0] * yaw, c[1] * tilt, c[2] * tilt])
        height = 0.5 * (low + high) + 0.5 * (high - low) * c[3]
        offset = np.asarray(settings.center_offset_m) + c[4:6] * settings.aim_spread_m
        T_tag = presented_tag_pose(T_base_camera, offset, height, *angles)
        if visible is not None and not visible(T_tag):
            return None
        T_gripper = T_tag @ T_tag_gripper
        seed = seed_q if not solved else solved[int(np.argmin(
            [np.linalg.norm(cands[j] - c) for j in chosen]))].q
        res = model.ik(side, T_gripper, seed, max_restarts=20)
        if not res.success:
            return None
        return PresentationPose(q=res.q, T_base_gripper=T_gripper, T_base_tag=T_tag, yaw_deg=math.degrees(angles[0]),
                                tilt_deg=np.degrees(angles[1:]), height_m=height)

    solved = select_spread(cands, settings.count, solve)
    if len(solved) < settings.count:
        raise KinematicsError(f"only {len(solved)} of {len(cands)} candidate presentations are reachable and in "
                              f"view; {settings.count} wanted: lower views.count, max_tilt_deg, max_yaw_deg, "
                              "aim_spread_m or move the view pose")
    return joint_tour(solved)
