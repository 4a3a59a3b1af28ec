"""View poses of the left hand camera over a calibration board (pure: no rospy).

:func:`generate_view_poses` gives N poses of the hand camera's optical frame above a point on the
table (the board centre) with the joint angles that reach them on the nominal model:

- each pose looks along its optical axis at an aim point (the board centre, moved by up to
  ``aim_spread_m`` in the table plane so that the board crosses the image) from a distance
  ``distance_m`` (+- ``distance_spread``);
- its orientation is the reference one (straight down, image right = base -y, image down =
  base -x, the Table 1 scenes' camera) turned by ``tilt_x``, ``tilt_y`` (about the camera's x and
  y axes: the camera orbits the aim point) and ``roll`` (about the optical axis), up to
  ``max_tilt_deg`` / ``max_roll_deg``: hand-eye calibration needs rotations about several axes;
- the candidates are a Halton sequence over (tilt_x, tilt_y, roll, distance, aim); the N views are
  picked by farthest-point sampling of their rotations (the reference first), so few views
  already span the range; each is solved by IK on the nominal model (seeded by the nearest view
  already solved: a seeded chain), and a candidate that does not solve within the joint limits
  is skipped;
- the views are then ordered by a nearest-neighbour tour in joint space from the first, to keep
  the moves short.

Frames: ``base`` (REP-103), the optical frame ``left_hand_camera`` (x right, y down, z forward).
Metres, radians (degrees where a name says so).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Mapping, Optional, Sequence, Union

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import qmc

from dualgrasp.config import check_keys, dataclass_from_mapping, deep_merge, load_yaml, section, shipped_config
from dualgrasp.errors import KinematicsError
from dualgrasp.robot.kinematics import RobotModel
from dualgrasp.transforms import make_transform
from dualgrasp.validation import check_finite_array, check_non_negative, check_positive

__all__ = ["SETTINGS_FILE", "ViewPoseSettings", "load_view_settings", "ViewPose", "REFERENCE_CAMERA_ROTATION",
           "view_camera_pose", "generate_view_poses", "select_spread", "joint_tour", "check_selection_counts"]

#: The shipped file whose ``views`` section holds every default of ViewPoseSettings.
SETTINGS_FILE = "hand_camera_calibration.yaml"
_FILE_SECTIONS = ("views", "estimation", "gates")   # estimation and gates: perception.hand_eye

#: The reference optical frame in base: looking straight down, image right = base -y, image down =
#: base -x (columns: the camera's x, y, z axes in base).
REFERENCE_CAMERA_ROTATION = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def check_selection_counts(count, candidates) -> None:
    """``count`` poses chosen from ``candidates``: both positive integers, enough candidates.

    Raises:
        ValueError: naming the setting.
    """
    for name, v in (("count", count), ("candidates", candidates)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    if candidates < count:
        raise ValueError(f"candidates ({candidates}) must be >= count ({count})")


@dataclass(frozen=True)
class ViewPoseSettings:
    """config/hand_camera_calibration.yaml ``views`` (see the file)."""

    count: int
    distance_m: float
    distance_spread: float
    max_tilt_deg: float
    max_roll_deg: float
    aim_spread_m: float
    candidates: int

    def __post_init__(self):
        check_selection_counts(self.count, self.candidates)
        check_positive(self.distance_m, "distance_m")
        if not 0.0 <= check_non_negative(self.distance_spread, "distance_spread") < 1.0:
            raise ValueError(f"distance_spread must be in [0, 1), got {self.distance_spread}")
        if not 0.0 <= check_non_negative(self.max_tilt_deg, "max_tilt_deg") < 75.0:
            raise ValueError(f"max_tilt_deg must be in [0, 75), got {self.max_tilt_deg}")
        if not 0.0 <= check_non_negative(self.max_roll_deg, "max_roll_deg") <= 180.0:
            raise ValueError(f"max_roll_deg must be in [0, 180], got {self.max_roll_deg}")
        check_non_negative(self.aim_spread_m, "aim_spread_m")


def load_view_settings(path: Union[str, Path, None] = None, mapping: Optional[Mapping] = None,
                       **overrides) -> ViewPoseSettings:
    """``views`` of ``path`` (or ``mapping``) laid over the shipped config/hand_camera_calibration.yaml;
    keyword ``overrides`` (e.g. ``count=5``) last.

    Raises:
        ConfigError: an unknown key (dotted, with the file) or a bad value.
    """
    source = str(path) if path is not None else ("<mapping>" if mapping is not None else SETTINGS_FILE)
    given = load_yaml(path) if path is not None else dict(mapping or {})
    check_keys(given, _FILE_SECTIONS, source)
    views = section(deep_merge(shipped_config(SETTINGS_FILE), given), "views", source)
    return dataclass_from_mapping(ViewPoseSettings, deep_merge(views, overrides), source, prefix="views")


@dataclass(frozen=True)
class ViewPose:
    """One view: joint angles ``q`` (7,) [rad] (left arm, SDK order) that put the optical frame at
    ``T_base_camera`` (4, 4) on the nominal model, the rotation from the reference
    ``tilt_deg`` (about the camera's x, y) and ``roll_deg``, ``distance_m`` to the aim point
    ``aim`` (3,) in base; ``rank``: its place in the farthest-point selection (0 = the reference;
    the views of rank < n are the n-view set: :func:`generate_view_poses` with count n gives them)."""

    q: np.ndarray
    T_base_camera: np.ndarray
    tilt_deg: np.ndarray
    roll_deg: float
    distance_m: float
    aim: np.ndarray
    rank: int = 0


def view_camera_pose(aim, tilt_x: float, tilt_y: float, roll: float, distance_m: float) -> np.ndarray:
    """(4, 4) optical frame looking at ``aim`` (3,) [m] from ``distance_m`` along its z, turned
    from :data:`REFERENCE_CAMERA_ROTATION` by ``tilt_x``, ``tilt_y``, ``roll`` [rad] about its own
    x, y, z axes (intrinsic x-y-z)."""
    aim = check_finite_array(aim, "aim", shape=(3,))
    R = REFERENCE_CAMERA_ROTATION @ Rotation.from_euler("XYZ", [tilt_x, tilt_y, roll]).as_matrix()
    return make_transform(R, aim - check_positive(distance_m, "distance_m") * R[:, 2])


def _candidates(settings: ViewPoseSettings) -> np.ndarray:
    """(candidates, 6) in [-1, 1]: tilt_x, tilt_y, roll, distance, aim x, aim y (the reference,
    all zeros, first)."""
    halton = qmc.Halton(d=6, scramble=False).random(settings.candidates)
    return np.vstack([np.zeros(6), 2.0 * halton[1:] - 1.0])


def generate_view_poses(model: RobotModel, target, settings: ViewPoseSettings, seed_q,
                        side: str = "left", tip: str = "hand_camera") -> List[ViewPose]:
    """``settings.count`` reachable views of the hand camera over ``target`` (3,) [m, base] (see the
    module docstring), ordered for short moves.

    Args:
        model: the nominal robot model (what IK on the robot uses).
        seed_q: (7,) joint angles near the reference view (e.g. the camera straight above the board).
    Raises:
        KinematicsError: fewer than ``count`` candidates were reachable (the message says how many).
    """
    target = check_finite_array(target, "target", shape=(3,))
    seed_q = check_finite_array(seed_q, "seed_q", shape=(7,))
    cands = _candidates(settings)
    tilt, roll = math.radians(settings.max_tilt_deg), math.radians(settings.max_roll_deg)
    scale = np.array([tilt, tilt, roll])

    def solve(i, chosen, solved):
        seed = seed_q if not solved else _nearest_q(solved, chosen, cands, i, scale)
        return _solve(model, target, cands[i], scale, settings, side, tip, seed)

    solved = select_spread(cands[:, :3], settings.count, solve)
    if len(solved) < settings.count:
        raise KinematicsError(f"only {len(solved)} of {len(cands)} candidate views are reachable within the "
                              f"joint limits; {settings.count} wanted: lower views.count, max_tilt_deg, "
                              "max_roll_deg or move the board")
    return joint_tour(solved)


def select_spread(spread_coords: np.ndarray, count: int, solve: Callable) -> list:
    """Up to ``count`` solved candidates picked by farthest-point sampling of ``spread_coords``
    (N, d) (candidate 0 first; each next one the candidate farthest from those already chosen).

    ``solve(i, chosen, solved)`` returns candidate i's pose (a dataclass with a ``rank`` field) or
    None when it is unreachable (it is then skipped); ``chosen`` are the indices and ``solved`` the
    poses so far (for seeding IK from the nearest). The poses come back with their ``rank`` set."""
    chosen: List[int] = []
    solved: list = []
    dist = np.full(len(spread_coords), np.inf)
    alive = np.ones(len(spread_coords), bool)
    i = 0
    while len(solved) < count:
        pose = solve(i, chosen, solved)
        alive[i] = False
        if pose is not None:
            solved.append(dataclasses.replace(pose, rank=len(solved)))
            chosen.append(i)
            dist = np.minimum(dist, np.linalg.norm(spread_coords - spread_coords[i], axis=1))
        if not alive.any():
            break
        i = int(np.argmax(np.where(alive, dist, -1.0)))
    return solved


def _solve(model, target, c, scale, settings, side, tip, seed) -> Optional[ViewPose]:
    angles = c[:3] * scale
    distance = settings.distance_m * (1.0 + settings.distance_spread * c[3])
    aim = target + np.array([c[4], c[5], 0.0]) * settings.aim_spread_m
    T = view_camera_pose(aim, angles[0], angles[1], angles[2], distance)
    res = model.ik(side, T, seed, tip=tip, max_restarts=20)
    if not res.success:
        return None
    return ViewPose(q=res.q, T_base_camera=T, tilt_deg=np.degrees(angles[:2]), roll_deg=math.degrees(angles[2]),
                    distance_m=distance, aim=aim)


def _nearest_q(solved: Sequence[ViewPose], chosen: Sequence[int], cands: np.ndarray, i: int,
               scale: np.ndarray) -> np.ndarray:
    """The joint angles of the solved view whose rotation is nearest candidate i's (the chain's seed)."""
    d = [float(np.linalg.norm((cands[j, :3] - cands[i, :3]) * scale)) for j in chosen]
    return solved[int(np.argmin(d))].q


def joint_tour(poses: list) -> list:
    """Nearest-neighbour tour in joint space (max |dq| over the joints of each pose's ``q``) from
    the first pose: short moves between views."""
    left = list(range(1, len(poses)))
    order = [0]
    while left:
        q = poses[order[-1]].q
        k = min(left, key=lambda j: float(np.max(np.abs(poses[j].q - q))))
        order.append(k)
        left.remove(k)
    return [poses[k] for k in order]
