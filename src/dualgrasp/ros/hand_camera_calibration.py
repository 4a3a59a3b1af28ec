"""calibrate_hand_camera live: the left arm moves the hand camera over the board, each image is
recorded with tf's hand pose at its stamp, then perception.hand_eye estimates the intrinsics, the
camera on the hand and the table plane and the files are written (scripts/calibrate_hand_camera,
launch/calibrate_hand_camera.launch).

- :func:`locate_board`: where the board is, from one image taken where the user left the arm
  (the camera ~0.4 m above the board, looking at it), with camera_info and the URDF's camera.
- :class:`CaptureSession`: for each view pose (robot.view_poses) move, let the arm settle, take
  the next image (stamped after the settling) and tf's ``base -> left_hand`` at its stamp; a
  view whose image or tf does not come is skipped with a warning. Moves and captures are
  injected callables (:class:`LiveCapture` and ``Limb.move_to_positions`` on the robot; tests pass
  fakes), so the logic runs without a master.
- :func:`write_outputs`: the camera calibration file (K of the whole sensor: a windowed image's K
  is shifted back by its roi), the camera-to-hand file, the PNG; :func:`run_live` ties it together
  and returns the exit code (0, :data:`EXIT_REFUSED` when the data are too poor).

Frames: ``base``, ``left_hand``, the optical frame ``left_hand_camera``; metres, radians, pixels.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import cv2
import numpy as np

from dualgrasp.errors import WaitTimeout
from dualgrasp.perception.camera import CameraModel
from dualgrasp.perception.hand_eye import (BoardGeometry, CalibrationRefused, CameraMount, HandCameraCalibration,
                                           HandEyeSettings, Refusal, calibrate_hand_camera_images, detect_board,
                                           plot_reprojection_errors, write_camera_calibration, write_camera_to_hand)
from dualgrasp.robot.joint_chain import ChainLinks, ChainSample, sample_from_base_poses
from dualgrasp.robot.kinematics import RobotModel
from dualgrasp.robot.spec import HAND_CAMERA, hand_frame
from dualgrasp.robot.view_poses import ViewPose
from dualgrasp.transforms import invert_transform, make_transform

__all__ = ["EXIT_REFUSED", "Capture", "CaptureSession", "locate_board", "sensor_camera", "write_outputs",
           "nominal_camera_in_hand", "LiveCapture", "usable_image", "calibrate_captures", "run_live"]

#: Exit code when the calibration is refused (poor data): nothing is written.
EXIT_REFUSED = 2
_HAND = "hand"
_CAMERA = "hand_camera"


@dataclass(frozen=True)
class Capture:
    """One recorded view: the raw ``image`` (uint8), tf's ``T_base_hand`` at its ``stamp`` [s],
    the ``camera`` model of the delivered image (from camera_info) and its ``roi``
    (x_offset, y_offset, width, height) on the sensor (zeros: the whole sensor); ``frames``:
    tf's ``T_base_frame`` at the stamp of further frames the capture was asked for; ``chain``: the
    left arm's chain split at its joints at the stamp (tf's link poses; for the joint-zero
    estimate), or None."""

    image: np.ndarray
    T_base_hand: np.ndarray
    stamp: float
    camera: CameraModel
    roi: tuple = (0, 0, 0, 0)
    frames: Dict[str, np.ndarray] = field(default_factory=dict)
    chain: Optional[ChainSample] = None


def nominal_camera_in_hand(model: RobotModel, side: str = "left") -> np.ndarray:
    """``T_hand_camera`` (4, 4) of the URDF (fixed joints: any angles give the same)."""
    q = np.zeros(7)
    return invert_transform(model.fk(side, q, tip=_HAND)) @ model.fk(side, q, tip=_CAMERA)


def locate_board(capture: Capture, board: BoardGeometry, detector, T_hand_camera: np.ndarray) -> np.ndarray:
    """``T_base_board`` (4, 4) from one capture: the board's pose in the camera (PnP with
    camera_info) through tf's hand pose and the URDF's camera. Good to a centimetre: enough to
    aim the views.

    Raises:
        ValueError: fewer than 4 board tags in the image.
    """
    view = detect_board(capture.image, board, detector)
    if view.n_tags < 4:
        raise ValueError(f"the board is not in the image ({view.n_tags} of its tags found): put the hand camera "
                         "about 0.4 m above the board, looking at it")
    ok, rvec, tvec = cv2.solvePnP(view.object_points, view.image_points, capture.camera.K, capture.camera.D)
    if not ok:
        raise ValueError("solvePnP failed on the board")
    T_cam_board = make_transform(cv2.Rodrigues(rvec)[0], tvec.reshape(3))
    return capture.T_base_hand @ T_hand_camera @ T_cam_board


class CaptureSession:
    """Moves through the views and records one :class:`Capture` per reached view.

    Args:
        move_to: ``move_to(q)`` moves the left arm to joint angles q (7,) and returns when reached.
        capture: ``capture(after_s)`` the next image stamped after ``after_s`` with tf's hand pose
            (a :class:`Capture`), or raises WaitTimeout / ValueError.
        settle_s: wait after each move before the image may be taken [s] (the arm's lag).
        clock: the time the stamps are in [s]; sleep: ``sleep(s)``; log: ``log(fmt, *args)``.
    """

    def __init__(self, move_to: Callable, capture: Callable, settle_s: float, clock: Callable[[], float] = time.time,
                 sleep: Callable[[float], None] = time.sleep, log: Callable[..., None] = print):
        self.move_to, self.capture, self.settle_s = move_to, capture, float(settle_s)
        self.clock, self.sleep, self.log = clock, sleep, log

    def record(self, views: Sequence, describe: Optional[Callable[[object], str]] = None) -> List[Capture]:
        """One capture per view (``views``: poses with joint angles ``q``) reached and seen;
        ``describe(view)`` words the log line (default: a ViewPose's tilt and roll)."""
        describe = describe or _describe_view
        out = []
        for i, v in enumerate(views):
            self.move_to(v.q)
            self.sleep(self.settle_s)
            try:
                out.append(self.capture(self.clock()))
            except (WaitTimeout, ValueError) as exc:
                self.log("view %d skipped: %s", i, exc)
                continue
            self.log("view %d of %d: %s", i + 1, len(views), describe(v))
        return out


def _describe_view(v: ViewPose) -> str:
    return f"tilt {v.tilt_deg[0]:.0f} {v.tilt_deg[1]:.0f} deg, roll {v.roll_deg:.0f} deg"


def sensor_camera(camera: CameraModel, roi: tuple, sensor_size: tuple) -> CameraModel:
    """The whole sensor's model of a calibration made on a window ``roi`` (x, y, w, h; zeros =
    the whole sensor) of a ``sensor_size`` (w, h) sensor: the principal point shifted back by the
    window's offsets (Baxter's windows are crops, binning 1)."""
    x, y, w, h = (int(v) for v in roi)
    if (x, y, w, h) == (0, 0, 0, 0):
        return camera
    K = camera.K.copy()
    K[0, 2] += x
    K[1, 2] += y
    return CameraModel(K=K, D=camera.D, width=int(sensor_size[0]), height=int(sensor_size[1]))


def write_outputs(out_dir, result: HandCameraCalibration, roi: tuple, sensor_size: tuple,
                  nominal_T_hand_camera: np.ndarray, extra: Optional[Dict] = None) -> Dict[str, Path]:
    """Write ``camera_calibration.yaml`` (whole sensor), ``camera_to_hand.yaml`` and
    ``reprojection_errors.png`` into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    summary = dict(result.summary(), board=result.board.to_dict(), calibrated_window=list(roi),
                   created=time.strftime("%Y-%m-%dT%H:%M:%S%z"), **(extra or {}))
    init = result.initial_camera
    summary["initial_camera_info"] = {"K": init.K.ravel().tolist(), "D": init.D.tolist()}
    mount = CameraMount(hand_frame("left"), HAND_CAMERA, result.T_hand_camera, joint_offsets=result.joint_offsets)
    paths = {"camera_calibration": write_camera_calibration(out / "camera_calibration.yaml",
                                                            sensor_camera(result.camera, roi, sensor_size),
                                                            provenance=summary, camera_mount=mount),
             "camera_to_hand": write_camera_to_hand(out / "camera_to_hand.yaml", result.T_hand_camera,
                                                    nominal=nominal_T_hand_camera, provenance=summary),
             "plot": plot_reprojection_errors(out / "reprojection_errors.png", result)}
    return paths


class LiveCapture:
    """The robot's side of a :class:`CaptureSession`: the latest synchronised image + camera_info
    and tf2's ``base -> left_hand`` at the image stamp (ROS; built by :func:`run_live`).

    Its clock, sleep and waits are the robot's (:mod:`dualgrasp.robot.sim_time`): the wall clock on
    the robot, simulated time in the simulated workcell, where the arm settles and the camera
    delivers frames in simulated seconds however slowly the machine runs them (a wall backstop
    remains)."""

    def __init__(self, image_topic: str, info_topic: str, base_frame: str, hand_frame: str, timeout_s: float = 5.0,
                 extra_frames: Sequence[str] = (), chain: Optional[ChainLinks] = None):
        import message_filters
        import rospy
        import tf2_ros
        from sensor_msgs.msg import CameraInfo, Image

        self._rospy, self._tf2 = rospy, tf2_ros
        self.base_frame, self.hand_frame, self.timeout_s = base_frame, hand_frame, float(timeout_s)
        self.extra_frames = tuple(extra_frames)
        self.chain = chain
        self.buffer = tf2_ros.Buffer(cache_time=rospy.Duration(30.0))
        self._listener = tf2_ros.TransformListener(self.buffer)
        self._lock = threading.Lock()
        self._latest = None
        subs = [message_filters.Subscriber(image_topic, Image, queue_size=2, buff_size=2 ** 24),
                message_filters.Subscriber(info_topic, CameraInfo, queue_size=2)]
        self._sync = message_filters.ApproximateTimeSynchronizer(subs, 5, 0.05)
        self._sync.registerCallback(self._on_pair)
        self._subs = subs

    def _on_pair(self, image, info):
        with self._lock:
            self._latest = (image, info)

    def clock(self) -> float:
        """ROS time now [s] (the image stamps' clock)."""
        return self._rospy.Time.now().to_sec()

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of the robot's clock (the settling after a move)."""
        from dualgrasp.robot.sim_time import sleep_s
        from dualgrasp.waiting import default_wall_limit

        sleep_s(seconds, wall_cap=default_wall_limit(seconds))

    def __call__(self, after_s: float) -> Capture:
        from dualgrasp.robot.messages import matrix_from_transform
        from dualgrasp.robot.sim_time import clock_s, sleep_s
        from dualgrasp.ros import conversions as ros_conv
        from dualgrasp.waiting import wait_for

        chain_frames = () if self.chain is None else self.chain.frames
        frames = tuple(dict.fromkeys((self.hand_frame,) + self.extra_frames + chain_frames))

        def has_tf(stamp):
            return all(self.buffer.can_transform(self.base_frame, f, stamp) for f in frames)

        def fresh():
            with self._lock:
                latest = self._latest
            return usable_image(latest, after_s, has_tf)

        image_msg, info = wait_for(fresh, self.timeout_s, clock=clock_s, sleep=sleep_s, description=(
            f"a hand camera image stamped after the arm settled, with tf's {', '.join(frames)} at its stamp"))
        stamp = image_msg.header.stamp
        poses = {}
        for frame in frames:
            try:
                tf = self.buffer.lookup_transform(self.base_frame, frame, stamp, self._rospy.Duration(self.timeout_s))
            except (self._tf2.LookupException, self._tf2.ConnectivityException,
                    self._tf2.ExtrapolationException) as exc:
                raise ValueError(f"no tf {self.base_frame} -> {frame} at the image stamp: {exc}") from None
            poses[frame] = matrix_from_transform(tf.transform)
        roi = (info.roi.x_offset, info.roi.y_offset, info.roi.width, info.roi.height)
        chain = None if self.chain is None else sample_from_base_poses(self.chain, poses)
        T_base_hand = poses[self.hand_frame]
        extra = {f: poses[f] for f in self.extra_frames if f != self.hand_frame}
        return Capture(ros_conv.image_to_numpy(image_msg), T_base_hand, stamp.to_sec(),
                       ros_conv.camera_model_from_info(info), roi, extra, chain)


def usable_image(latest, after_s: float, has_tf: Callable[[object], bool]):
    """``latest`` (an (Image, CameraInfo) pair, or None) when its image is stamped after
    ``after_s`` [s] and ``has_tf(stamp)`` says tf holds the hand pose at that stamp, else None.

    Why the tf: a listener keeps what came after it started, so the first images after the tool
    starts may be older than its tf history and can never be placed (tf2: extrapolation into the
    past); the next image can. An image whose tf has not come yet is waited for the same way."""
    if latest is None or latest[0].header.stamp.to_sec() <= after_s:
        return None
    return latest if has_tf(latest[0].header.stamp) else None


def calibrate_captures(captures: Sequence[Capture], board: BoardGeometry, detector, settings: HandEyeSettings
                       ) -> HandCameraCalibration:
    """The calibration of recorded captures (their camera_info as the initial guess).

    Raises:
        CalibrationRefused: poor data; ValueError: the captures' windows differ.
    """
    if not captures:
        raise CalibrationRefused(Refusal.TOO_FEW_VIEWS, "no view was recorded")
    if len({c.roi for c in captures}) != 1 or len({c.image.shape for c in captures}) != 1:
        raise ValueError("the camera mode or window changed during the calibration")
    chains = [c.chain for c in captures]
    return calibrate_hand_camera_images([c.image for c in captures], [c.T_base_hand for c in captures], board,
                                        detector, captures[0].camera, settings,
                                        names=[f"view{i:02d}@{c.stamp:.3f}" for i, c in enumerate(captures)],
                                        chains=None if any(c is None for c in chains) else chains)


def run_live(model: RobotModel, board: BoardGeometry, detector, settings: HandEyeSettings, view_settings,
             move_to: Callable, capture: Callable, current_q: np.ndarray, out_dir, settle_s: float,
             sensor_size: tuple, clock: Callable[[], float] = time.time, log: Callable[..., None] = print,
             dry_run: bool = False, sleep: Callable[[float], None] = time.sleep) -> int:
    """The whole live calibration (see the module docstring); returns the exit code.

    Args:
        model: the robot's URDF model (IK for the views, the nominal camera).
        move_to, capture, clock, sleep: see :class:`CaptureSession` (on the robot the clock the
            image stamps are in and a sleep on it: :class:`LiveCapture`'s); current_q: the arm's
            angles now (the reference view's IK seed).
        dry_run: generate and log the views, do not move.
    """
    from dualgrasp.robot.view_poses import generate_view_poses

    X_nominal = nominal_camera_in_hand(model)
    first = capture(clock())
    T_base_board = locate_board(first, board, detector, X_nominal)
    target = T_base_board[:3, 3]
    log("board centre at (%.3f, %.3f, %.3f) m in base", *target)
    views = generate_view_poses(model, target, view_settings, current_q)
    for i, v in enumerate(views):
        log("view %d: camera at (%.3f, %.3f, %.3f), tilt %.0f %.0f deg, roll %.0f deg", i, *v.T_base_camera[:3, 3],
            v.tilt_deg[0], v.tilt_deg[1], v.roll_deg)
    if dry_run:
        return 0
    session = CaptureSession(move_to, capture, settle_s, clock=clock, sleep=sleep, log=log)
    try:
        captures = session.record(views)
        move_to(current_q)
        result = calibrate_captures(captures, board, detector, settings)
    except CalibrationRefused as exc:
        log("calibration refused (%s): %s; nothing written", exc.reason.value, exc)
        return EXIT_REFUSED
    paths = write_outputs(out_dir, result, captures[0].roi, sensor_size, X_nominal,
                          extra={"views_planned": len(views)})
    dt = np.linalg.norm(result.T_hand_camera[:3, 3] - X_nominal[:3, 3])
    log("calibrated: reprojection RMS %.3f px, hand-eye %s (board spread %.2f mm), camera %.2f mm from the URDF's; "
        "fx %.2f fy %.2f cx %.2f cy %.2f; wrote %s", result.intrinsics.rms_px, result.method,
        result.residual.point_rms_mm, 1e3 * dt, result.camera.fx, result.camera.fy, result.camera.cx,
        result.camera.cy, ", ".join(str(p) for p in paths.values()))
    return 0
