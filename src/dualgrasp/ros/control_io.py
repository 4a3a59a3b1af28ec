"""The ROS side of the control layer: ROS time, seconds-based limbs, M1/M2 messages.

- :class:`RosClock`: the :class:`dualgrasp.control.dual_arm.Clock` on ROS time (sim time aware).
- :class:`SecondsLimb`: a :class:`dualgrasp.robot.client.Limb` whose ``stream_trajectory`` takes
  and returns ROS times as float seconds, as the control layer expects.
- :class:`StreamPacer`, :func:`stream_pacer`: the coupled pacing of the two arms' streams while
  both grippers hold the object (:mod:`dualgrasp.robot.pacing`), on dualgrasp/stream_progress/<side>.
- :func:`trajectory_msg`, :func:`motion_request_msg` / :func:`motion_request_from_msg`,
  :func:`motion_reply_msg` / :func:`motion_reply_from_msg`: M1 and M2
  (``dualgrasp/ExecuteArmMotion``) to and from :class:`~dualgrasp.control.dual_arm.MotionRequest`
  / :class:`~dualgrasp.control.dual_arm.MotionReply`.
- :class:`AuxServiceCaller`: M1 -> M2 through the auxiliary's service.
- :class:`VerifierCaller`: the sequencer's verifier on the localizer's ``dualgrasp/verify_markers``.
- :class:`BothArmsReader`: both arms' measured angles from one /robot/joint_states message (the
  hold watch's input: the two gripper poses of one instant).
- :class:`HeartbeatPublisher`, :func:`subscribe_heartbeat`: the controllers' heartbeats
  (dualgrasp/Heartbeat) to and from :class:`~dualgrasp.control.safety.ControllerStatus` /
  :class:`~dualgrasp.control.safety.PeerWatch`.
- :class:`RobotStateWatch`: robot/state as a ``() -> Fault or None`` check.
- :data:`AUX_SERVICE`, :data:`ABORT_TOPIC`, :data:`HEARTBEAT_MAIN`, :data:`HEARTBEAT_AUX`: the
  names (relative, remappable) the two controllers talk on.
"""
from __future__ import annotations

import threading
import time
from typing import Callable, Optional, Tuple

import numpy as np
import rospy
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from dualgrasp.control import sync
from dualgrasp.control.dual_arm import MotionReply, MotionRequest
from dualgrasp.control.outcomes import Failure
from dualgrasp.control.safety import ControllerStatus, PeerWatch, WallClock, robot_state_fault
from dualgrasp.control.verification import MarkerReading, VerificationError
from dualgrasp.errors import Aborted, RobotFault
from dualgrasp.msg import Heartbeat, StreamProgress
from dualgrasp.robot.messages import pose_msg
from dualgrasp.robot.pacing import CoupledPace
from dualgrasp.robot.sim_time import Periodic, clock_s, lockstep, uses_sim_time
from dualgrasp.robot.spec import JOINT_STATES_TOPIC, arm_joint_names, other_side
from dualgrasp.srv import ExecuteArmMotion, ExecuteArmMotionRequest, ExecuteArmMotionResponse, VerifyMarkers
from dualgrasp.transforms import transform_from_pose
from dualgrasp.waiting import default_wall_limit

__all__ = ["AUX_SERVICE", "ABORT_TOPIC", "HEARTBEAT_MAIN", "HEARTBEAT_AUX", "RosClock", "heartbeat_clock",
           "SecondsLimb", "StreamPacer", "stream_pacer", "PROGRESS_TOPIC",
           "trajectory_msg", "motion_request_msg", "motion_request_from_msg", "motion_reply_msg",
           "motion_reply_from_msg", "AuxServiceCaller", "BothArmsReader", "HeartbeatPublisher",
           "heartbeat_msg", "status_from_heartbeat", "first_heartbeat", "subscribe_heartbeat", "RobotStateWatch",
           "VERIFY_SERVICE",
           "VerifierCaller", "readings_from_response"]

