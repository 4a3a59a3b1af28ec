"""The simulated arm alignment, judged by the grasp (pure: no rospy, no ROS master).

For one robot (an error profile and a seed: :class:`~dualgrasp.sim.errors.TrueRobot`; its arms
differ from the URDF by their mounts, joint zeros and the hand camera's pose on the hand, and its
joints sag: the arm settles at q + steady_state_error(q), the encoders and tf see the settled
angles, tf's poses are the nominal FK of those):

1. **The hand camera calibration first**, as a user does (:func:`calibrate_hand_camera_for`:
   :mod:`dualgrasp.sim.hand_eye_experiment`'s session and calibration, shipped settings): its
   camera-in-hand and intrinsics are the camera perception and the arm alignment use
   (:class:`HandCamera`). :func:`perfect_hand_camera` is the true one (quick tests).
2. **The arm alignment session** (:func:`simulate_alignment_session`, as
   :func:`~dualgrasp.ros.arm_alignment_calibration.run_live` does it on the robot): the left arm at
   grasp.yaml ``plan.start_left`` (settled with its sag); the right arm through
   :func:`~dualgrasp.robot.presentation_poses.generate_presentation_poses` (planned on the nominal
   model from tf's camera pose, kept to :func:`~dualgrasp.perception.arm_alignment.tag_visibility`
   of the calibrated camera), each settled with its sag; each view rendered with
   config/scenes/arm_alignment.yaml at the TRUE camera pose with the tag on the TRUE gripper (true
   FK of the settled angles, the scene's true tag mount), then
   :func:`~dualgrasp.perception.arm_alignment.detect_tag_view` with the calibrated camera and tf's
   poses (nominal FK of the settled angles: the left hand through the calibrated camera mount, the
   right gripper). The n-view set is the presentations of rank < n (farthest-point order: the
   sets are nested, as count=n would choose them) that were detected;
   :func:`~dualgrasp.perception.arm_alignment.solve_arm_alignment` fits Z on it.
3. **The grasp** (:class:`GraspBench`): for each grasp geometry (:func:`grasp_geometries`: the
   Table 1 bar along base y at five table heights and three x), the left arm at its pre-grasp
   pose (``approach_height`` above the left grasp point, nominal IK, settled) is where the camera
   sees the targets from: a true point p is believed at ``p_hat = T_base_camera_believed @
   inv(T_base_camera_true) @ p`` (believed = nominal FK of the left hand @ the calibrated camera
   mount). The left arm is commanded to p_hat_left on the nominal model, the right arm to
   p_hat_right on the planning model (the nominal one, or with the alignment's
   ``RobotModel.with_mount_correction``), gripper pointing down
   (:func:`~dualgrasp.control.plan.gripper_down_rotation`); both settle; the true tips are the
   true FK of the settled angles. Figures: tip errors ``|t - p|`` and the strain along the bar
   ``(t_L - t_R) . axis - |p_L - p_R|`` (negative: the grippers close nearer each other than the
   ribs are apart).
4. **The floor** (:meth:`GraspBench.floor_correction`): the best rigid correction for these very
   grasps, Z fitted by Kabsch to the pairs (nominal right tip, where the camera believes the true
   right tip is) at the uncorrected grasp configurations: the strain it leaves is what no rigid
   correction of the right arm removes (joint zeros, sag differences between configurations).
   Z's error is measured against it (:func:`correction_difference`).

Not simulated: the perception of the grasp targets (their noise: the believed points are exact
images of the true ones through the camera pose error), the verification step, the gripper pads,
the judge; the figures are the kinematic chain's. Frames: ``base`` (REP-103), ``<side>_gripper``
(the URDF's tool frame), the optical frame ``left_hand_camera``. Metres and radians inside; mm,
deg, px in the figures' names.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional, Sequence

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from dualgrasp.config import shipped_config_path
from dualgrasp.control.plan import gripper_down_rotation
from dualgrasp.control.settings import load_grasp_config
from dualgrasp.errors import KinematicsError
from dualgrasp.perception.arm_alignment import (AlignmentRefused, ArmAlignment, ArmAlignmentSettings, TagView,
                                                detect_tag_view, detect_tag_view_undistorted,
                                                load_arm_alignment_settings, solve_arm_alignment, tag_visibility,
                                                undistort_maps)
from dualgrasp.perception.camera import CameraModel
from dualgrasp.perception.hand_eye import load_hand_eye_settings, pose_error
from dualgrasp.perception.markers import make_detector
from dualgrasp.robot.kinematics import RobotModel, load_urdf
from dualgrasp.robot.presentation_poses import PresentationPose, generate_presentation_poses, load_presentation_settings
from dualgrasp.sim.errors import TrueRobot, load_profile, sample_robot_errors
from dualgrasp.sim.hand_eye_experiment import calibrate_session, simulate_session
from dualgrasp.sim.render import SceneRenderer
from dualgrasp.sim.scene import Scene, load_scene
from dualgrasp.transforms import invert_transform, make_transform

__all__ = ["ALIGNMENT_SCENE", "TABLE1_SCENES", "GRASP_CENTRES_X", "BAR_CENTRE_Y", "RIB_Y", "BAR_HEIGHT_M",
           "HandCamera", "calibrate_hand_camera_for", "perfect_hand_camera", "robot_with_errors", "settle",
           "AlignmentSession", "simulate_alignment_session", "GraspGeometry",
           "grasp_geometries", "GraspFigures", "GraspBench", "fit_rigid_points", "correction_difference",
           "AlignmentRun", "run_alignment", "floor_run", "pre_grasp_view_pose"]

#: The scene of the alignment views: no bar, the tag on the TRUE right gripper.
ALIGNMENT_SCENE = "scenes/arm_alignment.yaml"
#: The five Table 1 table heights (natural light; EL_d* have the same tables).
TABLE1_SCENES = tuple(f"scenes/table1_NL_d{i}.yaml" for i in range(1, 6))
#: Bar centres along base x [m] (Fig. 7(a)'s spread of positions), the bar along base y.
GRASP_CENTRES_X = (0.52, 0.62, 0.74)
#: Bar centre along base y [m] (table1_base.yaml's bar).
BAR_CENTRE_Y = 0.12
#: The grasped ribs' y [m]: 0.025 in from each end of the 0.30 m bar.
RIB_Y = {"left": 0.245, "right": 0.005}
#: Bar height [m] (table1_base.yaml); the grasp point is grasp.yaml ``grasp_depth`` below its top.
BAR_HEIGHT_M = 0.04


def robot_with_errors(profile: str, seed: int, mounts: bool = True, joint_zeros: Sequence[str] = ("left", "right"),
                      camera: bool = True, sag: bool = True, nominal: Optional[RobotModel] = None) -> TrueRobot:
    """The robot (``profile``, ``seed``) with only some of its errors (for telling their shares
    apart): the arms' mounts, the joint zeros of the arms in ``joint_zeros``, the hand camera on
    the hand, the sag (the profile's ``gravity_model_error``; not gripping, the payload plays no part)."""
    prof = load_profile(profile, seed=seed)
    if not sag:
        prof = dataclasses.replace(prof, joints=dataclasses.replace(prof.joints, gravity_model_error=0.0))
    s = sample_robot_errors(prof)
    zero3 = {side: np.zeros(3) for side in s.mount_xyz_m}
    s = dataclasses.replace(
        s, mount_xyz_m=s.mount_xyz_m if mounts else zero3, mount_rpy_rad=s.mount_rpy_rad if mounts else zero3,
        joint_zero_offsets_rad={side: v if side in joint_zeros else np.zeros(7)
                                for side, v in s.joint_zero_offsets_rad.items()},
        camera_xyz_m=s.camera_xyz_m if camera else zero3, camera_rpy_rad=s.camera_rpy_rad if camera else zero3)
    return TrueRobot(nominal or load_urdf(), prof, s)


def settle(robot: TrueRobot, side: str, q) -> np.ndarray:
    """Where an arm commanded to ``q`` (7,) comes to rest: q plus its steady-state error (sag; not
    gripping). The encoders report these angles (the error model's convention)."""
    q = np.asarray(q, float)
    return q + robot.steady_state_error(side, q)


def _down(p, psi: float = 0.0) -> np.ndarray:
    return make_transform(gripper_down_rotation(psi), np.asarray(p, float))


def _ik(model: RobotModel, side: str, T: np.ndarray, seed_q) -> np.ndarray:
    res = model.ik(side, T, seed_q)
    if not res.success:
        raise KinematicsError(f"{side} arm: no IK to {np.round(T[:3, 3], 4).tolist()} ({res.message})")
    return res.q


# ============================================================================ the hand camera
@dataclass(frozen=True)
class HandCamera:
    """The hand camera perception uses: ``T_hand_camera`` (4, 4) the optical frame in
    ``left_hand``, ``camera`` its intrinsics (the full sensor's image), ``source`` (how it was
    obtained), ``errors`` (hand_eye_experiment.camera_errors of a calibration: mm, deg, px, %),
    ``gates`` (what the hand camera calibration's shipped gates said: "pass" or a refusal),
    ``joint_offsets`` (7,) [rad]: the left arm's joint zero offsets calibrated with it (zeros:
    none), which perception places the camera with and the controllers plan the left arm with."""

    T_hand_camera: np.ndarray
    camera: CameraModel
    source: str
    errors: Dict[str, float] = field(default_factory=dict)
    gates: str = ""
    joint_offsets: np.ndarray = field(default_factory=lambda: np.zeros(7))

    def left_model(self, nominal: RobotModel) -> RobotModel:
        """The model the left arm is planned on and the camera placed with: the URDF, with the
        calibrated joint zero offsets when there are any."""
        d = np.asarray(self.joint_offsets, float)
        return nominal.with_joint_offsets({"left": d}) if np.any(d) else nominal

    def camera_in_base(self, nominal: RobotModel, q_left) -> np.ndarray:
        """``T_base_camera`` (4, 4) as perception has it with the left arm at encoder angles ``q_left``."""
        return self.left_model(nominal).fk("left", q_left, tip="hand") @ self.T_hand_camera


def calibrate_hand_camera_for(profile: str, seed: int, n_views: int = 15,
                              joint_offsets: Sequence[str] = ()) -> HandCamera:
    """The simulated hand camera calibration of the robot (``profile``, ``seed``) with ``n_views``
    views and the shipped settings (hand_eye_experiment.simulate_session + calibrate_session),
    estimating the zeros of the left arm's ``joint_offsets`` (joint names) too when given; a
    calibration the shipped gates refuse is redone with the gates off (``gates`` says so)."""
    session = simulate_session(profile, seed, n_views)
    shipped = load_hand_eye_settings()
    if joint_offsets:
        shipped = dataclasses.replace(shipped, joint_offsets=tuple(joint_offsets))
    result = calibrate_session(session, n_views, shipped)
    gates = "pass"
    if result.calibration is None:
        gates = result.refusal.split(":")[0]
        result = calibrate_session(session, n_views, shipped.with_gates_off())
    cal = result.calibration
    d = np.zeros(7) if cal.joint_offsets is None else cal.joint_offsets.arm_offsets()
    source = f"hand camera calibration, {n_views} views" + (" + left joint zeros" if joint_offsets else "")
    return HandCamera(cal.T_hand_camera, cal.camera, source, dict(result.after), gates, d)


def perfect_hand_camera(robot: TrueRobot, camera: CameraModel) -> HandCamera:
    """A perfect hand camera calibration: the TRUE camera-in-hand of ``robot`` and ``camera``
    (give the scene's true intrinsics)."""
    q = np.zeros(7)
    T = invert_transform(robot.pose("left", q, tip="hand")) @ robot.pose("left", q, tip="hand_camera")
    return HandCamera(T, camera, "true camera (perfect calibration)")


# ============================================================================ the alignment session
@dataclass(frozen=True)
class AlignmentSession:
    """One simulated alignment session: the robot, its hand camera, the left arm's settled view
    angles ``q_view``, the camera pose there (``T_base_camera_true``, tf's ``T_base_camera_tf``),
    the presentations (in the arm's order) and per presentation its :class:`TagView` (None: not
    detected or at the image edge)."""

    profile: str
    seed: int
    robot: TrueRobot
    camera: HandCamera
    q_view: np.ndarray
    T_base_camera_true: np.ndarray
    T_base_camera_tf: np.ndarray
    poses: List[PresentationPose]
    views: List[Optional[TagView]]
    scene: Scene
    views_undistorted: List[Optional[TagView]] = field(default_factory=list)

    def subset(self, n_views: int, undistorted: bool = False) -> List[TagView]:
        """The detected views among the presentations of rank < ``n_views`` (arm's order);
        ``undistorted``: the corners found in the undistorted images (:func:`detect_tag_view_undistorted`).

        Raises:
            ValueError: more views asked than presented, or undistorted views not recorded.
        """
        if not 1 <= int(n_views) <= len(self.poses):
            raise ValueError(f"n_views must be in 1..{len(self.poses)}, got {n_views}")
        views = self.views_undistorted if undistorted else self.views
        if len(views) != len(self.poses):
            raise ValueError("this session has no undistorted detections")
        return [v for p, v in zip(self.poses, views) if p.rank < int(n_views) and v is not None]


def simulate_alignment_session(profile: str, seed: int, n_views: int = 25, camera: Optional[HandCamera] = None,
                               robot: Optional[TrueRobot] = None, settings: Optional[ArmAlignmentSettings] = None,
                               nominal: Optional[RobotModel] = None, supersample: int = 4,
                               start_left=None, start_right=None,
                               presentation_overrides: Optional[Mapping] = None) -> AlignmentSession:
    """Step 2 of the module docstring with ``n_views`` presentations (the largest set wanted).

    Args:
        profile, seed: the robot (config/sim_errors; ignored when ``robot`` is given, but kept
            in the session's name).
        camera: the hand camera (default :func:`calibrate_hand_camera_for` the robot, 15 views).
        settings: the tag and detection (default the shipped config/arm_alignment.yaml).
        supersample: the renderer's (4: the scenes' default; 2 is quicker).
        start_left, start_right: the arms' angles (default grasp.yaml ``plan.start_left`` / ``start_right``):
            the left one is the view pose.
        presentation_overrides: keys of config/arm_alignment.yaml ``views`` to change (``count`` is ``n_views``).
    Raises:
        KinematicsError: too few presentations reachable and in view.
    """
    nominal = nominal or load_urdf()
    robot = robot or TrueRobot(nominal, load_profile(profile, seed=seed))
    camera = camera or calibrate_hand_camera_for(profile, seed)
    settings = settings or load_arm_alignment_settings()
    plan = load_grasp_config()
    q_left = np.asarray(plan.start_left if start_left is None else start_left, float)
    q_right = np.asarray(plan.start_right if start_right is None else start_right, float)
    q_view = settle(robot, "left", q_left)
    T_cam_true = robot.pose("left", q_view, tip="hand_camera")
    T_cam_tf = camera.camera_in_base(nominal, q_view)
    visible = tag_visibility(camera.camera, T_cam_tf, settings.tag.size, settings.border_margin_px)
    presentation = load_presentation_settings(**{**dict(presentation_overrides or {}), "count": int(n_views)})
    poses = generate_presentation_poses(nominal, T_cam_tf, settings.T_gripper_tag_nominal, presentation, q_right,
                                        visible)
    scene = load_scene(shipped_config_path(ALIGNMENT_SCENE))
    renderer = SceneRenderer(scene, supersample=supersample)
    detector = make_detector(settings.tag.detector_config())
    cam = camera.camera
    maps = undistort_maps(cam)
    views, flat_views = [], []
    for i, p in enumerate(poses):
        q = settle(robot, "right", p.q)
        image = cv2.cvtColor(renderer.render(T_base_camera=T_cam_true, frame_index=i, seed=int(seed),
                                             gripper_poses={"right": robot.pose("right", q)}), cv2.COLOR_BGR2GRAY)
        args = (cam, settings.tag.id, detector, T_cam_tf, robot.nominal_pose("right", q), f"view{i:02d}",
                settings.border_margin_px)
        views.append(detect_tag_view(image, *args))
        flat_views.append(detect_tag_view_undistorted(image, *args, maps=maps))
    return AlignmentSession(str(profile), int(seed), robot, camera, q_view, T_cam_true, T_cam_tf, poses, views,
                            scene, flat_views)


# ============================================================================ the grasps
@dataclass(frozen=True)
class GraspGeometry:
    """One grasp: the true grasp points ``p_left``, ``p_right`` (3,) [m, base] on the bar's ribs;
    ``table_z`` [m] and ``name``."""

    name: str
    table_z: float
    p_left: np.ndarray
    p_right: np.ndarray

    @property
    def axis(self) -> np.ndarray:
        """Unit vector from the right grasp point to the left one (the bar's axis)."""
        d = self.p_left - self.p_right
        return d / np.linalg.norm(d)

    @property
    def span(self) -> float:
        """|p_left - p_right| [m]."""
        return float(np.linalg.norm(self.p_left - self.p_right))


def grasp_geometries(scenes: Sequence[str] = TABLE1_SCENES, centres_x: Sequence[float] = GRASP_CENTRES_X,
                     grasp_depth: Optional[float] = None) -> List[GraspGeometry]:
    """The Table 1 / Table 2 grasp geometries: per scene's table (its ``table.z`` in base) and per
    bar centre x, the ribs at :data:`RIB_Y`, ``grasp_depth`` (default grasp.yaml's) below the bar's
    top (:data:`BAR_HEIGHT_M` above the table)."""
    depth = load_grasp_config().grasp_depth if grasp_depth is None else float(grasp_depth)
    out = []
    for name in scenes:
        z = load_scene(shipped_config_path(name)).table.z
        for x in centres_x:
            h = z + BAR_HEIGHT_M - depth
            out.append(GraspGeometry(f"{name.split('/')[-1].rsplit('.', 1)[0]} x {x:.2f}", float(z),
                                     np.array([x, RIB_Y["left"], h]), np.array([x, RIB_Y["right"], h])))
    return out


def fit_rigid_points(source, target) -> np.ndarray:
    """(4, 4) T minimising sum |target_i - T @ source_i|^2 over rigid transforms (Kabsch:
    scipy Rotation.align_vectors on the centred points); ``source``, ``target`` (N, 3), N >= 3
    not collinear."""
    A = np.asarray(source, float).reshape(-1, 3)
    B = np.asarray(target, float).reshape(-1, 3)
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    R, _ = Rotation.align_vectors(B - cb, A - ca)
    Rm = R.as_matrix()
    return make_transform(Rm, cb - Rm @ ca)


def correction_difference(Z, Z_ref, points) -> Dict[str, float]:
    """How far two corrections of the right arm differ where it grasps: ``mm`` the largest
    |Z p - Z_ref p| over ``points`` (N, 3) [m, base], ``deg`` the rotation between them."""
    P = np.asarray(points, float).reshape(-1, 3)
    Z, Z_ref = np.asarray(Z, float), np.asarray(Z_ref, float)
    d = (P @ Z[:3, :3].T + Z[:3, 3]) - (P @ Z_ref[:3, :3].T + Z_ref[:3, 3])
    return {"mm": 1e3 * float(np.max(np.linalg.norm(d, axis=1))), "deg": math.degrees(pose_error(Z, Z_ref)[1])}


@dataclass(frozen=True)
class GraspFigures:
    """Per geometry (in :attr:`GraspBench.geometries`' order) [mm]: ``right_mm``, ``left_mm`` the
    true tips' distances from the true grasp points, ``strain_mm`` the strain along the bar."""

    right_mm: np.ndarray
    left_mm: np.ndarray
    strain_mm: np.ndarray

    def summary(self) -> Dict[str, float]:
        """Medians and worst cases: ``right_med``, ``right_max``, ``left_med``, ``left_max``,
        ``strain_abs_med``, ``strain_abs_max`` (of |strain|), ``strain_med`` (signed) [mm]."""
        s = np.abs(self.strain_mm)
        return {"right_med": float(np.median(self.right_mm)), "right_max": float(np.max(self.right_mm)),
                "left_med": float(np.median(self.left_mm)), "left_max": float(np.max(self.left_mm)),
                "strain_abs_med": float(np.median(s)), "strain_abs_max": float(np.max(s)),
                "strain_med": float(np.median(self.strain_mm))}


class GraspBench:
    """The grasps of ``geometries`` on ``robot`` with the hand camera ``camera`` (step 3 of the
    module docstring). The left arm's part (its pre-grasp, what the camera believes, its tip) does
    not depend on the right arm's model: computed once here.

    Args:
        robot: the true robot; camera: the hand camera perception uses.
        geometries: the grasps (default :func:`grasp_geometries`).
        start_left, start_right: IK seeds (default grasp.yaml's start poses).
        approach_height: pre-grasp height [m] (default grasp.yaml ``approach_height``).
    Raises:
        KinematicsError: a pose the nominal left arm cannot reach.
    """

    def __init__(self, robot: TrueRobot, camera: HandCamera, geometries: Optional[Sequence[GraspGeometry]] = None,
                 start_left=None, start_right=None, approach_height: Optional[float] = None):
        plan = load_grasp_config()
        self.robot = robot
        self.nominal = robot.nominal
        self.camera = camera
        self.start_right = np.asarray(plan.start_right if start_right is None else start_right, float)
        start_left = np.asarray(plan.start_left if start_left is None else start_left, float)
        h = plan.approach_height if approach_height is None else float(approach_height)
        given = list(geometries) if geometries is not None else grasp_geometries()
        self.geometries = [g for g in given if self._reachable(g, h, start_left)]
        #: the geometries left out: an arm of the nominal model does not reach its grasp pointing down
        self.unreachable = [g.name for g in given if g not in self.geometries]
        if not self.geometries:
            raise KinematicsError("no grasp geometry is reachable by both arms")
        self.believed_left, self.believed_right, left_tips = [], [], []
        self.believe: List[np.ndarray] = []     # per geometry: believed point = B @ true point
        left_model = camera.left_model(self.nominal)
        for g in self.geometries:
            q_pre = settle(robot, "left", _ik(left_model, "left", _down(g.p_left + [0.0, 0.0, h]), start_left))
            T_true = robot.pose("left", q_pre, tip="hand_camera")
            T_believed = camera.camera_in_base(self.nominal, q_pre)
            B = T_believed @ invert_transform(T_true)
            self.believe.append(B)
            pl, pr = B[:3, :3] @ g.p_left + B[:3, 3], B[:3, :3] @ g.p_right + B[:3, 3]
            self.believed_left.append(pl)
            self.believed_right.append(pr)
            q = settle(robot, "left", _ik(left_model, "left", _down(pl), q_pre))
            left_tips.append(robot.pose("left", q)[:3, 3])
        self.left_tips = np.array(left_tips)

    def _reachable(self, g: GraspGeometry, approach_height: float, start_left) -> bool:
        """Both arms of the nominal model reach the geometry's grasp points (and the left one its
        pre-grasp pose) pointing down, from the IK seeds the bench uses."""
        return all(self.nominal.ik(side, _down(p), seed).success for side, p, seed in (
            ("left", g.p_left + [0.0, 0.0, approach_height], start_left), ("left", g.p_left, start_left),
            ("right", g.p_right, self.start_right)))

    def right_configurations(self, planning: RobotModel) -> List[np.ndarray]:
        """The right arm's settled angles (7,) per geometry, commanded to the believed right grasp
        point by IK on ``planning``."""
        return [settle(self.robot, "right", _ik(planning, "right", _down(p), self.start_right))
                for p in self.believed_right]

    def evaluate(self, planning: RobotModel) -> GraspFigures:
        """The grasps with the right arm planned on ``planning`` (the nominal model: no alignment)."""
        tips = np.array([self.robot.pose("right", q)[:3, 3] for q in self.right_configurations(planning)])
        right = [np.linalg.norm(t - g.p_right) for t, g in zip(tips, self.geometries)]
        left = [np.linalg.norm(t - g.p_left) for t, g in zip(self.left_tips, self.geometries)]
        strain = [float(np.dot(tl - tr, g.axis) - g.span) for tl, tr, g in zip(self.left_tips, tips, self.geometries)]
        return GraspFigures(1e3 * np.array(right), 1e3 * np.array(left), 1e3 * np.array(strain))

    def floor_correction(self) -> np.ndarray:
        """Z (4, 4) of the best rigid correction for these grasps: Kabsch of the nominal right tips
        onto where the camera believes the true right tips are, at the uncorrected grasp
        configurations."""
        nominal_tips, believed_tips = [], []
        for q, B in zip(self.right_configurations(self.nominal), self.believe):
            nominal_tips.append(self.robot.nominal_pose("right", q)[:3, 3])
            t = self.robot.pose("right", q)[:3, 3]
            believed_tips.append(B[:3, :3] @ t + B[:3, 3])
        return fit_rigid_points(nominal_tips, believed_tips)

    @property
    def right_points(self) -> np.ndarray:
        """(N, 3) the true right grasp points [m]."""
        return np.array([g.p_right for g in self.geometries])


# ============================================================================ one fit, judged
@dataclass(frozen=True)
class AlignmentRun:
    """The alignment of the n-view set: ``alignment`` (fitted with the gates off), ``gates``
    ("pass" or the shipped gates' refusal reason), ``figures`` (the grasps with it),
    ``z_error`` (:func:`correction_difference` against the floor's Z), ``n_detected``."""

    n_views: int
    n_detected: int
    alignment: ArmAlignment
    gates: str
    figures: GraspFigures
    z_error: Dict[str, float]


def run_alignment(session: AlignmentSession, n_views: int, bench: GraspBench, Z_floor: np.ndarray,
                  settings: Optional[ArmAlignmentSettings] = None, undistorted: bool = False) -> AlignmentRun:
    """Fit Z on the session's n-view set with ``settings`` (default the shipped ones); a refusal is
    recorded in ``gates`` and the fit redone with the gates off, so every set gets figures; then
    the grasps with the corrected planning model and Z against ``Z_floor``. ``undistorted``: the
    corners found in the undistorted images (:meth:`AlignmentSession.subset`)."""
    settings = settings or load_arm_alignment_settings()
    views = session.subset(n_views, undistorted)
    gates = "pass"
    try:
        alignment = solve_arm_alignment(views, settings.tag.size, settings.T_gripper_tag_nominal, settings)
    except AlignmentRefused as exc:
        gates = exc.reason.value
        open_gates = settings.with_gates_off()
        alignment = solve_arm_alignment(views, open_gates.tag.size, open_gates.T_gripper_tag_nominal, open_gates)
    planning = bench.nominal.with_mount_correction(alignment.corrections())
    return AlignmentRun(int(n_views), len(views), alignment, gates, bench.evaluate(planning),
                        correction_difference(alignment.T_seen_urdf, Z_floor, bench.right_points))


def floor_run(bench: GraspBench) -> Dict[str, object]:
    """The floor: its Z and the grasps' figures with it."""
    Z = bench.floor_correction()
    return {"Z": Z, "figures": bench.evaluate(bench.nominal.with_mount_correction({"right": Z}))}


def pre_grasp_view_pose(geometry: GraspGeometry, approach_height: Optional[float] = None,
                        nominal: Optional[RobotModel] = None, start_left=None) -> np.ndarray:
    """(7,) left arm angles of ``geometry``'s left pre-grasp pose (nominal IK, gripper down): a view
    pose for the alignment near where the camera sees the targets from."""
    plan = load_grasp_config()
    h = plan.approach_height if approach_height is None else float(approach_height)
    seed = plan.start_left if start_left is None else start_left
    return _ik(nominal or load_urdf(), "left", _down(geometry.p_left + [0.0, 0.0, h]), seed)
