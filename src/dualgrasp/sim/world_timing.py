"""When the world node acts, and what its camera sends (pure: no rospy).

:class:`WorldSchedule`: the world node's (ros.sim_world) clock of work on ROS time: grasp physics
every ``physics_period`` on the absolute grid, camera captures every ``camera_period`` counted
from the last world reset (so the frames of a trial are the same whenever the trial starts), and
each captured frame's publication ``latency`` later (the hand camera's sampled latency: the frame
shows the world at its capture, and arrives that much later). With a ``delay`` the node acts on
the world as it was that long before the wake (the lockstep world reads the previous tick's
truth): a capture at wake t shows the world at t - delay and is published latency after that,
but not before t. In the lockstep clock the node is an
actor that wakes at :meth:`WorldSchedule.next_wake`; on the wall clock it sleeps until then and
does whatever fell due (late physics steps collapse into one, as a rospy.Timer's would).

:class:`RenderRequest`: everything a frame's render needs, taken at its capture (the true camera
pose on the true hand, the objects' poses, the frame index); :func:`render_frame` calls the
renderer with it. A new render() argument (auto-exposure, motion blur) is one more field here and
one more keyword in :func:`render_frame`. :func:`gripper_marker_frames` and
:func:`gripper_render_poses`: where a scene's gripper markers are at a capture (render's
``gripper_poses``, from the true gripper frames).

:func:`camera_clock`: the robot clock that stamps the camera's images: the robot's clock offset and
drift (the robot_errors document of the mock), its own jitter stream. Times in seconds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from dualgrasp.sim.errors import RobotClock, rng_stream
from dualgrasp.sim.lockstep import EPSILON_NS, to_ns, to_s
from dualgrasp.sim.mock_robot import twist_from_poses
from dualgrasp.validation import check_non_negative, check_positive

__all__ = ["WorldSchedule", "Due", "RenderRequest", "render_frame", "camera_clock", "camera_twist",
           "gripper_marker_frames", "gripper_render_poses", "CAMERA_JITTER_STREAM", "TWIST_INTERVAL_S"]

#: the true camera's velocity at a capture is the difference of its poses this far apart [s] (one
#: physics step of the mock: its truth comes at 100 Hz)
TWIST_INTERVAL_S = 0.01

#: the random stream of the camera stamps' jitter (dualgrasp.sim.errors.rng_stream)
CAMERA_JITTER_STREAM = "camera_clock_jitter"


@dataclass(frozen=True)
class Due:
    """What is due at one wake: a physics step, a capture (its time [s]), the frames to publish."""

    physics: bool
    capture: Optional[float]
    publish: Tuple[Any, ...] = ()


class WorldSchedule:
    """See the module docstring. ``start``: ROS time of the first wake [s]; captures start there."""

    def __init__(self, physics_period: float, camera_period: float, latency: float, start: float,
                 delay: float = 0.0):
        self.physics_ns = to_ns(check_positive(physics_period, "physics_period"))
        self.camera_ns = to_ns(check_positive(camera_period, "camera_period"))
        self.latency_ns = to_ns(check_non_negative(latency, "latency"))
        self.delay_ns = to_ns(check_non_negative(delay, "delay"))
        start_ns = to_ns(start)
        self._next_physics = self._grid_at_or_after(start_ns, self.physics_ns)
        self._next_capture = start_ns
        self._pending: List[Tuple[int, Any]] = []   # (publication time [ns], frame), in time order

    @staticmethod
    def _grid_at_or_after(t_ns: int, period_ns: int) -> int:
        return int(math.ceil((t_ns - EPSILON_NS) / period_ns)) * period_ns

    @property
    def latency(self) -> float:
        return to_s(self.latency_ns)

    @property
    def delay(self) -> float:
        return to_s(self.delay_ns)

    def _publication_ns(self, capture_ns: int) -> int:
        return max(capture_ns, capture_ns - self.delay_ns + self.latency_ns)

    def publication_time(self, capture: float) -> float:
        """When the frame of the capture at wake ``capture`` [s] is published [s] (at the wake
        itself when latency <= delay)."""
        return to_s(self._publication_ns(to_ns(capture)))

    def reset(self, t: float) -> None:
        """A world reset at ``t`` [s]: the next capture is at ``t`` (then every period); frames
        captured before it are still published (they are on their way)."""
        self._next_capture = to_ns(t)

    def next_wake(self) -> float:
        """The next time anything is due [s]."""
        times = [self._next_physics, self._next_capture] + [p for p, _ in self._pending[:1]]
        return to_s(min(times))

    def next_publication(self) -> float:
        """When the next frame is published [s]: the earliest pending one, else the next capture's
        (what the world announces to the lockstep clock: its detector may work until then)."""
        times = [p for p, _ in self._pending[:1]] + [self._publication_ns(self._next_capture)]
        return to_s(min(times))

    def due(self, t: float) -> Due:
        """What is due at ``t`` [s] (everything at or before it), advancing the schedule past ``t``."""
        t_ns = to_ns(t) + EPSILON_NS
        physics = self._next_physics <= t_ns
        while self._next_physics <= t_ns:
            self._next_physics += self.physics_ns
        capture = None
        if self._next_capture <= t_ns:
            capture = to_s(self._next_capture) if t_ns - self._next_capture < self.camera_ns else t
            while self._next_capture <= t_ns:
                self._next_capture += self.camera_ns
        ready = tuple(frame for when, frame in self._pending if when <= t_ns)
        self._pending = [(when, frame) for when, frame in self._pending if when > t_ns]
        return Due(physics, capture, ready)

    def publish_later(self, capture: float, frame) -> float:
        """Schedule ``frame`` of the capture at wake ``capture`` [s] (see ``delay``); returns its
        publication time [s]."""
        when = self._publication_ns(to_ns(capture))
        self._pending.append((when, frame))
        self._pending.sort(key=lambda p: p[0])
        return to_s(when)

    @property
    def pending(self) -> int:
        return len(self._pending)


@dataclass(frozen=True)
class RenderRequest:
    """One frame of the true camera, as captured: ``T_base_camera`` (4, 4) the true optical frame
    (true kinematics, the hand moved by a held object's compliance), ``object_poses`` {name:
    T_base_object}, ``frame_index`` (the noise), ``capture_time`` [s] and the image ``stamp`` [s]
    (robot clock)."""

    T_base_camera: np.ndarray
    object_poses: Mapping[str, np.ndarray]
    frame_index: int
    capture_time: float
    stamp: float
    extra: Dict[str, Any] = field(default_factory=dict)  # further render() keywords


def camera_twist(T_prev: np.ndarray, T_now: np.ndarray, dt: float) -> np.ndarray:
    """The camera's velocity (vx, vy, vz, wx, wy, wz) [m/s, rad/s] in its own optical frame at
    ``T_now`` from two of its poses in base ``dt`` [s] apart (what render(camera_twist=...)
    takes): the base-frame finite difference rotated into the camera's axes."""
    v, w = twist_from_poses(T_prev, T_now, dt)
    R = np.asarray(T_now, float)[:3, :3]
    return np.concatenate([R.T @ v, R.T @ w])