AUX_SERVICE = "dualgrasp/aux/execute"
ABORT_TOPIC = "dualgrasp/aux/abort"
JOIN_SLICE_S = 0.02  # RosClock.join re-checks ROS time this often [wall s]
HEARTBEAT_MAIN = "dualgrasp/heartbeat/main"
HEARTBEAT_AUX = "dualgrasp/heartbeat/aux"
VERIFY_SERVICE = "dualgrasp/verify_markers"
PACE_REPORT_S = 0.015  # a paced stream held back more than this is logged [s]
PROGRESS_TOPIC = "dualgrasp/stream_progress/"  # + side: dualgrasp/StreamProgress of that arm's paced stream
_MODE_CODES = {sync.SYNC_DELAY: ExecuteArmMotionRequest.SYNC_DELAY, sync.SYNC_STAMP: ExecuteArmMotionRequest.SYNC_STAMP}
_MODE_NAMES = {v: k for k, v in _MODE_CODES.items()}


class RosClock:
    """ROS time in seconds (the simulated clock when /use_sim_time is set)."""

    @staticmethod
    def now() -> float:
        return rospy.get_time()

    @staticmethod
    def sleep_until(t: float) -> None:
        remaining = float(t) - rospy.get_time()
        if remaining > 0:
            rospy.sleep(remaining)

    @staticmethod
    def join(thread, timeout: float) -> None:
        """Wait for ``thread`` at most ``timeout`` s of ROS time; on simulated time also at most
        :func:`~dualgrasp.waiting.default_wall_limit` wall seconds (a stopped clock must not hang
        the controller)."""
        if not uses_sim_time():
            thread.join(timeout=timeout)
            return
        deadline = rospy.get_time() + float(timeout)
        wall_deadline = time.monotonic() + default_wall_limit(timeout)
        while (thread.is_alive() and rospy.get_time() < deadline and time.monotonic() < wall_deadline
               and not rospy.is_shutdown()):
            thread.join(timeout=JOIN_SLICE_S)


def _seconds(stamp) -> Optional[float]:
    return None if stamp is None else stamp.to_sec()


def heartbeat_clock():
    """The clock a PeerWatch times the other controller's heartbeats on: ROS time in the simulated
    workcell's lockstep (the heartbeats are sent on that clock, which may run at a fraction of wall
    speed, and it never jumps), else the monotonic wall clock (the robot; a simulation whose clock
    jumps neither silences a peer nor blinds the watch)."""
    return RosClock() if lockstep().enabled else WallClock()


class StreamPacer:
    """This arm's side of the coupled pacing (:mod:`dualgrasp.robot.pacing`): a
    :class:`~dualgrasp.robot.pacing.CoupledPace` per holding phase, its progress published on
    ``dualgrasp/stream_progress/<side>`` and the partner's read from ``.../<partner side>``.
    Reports that arrive before this arm's phase began are kept (the last few sequences), so a
    partner that started first is not taken for one at 0."""

    KEEP = 4  # sequences whose partner reports are remembered

    def __init__(self, side: str, partner_side: str, lead: float, max_step: float):
        self.side = side
        self.lead = float(lead)
        self.max_step = float(max_step)
        self._lock = threading.Lock()
        self._reports: dict = {}
        self._current = None
        self._pub = rospy.Publisher(PROGRESS_TOPIC + side, StreamProgress, queue_size=10, tcp_nodelay=True)
        self._sub = rospy.Subscriber(PROGRESS_TOPIC + partner_side, StreamProgress, self._on_report, queue_size=10,
                                     tcp_nodelay=True)

    def _on_report(self, msg) -> None:
        seq, progress = int(msg.sequence), float(msg.progress)
        with self._lock:
            self._reports[seq] = max(progress, self._reports.get(seq, progress))
            for old in sorted(self._reports)[:-self.KEEP]:
                del self._reports[old]
            pace = self._current
        if pace is not None:
            pace.partner(seq, progress)

    def _publish(self, sequence: int, progress: float) -> None:
        msg = StreamProgress(sequence=int(sequence), progress=float(progress))
        msg.header.stamp = rospy.Time.now()
        try:
            self._pub.publish(msg)
        except rospy.ROSException:  # shutting down: the stream stops on its own
            pass

    def phase(self, sequence: int) -> CoupledPace:
        """The pace of this arm's stream in phase ``sequence``."""
        pace = CoupledPace(sequence, self.lead, self.max_step, self._publish)
        with self._lock:
            self._current = pace
            known = self._reports.get(int(sequence))
        if known is not None:
            pace.partner(sequence, known)
        return pace


def stream_pacer(side: str, settings) -> Optional[StreamPacer]:
    """The :class:`StreamPacer` of ``side`` from ControllerSettings (``pace_lead``,
    ``pace_max_step``), or None when pacing is off (``pace_lead`` 0) or on simulated time."""
    if settings.pace_lead <= 0 or uses_sim_time():
        return None
    return StreamPacer(side, other_side(side), settings.pace_lead, max(settings.pace_max_step, 1e-3))


