"""calibrate_arm_alignment live: the left hand camera holds still at its view pose, the right
gripper presents the tag fixed on it at generated poses below the camera, each image is recorded
with tf's ``base -> left_hand`` and ``base -> right_gripper`` at its stamp, then
:mod:`dualgrasp.perception.arm_alignment` estimates the right arm's correction ``Z`` (its poses
as the left camera sees them = Z @ the URDF's) and the tag's mount, and the file the main
controller loads (grasp.yaml ``arm_alignment_file``) is written (scripts/calibrate_arm_alignment,
launch/calibrate_arm_alignment.launch).

Why: the two arms' URDF mounts are each measured to about a millimetre and a few tenths of a
degree; over the 0.3 m between the grippers that is 3-4 mm of grasp strain, and the left camera,
riding on the left arm, cannot see the right arm's share. The tag on the right gripper lets it.

- :func:`~dualgrasp.perception.arm_alignment.tag_visibility` (re-exported here): whether the camera
  would see the whole tag (with its quiet zone) at a pose: the presentation poses keep to it.
- :func:`camera_in_base`: the camera's pose from tf's hand pose and the camera mount (the hand
  camera calibration's when given: the same the perception nodes use, so the correction is
  relative to the camera the targets are measured with).
- :func:`run_live`: the whole procedure (moves and captures injected: :class:`LiveCapture` and
  ``Limb.move_to_positions`` on the robot, fakes in the tests); returns the exit code (0,
  :data:`EXIT_REFUSED` when the data are too poor, nothing written).

Both arms move: the left one to the view pose, the right one below the left hand. The presentation
poses are generated on the nominal model and nothing checks them for collision: run ``--dry-run``
first on a real robot and watch the first moves with a hand on the e-stop.

Frames: ``base``, ``left_hand``, the optical frame ``left_hand_camera``, ``right_gripper``, the
tag frame (z out of its printed face). Metres, radians, pixels.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from dualgrasp.perception.arm_alignment import (AlignmentRefused, ArmAlignmentSettings, TagView, detect_tag_view,
                                                detect_tag_view_undistorted, solve_arm_alignment, tag_visibility,
                                                undistort_maps, write_arm_alignment)
from dualgrasp.perception.camera import CameraModel
from dualgrasp.perception.hand_eye import CameraMount, load_camera_calibration
from dualgrasp.robot.kinematics import RobotModel
from dualgrasp.robot.presentation_poses import PresentationPose, PresentationSettings, generate_presentation_poses
from dualgrasp.robot.spec import HAND_CAMERA, gripper_frame, hand_frame
from dualgrasp.ros.hand_camera_calibration import Capture, CaptureSession, nominal_camera_in_hand

__all__ = ["EXIT_REFUSED", "ALIGNED_SIDE", "tag_visibility", "camera_in_base", "camera_setup", "tag_views", "run_live"]

#: Exit code when the calibration is refused (poor data): nothing is written.
EXIT_REFUSED = 2
#: The arm whose gripper carries the tag (the one without a camera in the paper's method).
ALIGNED_SIDE = "right"


def camera_in_base(capture: Capture, camera_mount: CameraMount) -> np.ndarray:
    """``T_base_camera`` (4, 4) of a capture: tf's hand pose at its stamp through the camera mount
    (with the mount's joint zero offsets: the capture's arm chain, :meth:`CameraMount.camera_in_base`).

    Raises:
        ValueError: a mount with joint offsets and a capture without the arm's chain.
    """
    return camera_mount.camera_in_base(capture.T_base_hand, capture.chain)


def camera_setup(model: RobotModel, calibration_file: Optional[str] = None,
                 log: Callable[..., None] = print) -> Tuple[CameraMount, Callable[[Capture], CameraModel]]:
    """``(camera_mount, camera_for)``: the hand camera calibration's mount (with its joint zero
    offsets, if any) and intrinsics when ``calibration_file`` is given (what the perception nodes
    use with perception.yaml ``camera_calibration_file``: the correction is then relative to the
    camera that measures the targets), else the URDF's camera and each image's camera_info (with
    a warning).

    Raises:
        ConfigError: an unreadable or malformed calibration file.
    """
    if not calibration_file:
        log("no camera calibration given: the URDF's hand camera and camera_info are used; give the hand camera "
            "calibration the perception nodes use (perception.yaml camera_calibration_file)")
        return _nominal_mount(model), lambda c: c.camera
    calibration = load_camera_calibration(Path(calibration_file).expanduser())
    mount = calibration.camera_mount(str(calibration_file))
    if mount is None:
        log("%s has no camera mount: the URDF's hand camera is used with its intrinsics", calibration_file)
        mount = _nominal_mount(model)

    def camera_for(c: Capture) -> CameraModel:
        return calibration.image_model(c.image.shape[1], c.image.shape[0], c.roi)

    return mount, camera_for


def _nominal_mount(model: RobotModel) -> CameraMount:
    return CameraMount(hand_frame("left"), HAND_CAMERA, nominal_camera_in_hand(model))


def tag_views(captures: Sequence[Capture], camera_mount: CameraMount, camera_for: Callable[[Capture], CameraModel],
              settings: ArmAlignmentSettings, detector, log: Callable[..., None] = print) -> List[TagView]:
    """The tag's corners in each capture, with the camera and gripper poses tf gave at its stamp;
    a capture without the tag (or with a corner at the image edge) is left out with a log line."""
    frame = gripper_frame(ALIGNED_SIDE)
    views, maps = [], {}
    for i, c in enumerate(captures):
        camera = camera_for(c)
        args = (c.image, camera, settings.tag.id, detector, camera_in_base(c, camera_mount), c.frames[frame])
        kw = dict(name=f"view{i:02d}@{c.stamp:.3f}", border_margin_px=settings.border_margin_px)
        if settings.undistorted_detection:
            key = (camera.K.tobytes(), camera.D.tobytes(), camera.width, camera.height)
            maps.setdefault(key, undistort_maps(camera))
            view = detect_tag_view_undistorted(*args, maps=maps[key], **kw)
        else:
            view = detect_tag_view(*args, **kw)
        if view is None:
            log("view %d: tag %d not found (or at the image edge): left out", i, settings.tag.id)
            continue
        views.append(view)
    return views


def _describe(p: PresentationPose) -> str:
    return (f"tag {p.height_m:.2f} m below the camera, yaw {p.yaw_deg:.0f} deg, tilt {p.tilt_deg[0]:.0f} "
            f"{p.tilt_deg[1]:.0f} deg")


def run_live(model: RobotModel, settings: ArmAlignmentSettings, view_settings: PresentationSettings, detector,
             move_left: Callable, move_right: Callable, capture: Callable, view_q_left, q_left_now, q_right_now,
             camera_mount: CameraMount, camera_for: Callable[[Capture], CameraModel], out_path, settle_s: float,
             clock: Callable[[], float] = time.time, sleep: Callable[[float], None] = time.sleep,
             log: Callable[..., None] = print, dry_run: bool = False, source: str = "") -> int:
    """The whole live alignment (see the module docstring); returns the exit code.

    Args:
        model: the robot's URDF model (IK for the presentations).
        settings, view_settings: config/arm_alignment.yaml (perception's sections, ``views``).
        move_left, move_right: ``move(q)`` moves that arm to joint angles q (7,) and returns when reached.
        capture: ``capture(after_s)`` the next image stamped after ``after_s`` with tf's left hand and
            right gripper poses (:class:`~dualgrasp.ros.hand_camera_calibration.LiveCapture` with
            ``extra_frames=("right_gripper",)``).
        view_q_left: (7,) where the left camera looks from (the controllers' start pose).
        q_left_now, q_right_now: (7,) the arms' angles now (both return there at the end; the
            right one seeds the IK).
        camera_mount: the camera on the left hand (calibrated, or the URDF's: :func:`camera_setup`);
            with joint zero offsets the captures must carry the arm's chain
            (:meth:`CameraMount.chain_links` given to the LiveCapture).
        camera_for: the camera model of a capture's image (calibrated, or its camera_info's).
        dry_run: move the left arm to the view pose, generate and log the presentations, do not
            move the right arm.
    """
    move_left(np.asarray(view_q_left, float))
    sleep(settle_s)
    first = capture(clock())
    T_base_camera = camera_in_base(first, camera_mount)
    visible = tag_visibility(camera_for(first), T_base_camera, settings.tag.size, settings.border_margin_px)
    poses = generate_presentation_poses(model, T_base_camera, settings.T_gripper_tag_nominal, view_settings,
                                        q_right_now, visible, side=ALIGNED_SIDE)
    log("camera at (%.3f, %.3f, %.3f) m in base; %d presentations of tag %d", *T_base_camera[:3, 3], len(poses),
        settings.tag.id)
    for i, p in enumerate(poses):
        log("presentation %d: gripper at (%.3f, %.3f, %.3f), %s", i, *p.T_base_gripper[:3, 3], _describe(p))
    if dry_run:
        move_left(np.asarray(q_left_now, float))
        return 0
    session = CaptureSession(move_right, capture, settle_s, clock=clock, sleep=sleep, log=log)
    try:
        captures = session.record(poses, describe=_describe)
    finally:
        move_right(np.asarray(q_right_now, float))
        move_left(np.asarray(q_left_now, float))
    views = tag_views(captures, camera_mount, camera_for, settings, detector, log)
    try:
        result = solve_arm_alignment(views, settings.tag.size, settings.T_gripper_tag_nominal, settings,
                                     side=ALIGNED_SIDE)
    except AlignmentRefused as exc:
        log("arm alignment refused (%s): %s; nothing written", exc.reason.value, exc)
        return EXIT_REFUSED
    path = write_arm_alignment(Path(out_path).expanduser(), result, source=source)
    log("arm alignment: %s; wrote %s (grasp.yaml controller arm_alignment_file)", result.describe(), path)
    return 0