def render_frame(renderer, request: RenderRequest) -> np.ndarray:
    """``renderer.render`` (dualgrasp.sim.render.SceneRenderer) of one request."""
    return renderer.render(request.T_base_camera, frame_index=request.frame_index,
                           object_poses=request.object_poses, **request.extra)


def gripper_marker_frames(scene, gripper_frames: Mapping[str, str]) -> Dict[str, str]:
    """{side: its gripper's truth frame (``gripper_frames[side]``)} of every side that carries one
    of the scene's (dualgrasp.sim.scene.Scene) gripper markers, in side order; {} for none."""
    sides = {g.side for g in scene.gripper_markers}
    return {side: gripper_frames[side] for side in sorted(sides)}


def gripper_render_poses(frames: Mapping[str, str], true_poses: Mapping[str, np.ndarray],
                         corrections: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """render's ``gripper_poses``: {side: ``C_side @ T_base_frame``} for each {side: frame} of
    ``frames``, ``true_poses`` {frame: true T_base_frame (4, 4)} (the truth channel) and
    ``corrections`` {side: C (4, 4)} (dualgrasp.sim.world.World.gripper_correction: a held
    object's compliance moves the gripper, as it moves the camera)."""
    return {side: np.asarray(corrections[side], float) @ np.asarray(true_poses[frame], float)
            for side, frame in frames.items()}


def camera_clock(errors_doc: Optional[Mapping], seed: int) -> RobotClock:
    """The clock stamping the camera's images: the robot clock of the mock's robot_errors
    document (``clock``: offset_s, drift_ppm, jitter_sd_s, t0_s), jitter from stream
    :data:`CAMERA_JITTER_STREAM` of ``seed``; None or no ``clock`` section: the ideal clock."""
    c = (errors_doc or {}).get("clock")
    if not c:
        return RobotClock(0.0, 0.0, 0.0, 0.0)
    return RobotClock(c["offset_s"], c["drift_ppm"], c["jitter_sd_s"], c["t0_s"],
                      rng_stream(seed, CAMERA_JITTER_STREAM))