class SecondsLimb:
    """A Limb whose trajectory start and command times are float seconds of ROS time; every
    other attribute is the wrapped limb's. ``max_gap`` [s] goes to every stream (a loop that
    stalled longer stops instead of jumping ahead; None: never); ``pacer`` (a
    :class:`StreamPacer`, None: none) paces the streams that ask for it."""

    def __init__(self, limb, max_gap: Optional[float] = None, pacer: Optional[StreamPacer] = None):
        self._limb = limb
        self._max_gap = max_gap
        self._pacer = pacer

    def __getattr__(self, name):
        return getattr(self._limb, name)

    def stream_trajectory(self, times, positions, start: float, pace: Optional[int] = None):
        """``Limb.stream_trajectory`` from ``start`` [s]; returns (first, last command) [s].
        ``pace``: the M1 sequence of a holding phase, whose stream is paced by the other arm's
        (with a pacer; None: the clock).

        Raises:
            Aborted: with ``start`` / ``end`` in seconds (or None).
            RobotFault: ROS refused to publish (shutdown, closed publisher).
        """
        kwargs = {} if self._max_gap is None else {"max_gap": self._max_gap}
        paced = None
        if pace is not None and self._pacer is not None:
            paced = kwargs["pace"] = self._pacer.phase(pace)
        try:
            first, last = self._limb.stream_trajectory(times, positions, rospy.Time.from_sec(float(start)), **kwargs)
        except Aborted as exc:
            raise type(exc)(str(exc), start=_seconds(exc.start), end=_seconds(exc.end)) from None
        except rospy.ROSException as exc:
            raise RobotFault(str(exc)) from None
        finally:
            if paced is not None and paced.held_back > PACE_REPORT_S:
                rospy.loginfo("%s arm stream paced by the other arm's: up to %.0f ms behind the clock (sequence %d)",
                              self._limb.side, 1000 * paced.held_back, paced.sequence)
        return first.to_sec(), last.to_sec()


def trajectory_msg(joint_names, times, positions) -> JointTrajectory:
    """trajectory_msgs/JointTrajectory from (N,) times [s] and (N, 7) positions [rad]."""
    msg = JointTrajectory(joint_names=list(joint_names))
    for t, q in zip(np.asarray(times, dtype=float), np.asarray(positions, dtype=float)):
        msg.points.append(JointTrajectoryPoint(positions=q.tolist(), time_from_start=rospy.Duration.from_sec(float(t))))
    return msg


def _pose_from_matrix(T):
    T = np.asarray(T, dtype=float)
    return pose_msg(T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat())


def _matrix_from_pose(pose) -> np.ndarray:
    p, o = pose.position, pose.orientation
    return transform_from_pose([p.x, p.y, p.z], [o.x, o.y, o.z, o.w])


def motion_request_msg(req: MotionRequest) -> ExecuteArmMotionRequest:
    """M1 as the service request."""
    msg = ExecuteArmMotionRequest(sequence=int(req.sequence), phase=req.phase, sync_mode=_MODE_CODES[req.sync_mode],
                                  delay=float(req.delay), gripper_command=req.gripper_command,
                                  holding=bool(req.holding and req.hold_reference is not None))
    msg.start_time = rospy.Time.from_sec(float(req.start_time))
    msg.trajectory = trajectory_msg(req.joint_names, req.times, req.positions)
    msg.hold_reference = _pose_from_matrix(req.hold_reference if msg.holding else np.eye(4))
    return msg


def motion_request_from_msg(msg) -> MotionRequest:
    """M1 from the service request; an unknown sync_mode code stays a number (the auxiliary refuses it)."""
    points = msg.trajectory.points
    return MotionRequest(
        sequence=msg.sequence, phase=msg.phase, sync_mode=_MODE_NAMES.get(msg.sync_mode, msg.sync_mode),
        joint_names=list(msg.trajectory.joint_names), times=[p.time_from_start.to_sec() for p in points],
        positions=[list(p.positions) for p in points] if points else np.zeros((0, 7)),
        gripper_command=msg.gripper_command, start_time=msg.start_time.to_sec(), delay=msg.delay,
        holding=bool(msg.holding), hold_reference=_matrix_from_pose(msg.hold_reference) if msg.holding else None)


