"""The simulated hand camera calibration (pure: no rospy, no ROS master).

For one robot (an error profile and a seed: :func:`~dualgrasp.sim.errors.sample_robot_errors`,
:class:`~dualgrasp.sim.errors.TrueRobot`) and a number of views, :func:`run_calibration_experiment`

1. places the calibration board (config/calibration_board.yaml) flat on the table: its tags are the
   scene's free markers (the gaps between their white quiet zones show the table; the tags are
   printed at their nominal size: a calibration board is measured);
2. generates the view poses (:func:`~dualgrasp.robot.view_poses.generate_view_poses`, IK on the
   NOMINAL model, as on the robot);
3. per view: the arm settles at the commanded angles plus its steady-state error (sag under the
   gravity its compensation misses; not gripping); the joint encoders report those angles (the
   error model's convention: joint_states include lag and sag). The camera's TRUE pose is the true
   model's FK there (mount and joint-zero offsets, the true camera on the hand); the hand pose
   RECORDED is what tf says: the nominal URDF's FK of the same encoder angles. Assumed: the arm is
   at rest when the image is taken (lag settled), so the image stamp's tf is the rest pose and the
   camera latency and clock offset play no part. The arm's chain split at every joint is recorded
   too (what tf's link poses give, :mod:`dualgrasp.robot.joint_chain`), for the joint-zero estimate;
4. renders the board view through the TRUE intrinsics (SceneRenderer, the scene's true camera:
   camera.py BAXTER_LEFT_HAND_1280x800) with sensor noise and blur; the robot's camera_info is the
   nominal model (the true one with ``calibration_error``, by default the defaults of
   config/scenes/table1_base.yaml: focal +1 %, principal point (+2, -1.5) px, distortion x 0.9);
5. runs :func:`~dualgrasp.perception.hand_eye.calibrate_hand_camera` and compares with the truth.

**The floor.** tf's hand pose differs from the true one by the arm's own errors (mount offset,
joint-zero offsets; the sag is in the encoder angles, so it does not enter tf's error here). A
hand-eye fit absorbs what is constant across the views (the mount offset goes into the board's
pose in base; a w2 zero offset is a constant rotation of the hand: it goes into the camera-in-hand)
but not the configuration-dependent rest. :func:`camera_pose_floor` feeds the estimator the TRUE
board poses (no image, no noise) with the recorded hand poses: the camera-in-hand error it reaches
is the floor of any image-based estimate with these views on this robot.

Errors are reported against the true camera-in-hand (``T_hand_camera`` of the true model):
translation [mm], rotation [deg]; and as what perception sees: the camera pose in base that
tf's hand pose and the camera-in-hand give, against the true camera pose, RMS over the views.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from dualgrasp.config import deep_merge, shipped_config_path
from dualgrasp.perception.camera import CameraModel
from dualgrasp.perception.hand_eye import (BoardGeometry, CalibrationRefused, HandCameraCalibration,
                                           HandEyeSettings, JointOffsets, calibrate_hand_camera_images, load_board,
                                           load_hand_eye_settings,
                                           pose_error, solve_hand_eye)
from dualgrasp.perception.markers import DetectorConfig, make_detector
from dualgrasp.robot.joint_chain import ChainSample, chain_links, sample_from_model
from dualgrasp.robot.kinematics import RobotModel, load_urdf
from dualgrasp.robot.view_poses import ViewPoseSettings, generate_view_poses, load_view_settings
from dualgrasp.sim.errors import TrueRobot, load_profile, sample_robot_errors
from dualgrasp.sim.render import SceneRenderer
from dualgrasp.sim.scene import Scene, load_scene_mapping, parse_scene
from dualgrasp.transforms import invert_transform

__all__ = ["SEED_Q", "BOARD_CENTRE_XY", "CAMERA_HEIGHT_M", "default_calibration_error", "CalibrationTruth",
           "ExperimentResult", "SimulatedSession", "board_scene", "camera_pose_floor", "simulate_session",
           "calibrate_session", "run_calibration_experiment", "camera_errors"]

#: Left arm angles with the hand camera straight down at about (0.62, 0.12, 0.30) in base
#: (config/scenes/table1_base.yaml): the seed of the view poses' IK.
SEED_Q = np.array([-0.7441, -1.1298, -0.4112, 1.5767, 0.1869, 1.163, -0.4091])
#: Board centre (x, y) in base [m] and the reference camera's height above it [m].
BOARD_CENTRE_XY = (0.65, 0.12)
CAMERA_HEIGHT_M = 0.40
_TABLE_Z_M = 0.30 - CAMERA_HEIGHT_M


def default_calibration_error() -> dict:
    """The camera_info errors of config/scenes/table1_base.yaml (focal_pct, principal_point_px,
    distortion_scale; not printed_size_pct: the board is measured)."""
    err = dict(load_scene_mapping(shipped_config_path("scenes/table1_base.yaml"))["calibration_error"])
    err.pop("printed_size_pct", None)
    return err


def board_scene(board: BoardGeometry, T_first_camera: np.ndarray, calibration_error: Mapping,
                centre_xy=BOARD_CENTRE_XY, yaw: float = 0.0, table_z: float = _TABLE_Z_M,
                overrides: Optional[Mapping] = None) -> Scene:
    """A scene with the board's tags as free markers on the table (board frame = marker frames'
    orientation, yaw ``yaw`` [rad] about base z, centre ``centre_xy``), the camera at
    ``T_first_camera`` (the scene needs one pose; views pass their own) and ``calibration_error``."""
    c, s = math.cos(yaw), math.sin(yaw)
    markers = []
    for tag in board.ids:
        x, y, _ = board.tag_center(tag)
        markers.append({"family": board.family, "id": int(tag), "size": board.tag_size_m,
                        "printed_size": board.tag_size_m, "quiet_zone_cells": 1,
                        "pose": {"x": float(centre_xy[0] + c * x - s * y), "y": float(centre_xy[1] + s * x + c * y),
                                 "yaw": float(yaw)}})
    rpy = Rotation.from_matrix(T_first_camera[:3, :3]).as_euler("xyz")
    raw = {"camera": {"pose": {"position": [float(v) for v in T_first_camera[:3, 3]], "rpy": [float(v) for v in rpy]}},
           "calibration_error": dict(calibration_error), "table": {"z": float(table_z)},
           "objects": [], "free_markers": markers}
    if overrides:
        raw = deep_merge(raw, overrides)
    return parse_scene(raw, name="hand_eye_board")


@dataclass(frozen=True)
class CalibrationTruth:
    """The truth of one simulated robot: ``T_hand_camera`` (true) and ``T_hand_camera_nominal``
    (URDF), the true and the published cameras, the board in base, per view the true camera
    pose, tf's hand pose and the arm's chain split at every joint (tf's link poses);
    ``joint_offsets_true`` (7,) [rad]: the left arm's zero offsets in the convention of
    :meth:`~dualgrasp.robot.kinematics.RobotModel.with_joint_offsets` (the true arm at encoder
    angles q is the URDF's at q + d)."""

    T_hand_camera: np.ndarray
    T_hand_camera_nominal: np.ndarray
    true_camera: CameraModel
    nominal_camera: CameraModel
    T_base_board: np.ndarray
    T_base_camera_true: List[np.ndarray]
    T_base_hand_tf: List[np.ndarray]
    chains: List[ChainSample] = field(default_factory=list)
    joint_offsets_true: np.ndarray = field(default_factory=lambda: np.zeros(7))


@dataclass(frozen=True)
class ExperimentResult:
    """One run: profile, seed, views; ``calibration`` (None when refused: ``refusal``); the
    errors before (nominal) and after; the floor; extras (mapping)."""

    profile: str
    seed: int
    n_views: int
    truth: CalibrationTruth
    calibration: Optional[HandCameraCalibration]
    refusal: str
    before: Dict[str, float]
    after: Dict[str, float]
    floor: Dict[str, float]
    extras: Dict = field(default_factory=dict)


def camera_errors(T_hand_camera: np.ndarray, camera: CameraModel, truth: CalibrationTruth,
                  joint_offsets: Optional[JointOffsets] = None) -> Dict[str, float]:
    """Errors of a camera-in-hand and intrinsics against the truth: ``xyz_mm``, ``rot_deg``
    (camera-in-hand), ``base_mm``/``base_deg`` (RMS over the views of tf hand @ camera-in-hand
    vs the true camera pose; with ``joint_offsets``, the hand placed with them as perception
    does), ``spread_mm``/``spread_deg`` (RMS over the views of that error about its mean: the part
    that changes with the arm's pose; a constant error, e.g. the arm's mount, is the same for the
    camera and the arm's gripper and for the arm alignment a rigid correction), ``pp_px``
    (principal point distance), ``focal_pct`` (largest of fx, fy relative errors)."""
    dt, dr = pose_error(T_hand_camera, truth.T_hand_camera)
    if joint_offsets is None:
        hands = truth.T_base_hand_tf
    else:
        hands = [c.restricted(joint_offsets.joints).pose(joint_offsets.offsets_rad) for c in truth.chains]
    base = [pose_error(H @ T_hand_camera, T) for H, T in zip(hands, truth.T_base_camera_true)]
    # the part of the camera's error in base that changes with the arm's pose: what neither the left
    # arm (planned through the same chain) nor a rigid correction of the right arm can take
    E = [H @ T_hand_camera @ invert_transform(T) for H, T in zip(hands, truth.T_base_camera_true)]
    E_mean = np.eye(4)
    E_mean[:3, :3] = Rotation.from_matrix(np.array([e[:3, :3] for e in E])).mean().as_matrix()
    E_mean[:3, 3] = np.mean([e[:3, 3] for e in E], axis=0)
    spread = [pose_error(e, E_mean) for e in E]
    tc = truth.true_camera
    return {"xyz_mm": 1e3 * dt, "rot_deg": math.degrees(dr),
            "base_mm": 1e3 * math.sqrt(float(np.mean([b[0] ** 2 for b in base]))),
            "base_deg": math.degrees(math.sqrt(float(np.mean([b[1] ** 2 for b in base])))),
            "spread_mm": 1e3 * math.sqrt(float(np.mean([b[0] ** 2 for b in spread]))),
            "spread_deg": math.degrees(math.sqrt(float(np.mean([b[1] ** 2 for b in spread])))),
            "pp_px": float(math.hypot(camera.cx - tc.cx, camera.cy - tc.cy)),
            "focal_pct": 100.0 * max(abs(camera.fx / tc.fx - 1.0), abs(camera.fy / tc.fy - 1.0))}


def camera_pose_floor(truth: CalibrationTruth, board: BoardGeometry, methods: Sequence[str]) -> Dict[str, float]:
    """The camera-in-hand error of the hand-eye estimator fed the TRUE board poses (no image
    noise) with tf's hand poses (the arm's errors only): best method by residual, as the
    calibration picks. Returns ``xyz_mm``, ``rot_deg``, ``base_mm``, ``base_deg``, ``method``."""
    T_cam_board = [invert_transform(T) @ truth.T_base_board for T in truth.T_base_camera_true]
    best = solve_hand_eye(truth.T_base_hand_tf, T_cam_board, board.outline(), methods)[0]
    out = camera_errors(best.T_hand_camera, truth.true_camera, truth)
    return {"xyz_mm": out["xyz_mm"], "rot_deg": out["rot_deg"], "base_mm": out["base_mm"], "base_deg": out["base_deg"],
            "method": best.method}


@dataclass(frozen=True)
class SimulatedSession:
    """The recorded data of one simulated calibration session: ``truth`` (over all views),
    ``images`` (raw mono8, one per view, in the arm's order; tf's hand poses are
    ``truth.T_base_hand_tf``), ``ranks`` (each view's place in the view selection: the n-view set
    is ranks < n), the profile name, the seed, the board, its detector and the scene."""

    profile: str
    seed: int
    truth: CalibrationTruth
    images: List[np.ndarray]
    ranks: List[int]
    board: BoardGeometry
    detector: DetectorConfig
    scene: Scene

    def subset(self, n_views: int) -> Tuple[List[np.ndarray], CalibrationTruth]:
        """The images of the n-view set (ranks < n, in the arm's order) and the truth restricted to them.

        Raises:
            ValueError: more views asked than recorded.
        """
        if not 1 <= int(n_views) <= len(self.images):
            raise ValueError(f"n_views must be in 1..{len(self.images)}, got {n_views}")
        keep = [i for i, r in enumerate(self.ranks) if r < int(n_views)]
        t = self.truth
        truth = dataclasses.replace(t, T_base_camera_true=[t.T_base_camera_true[i] for i in keep],
                                    T_base_hand_tf=[t.T_base_hand_tf[i] for i in keep],
                                    chains=[t.chains[i] for i in keep] if t.chains else [])
        return [self.images[i] for i in keep], truth


def simulate_session(profile: str, seed: int, n_views: int, board: Optional[BoardGeometry] = None,
                     detector: Optional[DetectorConfig] = None, view_settings: Optional[ViewPoseSettings] = None,
                     calibration_error: Optional[Mapping] = None, nominal: Optional[RobotModel] = None,
                     scene_overrides: Optional[Mapping] = None, board_yaw: Optional[float] = None) -> SimulatedSession:
    """Steps 1-4 of the module docstring for ``n_views`` views (the largest set wanted: smaller
    sets are its subsets, :meth:`SimulatedSession.subset`).

    Args:
        profile: error profile name or file (config/sim_errors); seed: the robot's seed.
        board, detector: default config/calibration_board.yaml's.
        view_settings: default the shipped ``views`` (its count is replaced by ``n_views``).
        calibration_error: camera_info errors (default :func:`default_calibration_error`).
        scene_overrides: merged into the board scene (e.g. ``{"camera": {"noise_sigma": 0}}``).
        board_yaw: board yaw on the table [rad] (default: drawn from the seed, within +-0.3).
    """
    if board is None or detector is None:
        b, d = load_board()
        board, detector = board or b, detector or d
    view_settings = view_settings or load_view_settings()
    view_settings = dataclasses.replace(view_settings, count=int(n_views),
                                        candidates=max(view_settings.candidates, int(n_views)))
    nominal = nominal or load_urdf()
    prof = load_profile(profile, seed=seed)
    robot = TrueRobot(nominal, prof, sample_robot_errors(prof))
    rng = np.random.default_rng([int(seed), 0x6861])
    yaw = float(rng.uniform(-0.3, 0.3)) if board_yaw is None else float(board_yaw)
    target = np.array([BOARD_CENTRE_XY[0], BOARD_CENTRE_XY[1], _TABLE_Z_M])
    poses = generate_view_poses(nominal, target, view_settings, SEED_Q)
    links = chain_links(nominal, "left", nominal.arm_joint_names("left"), tip="hand")
    truth_poses, tf_hands, chains = [], [], []
    for v in poses:
        q = v.q + robot.steady_state_error("left", v.q)     # the arm settles with its sag; encoders see it
        truth_poses.append(robot.pose("left", q, tip="hand_camera"))
        tf_hands.append(robot.nominal_pose("left", q, tip="hand"))
        chains.append(sample_from_model(nominal, "left", q, links))
    scene = board_scene(board, truth_poses[0], calibration_error if calibration_error is not None
                        else default_calibration_error(), yaw=yaw, overrides=scene_overrides)
    q0 = poses[0].q
    T_hand_cam_true = invert_transform(robot.pose("left", q0, tip="hand")) @ robot.pose("left", q0, tip="hand_camera")
    T_hand_cam_nom = invert_transform(nominal.fk("left", q0, tip="hand")) @ nominal.fk("left", q0, tip="hand_camera")
    c, s = math.cos(yaw), math.sin(yaw)
    T_base_board = np.eye(4)
    T_base_board[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T_base_board[:3, 3] = [BOARD_CENTRE_XY[0], BOARD_CENTRE_XY[1], scene.table.z]
    truth = CalibrationTruth(T_hand_cam_true, T_hand_cam_nom, scene.camera.true_model, scene.camera.nominal_model,
                             T_base_board, truth_poses, tf_hands, chains,
                             -np.asarray(robot.sample.joint_zero_offsets_rad["left"], float))
    renderer = SceneRenderer(scene)
    images = [cv2.cvtColor(renderer.render(T_base_camera=T, frame_index=i), cv2.COLOR_BGR2GRAY)
              for i, T in enumerate(truth_poses)]
    return SimulatedSession(prof.name, int(seed), truth, images, [v.rank for v in poses], board, detector, scene)


def calibrate_session(session: SimulatedSession, n_views: int, settings: Optional[HandEyeSettings] = None
                      ) -> ExperimentResult:
    """Step 5 on the n-view set of ``session``: the calibration (or its refusal), the errors
    before and after, the floor (:func:`camera_pose_floor` on the same views)."""
    settings = settings or load_hand_eye_settings()
    images, truth = session.subset(n_views)
    board = session.board
    before = camera_errors(truth.T_hand_camera_nominal, truth.nominal_camera, truth)
    floor = camera_pose_floor(truth, board, settings.methods)
    extras = {}
    try:
        cal = calibrate_hand_camera_images(images, truth.T_base_hand_tf, board, make_detector(session.detector),
                                           truth.nominal_camera, settings,
                                           chains=truth.chains if settings.joint_offsets else None)
    except CalibrationRefused as exc:
        return ExperimentResult(session.profile, session.seed, int(n_views), truth, None, f"{exc.reason.value}: {exc}",
                                before, {}, floor, extras)
    after = camera_errors(cal.T_hand_camera, cal.camera, truth, cal.joint_offsets)
    if cal.joint_offsets is not None:
        o = cal.joint_offsets
        names = session.truth.chains[0].joints
        true_d = np.array([truth.joint_offsets_true[names.index(j)] for j in o.joints])
        extras["joint_offsets"] = {"joints": list(o.joints), "estimated_deg": np.degrees(o.offsets_rad).tolist(),
                                   "true_deg": np.degrees(true_d).tolist(), "sd_deg": np.degrees(o.sd_rad).tolist(),
                                   "error_deg": np.degrees(o.offsets_rad - true_d).tolist()}
    extras["tags_per_view"] = [v.n_tags for v in cal.views]
    extras["per_method"] = {s.method: camera_errors(s.T_hand_camera, cal.intrinsics.camera, truth)
                            for s in cal.solutions}
    extras["board_plane_error_mm"] = 1e3 * abs(cal.plane.table_z_m - session.scene.table.z)
    extras["board_tilt_deg"] = cal.plane.tilt_deg
    return ExperimentResult(session.profile, session.seed, int(n_views), truth, cal, "", before, after, floor, extras)


def run_calibration_experiment(profile: str, seed: int, n_views: int, settings: Optional[HandEyeSettings] = None,
                               **session_args) -> ExperimentResult:
    """One simulated calibration with ``n_views`` views (:func:`simulate_session` then
    :func:`calibrate_session`); ``settings``: estimation and gates (default the shipped ones; pass
    ``settings.with_gates_off()`` for the figures of poor data too)."""
    return calibrate_session(simulate_session(profile, seed, n_views, **session_args), n_views, settings)