def _stamp(seconds: Optional[float]) -> rospy.Time:
    return rospy.Time(0) if seconds is None else rospy.Time.from_sec(float(seconds))


def motion_reply_msg(reply: MotionReply) -> ExecuteArmMotionResponse:
    """M2 as the service response (stamps not reached are time 0)."""
    return ExecuteArmMotionResponse(success=bool(reply.success), message=reply.message, failure=int(reply.failure),
                                    start_stamp=_stamp(reply.start_stamp), end_stamp=_stamp(reply.end_stamp),
                                    final_joint_error=float(reply.final_joint_error))


def motion_reply_from_msg(msg) -> MotionReply:
    """M2 from the service response; a failure code this side does not know is AUX_FAILED."""
    try:
        failure = Failure(msg.failure)
    except ValueError:
        failure = Failure.AUX_FAILED
    stamp = lambda t: None if t.is_zero() else t.to_sec()  # noqa: E731
    return MotionReply(bool(msg.success), msg.message, failure, stamp(msg.start_stamp), stamp(msg.end_stamp),
                       float(msg.final_joint_error))


class AuxServiceCaller:
    """callable(MotionRequest) -> MotionReply on the auxiliary's ExecuteArmMotion service.

    Raises (when called): rospy.ServiceException / ROSException on transport failures.
    """

    def __init__(self, name: str = AUX_SERVICE):
        self.proxy = rospy.ServiceProxy(name, ExecuteArmMotion)

    @property
    def resolved_name(self) -> str:
        return self.proxy.resolved_name

    def available(self, timeout: float = 2.0) -> bool:
        """Whether the service is up within ``timeout`` [s]."""
        try:
            self.proxy.wait_for_service(timeout=timeout)
            return True
        except rospy.ROSException:
            return False

    def __call__(self, req: MotionRequest) -> MotionReply:
        return motion_reply_from_msg(self.proxy(motion_request_msg(req)))


def readings_from_response(resp) -> dict:
    """{id: MarkerReading} of a dualgrasp/VerifyMarkersResponse (read by attribute).

    Raises:
        VerificationError: the localizer did not locate every marker (its message).
    """
    if not resp.success:
        raise VerificationError(f"the localizer did not locate the markers: {resp.message}")
    return {int(i): MarkerReading(int(i), [p.x, p.y, p.z], float(s), int(n))
            for i, p, s, n in zip(resp.marker_ids, resp.positions, resp.spreads, resp.frames)}


class VerifierCaller:
    """The sequencer's verifier: callable((ids), frames, timeout [s]) -> {id: MarkerReading} on the
    localizer's VerifyMarkers service.

    Raises (when called): VerificationError when the service is missing or fails, or did not
    locate every marker.
    """

    def __init__(self, name: str = VERIFY_SERVICE, wait_s: float = 1.0):
        self.proxy = rospy.ServiceProxy(name, VerifyMarkers)
        self.wait_s = wait_s

    def __call__(self, ids, frames: int, timeout: float) -> dict:
        try:
            self.proxy.wait_for_service(timeout=self.wait_s)
            resp = self.proxy(marker_ids=[int(i) for i in ids], frames=int(frames), timeout=float(timeout))
        except (rospy.ROSException, rospy.ServiceException) as exc:
            raise VerificationError(f"{self.proxy.resolved_name} failed: {exc}") from exc
        return readings_from_response(resp)


class BothArmsReader:
    """Both arms' latest measured angles from ONE robot/joint_states message (messages without
    all 14 arm joints, e.g. the real robot's gripper-only ones, are skipped). ``new_sample`` is
    set on every such message (the watchdogs' wake-up: each sample is checked as it arrives).

    Raises (when read): RobotFault before the first message, or when the last one is older than
    ``max_age`` [s] (None: any age): a watch never judges the grips on old angles.
    """

    def __init__(self, topic: str = JOINT_STATES_TOPIC, max_age: Optional[float] = None):
        self.max_age = max_age
        self._names = arm_joint_names("left") + arm_joint_names("right")
        self._lock = threading.Lock()
        self._q: Optional[np.ndarray] = None
        self._received = -np.inf
        self.new_sample = threading.Event()
        self._sub = rospy.Subscriber(topic, JointState, self._on_joint_state, queue_size=1, tcp_nodelay=True)

    def _on_joint_state(self, msg) -> None:
        index = {n: i for i, n in enumerate(msg.name)}
        if not all(n in index for n in self._names):
            return
        q = np.array([msg.position[index[n]] for n in self._names])
        with self._lock:
            self._q, self._received = q, clock_s()
        self.new_sample.set()

    def __call__(self) -> Tuple[np.ndarray, np.ndarray]:
        """(q_left (7,), q_right (7,)) [rad], SDK order, of the same message."""
        with self._lock:
            q, age = self._q, clock_s() - self._received
        if q is None:
            raise RobotFault("no joint state with both arms received yet")
        if self.max_age is not None and age > self.max_age:
            raise RobotFault(f"the last joint state with both arms is {age:.2f} s old (limit {self.max_age:.2f} s)")
        return q[:7].copy(), q[7:].copy()

    def age(self) -> float:
        """Seconds since the last message with both arms, on
        :func:`~dualgrasp.robot.sim_time.clock_s` (wall on the robot, simulated in the lockstep
        workcell, where a clock held by a slow participant must not age the joint states)."""
        with self._lock:
            return clock_s() - self._received


def heartbeat_msg(node: str, count: int, status: ControllerStatus, stamp: Optional[rospy.Time] = None) -> Heartbeat:
    """dualgrasp/Heartbeat of ``status`` (stamp: now by default)."""
    msg = Heartbeat(node=node, count=int(count), phase=status.phase, motion_sequence=int(status.motion_sequence),
                    holding=bool(status.holding), task=status.task, peer_lost=status.peer_lost)
    msg.header.stamp = rospy.Time.now() if stamp is None else stamp
    return msg


def status_from_heartbeat(msg) -> ControllerStatus:
    return ControllerStatus(msg.phase, int(msg.motion_sequence), bool(msg.holding), msg.task, msg.peer_lost)


def first_heartbeat(peer: PeerWatch, timeout: float) -> Optional[ControllerStatus]:
    """The status of ``peer``'s first heartbeat, waiting up to ``timeout`` wall seconds (None:
    none came)."""
    deadline = time.monotonic() + float(timeout)
    while peer.status is None and time.monotonic() < deadline and not rospy.is_shutdown():
        time.sleep(0.02)
    return peer.status


class HeartbeatPublisher:
    """Publishes ``status()`` as dualgrasp/Heartbeat on ``topic`` at ``rate`` Hz from a timer
    (so a stopped or hung process falls silent).

    In the simulated workcell's lockstep each beat is a tick of an actor and a counted stream
    (:mod:`dualgrasp.sim.lockstep`): simulated time does not run past a beat that a starved process
    has not sent, or that its peer has not received. Without that, a controller starved for 0.9
    wall seconds at load 18 was taken for dead by its peer (0.26 s of simulated time without a
    beat): an outcome that depended on the machine's speed."""

    def __init__(self, topic: str, node: str, status: Callable[[], ControllerStatus], rate: float):
        self.node = node
        self.status = status
        self.count = 0
        self._lockstep = lockstep()
        self.pub = rospy.Publisher(topic, Heartbeat, queue_size=1, tcp_nodelay=True)
        if self._lockstep.enabled:
            self.timer = Periodic("heartbeat", 1.0 / rate, self._beat)
        else:
            self.timer = rospy.Timer(rospy.Duration(1.0 / rate), self._beat, reset=True)

    def _beat(self, _event) -> None:
        self.count += 1
        try:
            self.pub.publish(heartbeat_msg(self.node, self.count, self.status()))
            self._lockstep.produced(self.pub.resolved_name, self.pub, defer=True)  # no-op off lockstep
        except rospy.ROSException:  # shutting down
            pass


def subscribe_heartbeat(topic: str, peer: PeerWatch) -> rospy.Subscriber:
    """Every heartbeat on ``topic`` is a beat of ``peer`` (receipt time on its clock); in lockstep a
    counted stream, so every beat is received before the tick after it (queue of 10: none dropped)."""
    client = lockstep()
    counted = client.consumer(topic)
    return rospy.Subscriber(topic, Heartbeat, counted(lambda m: peer.beat(status_from_heartbeat(m))),
                            queue_size=10 if client.enabled else 1, tcp_nodelay=True)


class RobotStateWatch:
    """robot/state as a check: ``()`` -> ESTOP / DISABLED Fault or None (reads a
    :class:`dualgrasp.robot.client.RobotEnable`; it never sends anything)."""

    def __init__(self, enable):
        self.enable = enable

    def __call__(self):
        return robot_state_fault(self.enable.state())
