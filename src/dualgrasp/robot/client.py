"""Thin Baxter client (rospy, Python 3): limbs, grippers, IK service, enable, joint-state recorder.

It talks to Baxter's topics and services only, so the same code runs against a real Baxter
(robot software 1.2.0, messages from baxter_core_msgs) and against ``mock_baxter_node``; it needs
neither baxter_interface nor Python 2. Names are relative (``robot/joint_states``), which resolve
to Baxter's absolute names in the root namespace. ``rospy.init_node`` must have been called.

Conventions: joint angles in rad, SDK joint order ``<side>_s0 s1 e0 e1 w0 w1 w2``; poses in the
``base`` frame, tip ``<side>_gripper``, 4x4 homogeneous ``T_base_tip`` (metres) or
geometry_msgs/Pose (quaternion x y z w); gripper position in percent (0 closed, 100 open); times
in s. Timeouts are wall-clock, except those that decide an outcome (a joint settling, a gripper
moving, stale joint states): those run on :func:`dualgrasp.robot.sim_time.clock_s`, which is the
wall clock on the robot and simulated time in the simulated workcell, where trajectory streams
also take part in its lockstep clock (:mod:`dualgrasp.robot.sim_time`). Every wait has a timeout
and raises (never returns silently):

- :class:`~dualgrasp.errors.WaitTimeout` (a ``TimeoutError``): no first message, target not
  reached (the message gives the largest joint error), gripper motion not done, no service.
- :class:`~dualgrasp.errors.NotEnabled`: /robot/state says disabled or stopped while waiting
  for motion, or enabling failed; :class:`~dualgrasp.errors.EstopEngaged` when the e-stop button
  is pressed (reset and enable are refused at once).
- :class:`~dualgrasp.errors.SoftwareVersionMismatch`: ``/rethink/software_version`` missing or
  not accepted.
- :class:`~dualgrasp.errors.RobotFault`: joint states stopped arriving (> ``stale_after_s``),
  reset refused, gripper error; :class:`~dualgrasp.errors.NotCalibrated` for gripper position
  commands before calibration.
- :class:`~dualgrasp.errors.Unreachable`: IK found no solution.
- :class:`~dualgrasp.errors.Aborted`: :meth:`Limb.stream_trajectory` stopped by :meth:`Limb.abort`.
- :class:`~dualgrasp.errors.Shutdown`: ROS shut down during a wait.

API
---
``Limb(side, timeout=5.0, stale_after_s=0.5)``
    ``joint_names()``, ``joint_angles()`` (dict), ``joint_positions()`` (7,), ``joint_velocities()``,
    ``endpoint_pose()`` (4x4 from ``endpoint_state``), ``joint_state_age()`` (s since the last
    update), ``set_speed_ratio(r)`` (0..1), ``set_command_timeout(s)``,
    ``command_positions(q, raw=False)`` (one JointCommand, kept: re-sent at 20 Hz while nothing
    else is sent), ``kept_command()``, ``stop_keeping()``,
    ``stream_trajectory(times, positions, start_stamp, rate=100, max_gap=None)``
    -> (first_command_time, last_command_time), ``abort()``,
    ``wait_until_reached(q, threshold=0.008726646, timeout=15.0, resend=False)``,
    ``move_to_positions(q, threshold, timeout)`` (re-sends the target at 100 Hz until reached).
``Gripper(side, timeout=5.0, io=None)``
    ``calibrate(timeout=5.0, clear=False, parameters=None)`` (reset on error, optionally clear the
    old calibration, calibrate unless calibrated, then configure), ``configure(parameters)``,
    ``reset()``, ``clear_calibration()``, ``open()``, ``close()``, ``command_position(p)``
    (block=True waits for the motion), ``wait_for_motion(target, timeout)``, ``position()``,
    ``gripping()``, ``missed()``, ``calibrated()``, ``moving()``, ``ready()``, ``error()``,
    ``hardware_id()``, ``dead_zone()``.
``IKClient(side, timeout=5.0)``
    ``solve(target, seed=None, seed_mode=SEED_USER)`` -> q (7,) or Unreachable.
``RobotEnable(timeout=5.0, io=None)``
    ``state()`` (AssemblyState), ``status()`` (:class:`~dualgrasp.robot.state.RobotStatus`: e-stop
    button/source decoded), ``is_enabled()``, ``enable(timeout)``, ``disable(timeout)``,
    ``reset(timeout)``, ``stop(timeout)``, ``software_version()``,
    ``check_software_version(accepted)``.
``JointStateRecorder(joint_names=None)``
    ``start()``, ``stop()`` -> (times (N,), positions (N, J)); ``departure_time(...)``.

``io`` (a :class:`RosIO`) makes the publishers and subscribers and reads parameters: rospy by
default; unit tests pass a fake that plays the robot.
"""
from __future__ import annotations

import copy
import json
import threading
import time
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import rospy
from baxter_core_msgs.msg import (AssemblyState, EndEffectorCommand, EndEffectorState, EndpointState,
                                  JointCommand)
from baxter_core_msgs.srv import SolvePositionIK, SolvePositionIKRequest
from geometry_msgs.msg import Pose, PoseStamped
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Empty, Float64

from dualgrasp.errors import (Aborted, EstopEngaged, NotCalibrated, NotEnabled, RobotFault, Shutdown, Stalled,
                              Unreachable, WaitTimeout)
from dualgrasp.robot.command_keeper import CommandKeeper, forget_after_for
from dualgrasp.robot.end_effector import GripperParameters
from dualgrasp.robot.spec import (ACCEPTED_SOFTWARE_VERSIONS, ENABLE_TOPIC, GRIPPER_DEAD_ZONE_PCT,
                                  JOINT_STATES_TOPIC, JOINT_THRESHOLD_RAD, RESET_TOPIC, ROBOT_STATE_TOPIC,
                                  SOFTWARE_VERSION_PARAM, STOP_TOPIC, arm_joint_names, check_side, gripper_namespace,
                                  ik_service_name, limb_namespace)
from dualgrasp.robot.messages import pose_msg
from dualgrasp.robot.pacing import CoupledPace
from dualgrasp.robot.sim_time import Periodic, clock_s, lockstep, sleep_s, uses_sim_time
from dualgrasp.robot.state import Readiness, RobotStatus, SoftwareVersion, check_software_version
from dualgrasp.transforms import transform_from_pose
from dualgrasp.validation import check_finite_array, check_finite_scalar, check_positive, check_transform
from dualgrasp.waiting import wait_for

__all__ = ["Limb", "Gripper", "IKClient", "RobotEnable", "JointStateRecorder", "departure_time", "RosIO"]

# A gripper state older than the last command may still show the previous motion's flags; after
# this long without an echo of the command's sequence number, trust the state anyway.
ACK_FALLBACK_S = 0.5
# wait_for arguments of the waits whose timeout decides an outcome: on the robot's clock (wall on
# the robot, simulated time in the simulated workcell), with a wall-clock backstop
_ON_ROBOT_CLOCK = {"clock": clock_s, "sleep": sleep_s}


def _topic(name: str) -> str:
    return rospy.resolve_name(name)


class RosIO:
    """How the clients reach ROS: publishers, subscribers, parameters (rospy). Unit tests pass an
    object with the same three methods that plays the robot."""

    def publisher(self, name: str, msg_type, **kwargs):
        return rospy.Publisher(name, msg_type, **kwargs)

    def subscriber(self, name: str, msg_type, callback, **kwargs):
        return rospy.Subscriber(name, msg_type, callback, **kwargs)

    def get_param(self, name: str, default=None):
        return rospy.get_param(name, default)


def _publish_when_connected(pub, msg, timeout: float = 1.0) -> None:
    """Publish once a subscriber is connected (a message sent before would be lost); after
    ``timeout`` s publish anyway with a warning (latched publishers still deliver it later)."""
    try:
        wait_for(lambda: pub.get_num_connections() > 0, timeout, description=f"a subscriber on {pub.resolved_name}")
    except WaitTimeout:
        rospy.logwarn("nobody subscribes to %s yet; publishing anyway", pub.resolved_name)
    pub.publish(msg)


def _as_matrix(target) -> np.ndarray:
    """4x4 T from a 4x4 array, geometry_msgs/Pose or PoseStamped."""
    if isinstance(target, PoseStamped):
        target = target.pose
    if isinstance(target, Pose):
        p, o = target.position, target.orientation
        return transform_from_pose([p.x, p.y, p.z], [o.x, o.y, o.z, o.w])
    return check_transform(target, "target")


class _RobotStateCache:
    """Latest /robot/state, shared by a Limb (to tell 'disabled' from 'slow')."""

    def __init__(self):
        self._msg: Optional[AssemblyState] = None
        self._sub = rospy.Subscriber(ROBOT_STATE_TOPIC, AssemblyState, self._cb, queue_size=1)

    def _cb(self, msg):
        self._msg = msg

    def inactive_reason(self) -> Optional[str]:
        msg = self._msg
        if msg is None:
            return None
        status = RobotStatus.from_msg(msg)
        if status.readiness is Readiness.ENABLED:
            return None
        return f"robot is {status.describe()}"


# ------------------------------------------------------------------------------------- Limb
class Limb:
    """One arm: joint states, position commands, trajectory streaming, waits.

    The last command is kept (``keep_commands``, :mod:`dualgrasp.robot.command_keeper`): while
    nothing else is sent it is re-sent at 20 Hz, so the robot holds it instead of dropping it
    after its command timeout and holding the measured angles, which sags a loaded arm. It is
    forgotten on :meth:`abort` (a stream's point only), on :meth:`stop_keeping`, when the robot is
    not enabled, and when it is older than 0.75 of the command timeout (the process was stopped:
    the robot holds its current angles by then).

    Args:
        side: 'left' or 'right'.
        timeout: s to wait for the first joint state holding this arm's joints.
        stale_after_s: joint states older than this during a wait raise RobotFault.
        keep_commands: keep the last command (False: the robot's own timeout applies, as with a
            bare JointCommand publisher).

    Raises:
        WaitTimeout: no joint state with this arm's joints on robot/joint_states in time.
    """

    def __init__(self, side: str, timeout: float = 5.0, stale_after_s: float = 0.5, keep_commands: bool = True):
        self.side = side
        self._names = arm_joint_names(side)
        self.stale_after_s = check_positive(stale_after_s, "stale_after_s")
        self._lock = threading.Lock()
        self._q: Optional[np.ndarray] = None
        self._dq = np.zeros(7)
        self._stamp: Optional[rospy.Time] = None
        self._received_at = -np.inf  # clock_s() of the last update
        self._endpoint: Optional[EndpointState] = None
        self._abort = threading.Event()
        self._kept_from_stream = False  # the kept command is a stream's point (what abort() must not keep)
        self.keep_commands = bool(keep_commands)
        self._keeper = CommandKeeper()
        self._send_lock = threading.Lock()   # one sender at a time: a re-send never follows a fresh command
        self._keep_timer: Optional[Periodic] = None
        self._keep_warned = ""
        ns = limb_namespace(side)
        # On the robot the newest command is all that matters (queue 1, as the SDK's limb.py). On
        # the lockstep clock every command is counted and awaited, so none may be dropped: a
        # re-send of the kept command can go out just before a stream's first command.
        self._cmd_pub = rospy.Publisher(ns + "joint_command", JointCommand,
                                        queue_size=10 if lockstep().enabled else 1, tcp_nodelay=True)
        self._speed_pub = rospy.Publisher(ns + "set_speed_ratio", Float64, queue_size=1, latch=True)
        self._timeout_pub = rospy.Publisher(ns + "joint_command_timeout", Float64, queue_size=1, latch=True)
        self._robot_state = _RobotStateCache()
        self._js_sub = rospy.Subscriber(JOINT_STATES_TOPIC, JointState, self._on_joint_state, queue_size=10,
                                        tcp_nodelay=True)
        self._ep_sub = rospy.Subscriber(ns + "endpoint_state", EndpointState, self._on_endpoint, queue_size=1)
        # the first messages: on the robot's clock too (in the simulated workcell the mock may come
        # up late on a loaded machine; its clock stands still until then, the wall backstop remains)
        wait_for(lambda: self._q is not None, timeout, description=(
            f"the first {side} arm joint state on {_topic(JOINT_STATES_TOPIC)}"), **_ON_ROBOT_CLOCK)
        try:  # the first command would be lost before the robot's subscriber connects
            wait_for(lambda: self._cmd_pub.get_num_connections() > 0, timeout,
                     description=f"a subscriber on {self._cmd_pub.resolved_name}")
        except WaitTimeout:
            rospy.logwarn("limb %s: nobody listens on %s yet", side, self._cmd_pub.resolved_name)

    def _on_joint_state(self, msg: JointState):
        index = {n: i for i, n in enumerate(msg.name)}
        if not all(n in index for n in self._names):
            return  # e.g. a gripper-only or head-only message on the real robot
        q = np.array([msg.position[index[n]] for n in self._names])
        dq = (np.array([msg.velocity[index[n]] for n in self._names])
              if len(msg.velocity) == len(msg.name) else np.full(7, np.nan))  # not reported: unknown
        with self._lock:
            self._q, self._dq, self._stamp = q, dq, msg.header.stamp
            self._received_at = clock_s()

    def _on_endpoint(self, msg: EndpointState):
        self._endpoint = msg

    # -- state ---------------------------------------------------------------------------------
    def joint_names(self) -> List[str]:
        """The 7 joint names in SDK order."""
        return list(self._names)

    def joint_positions(self) -> np.ndarray:
        """Latest joint angles (7,), rad, SDK order."""
        with self._lock:
            return self._q.copy()

    def joint_angles(self) -> Dict[str, float]:
        """Latest joint angles as {name: rad}."""
        return dict(zip(self._names, self.joint_positions().tolist()))

    def joint_velocities(self) -> Dict[str, float]:
        """Latest joint velocities as {name: rad/s}; NaN when the joint states carry none."""
        with self._lock:
            return dict(zip(self._names, self._dq.tolist()))

    def joint_state_stamp(self) -> rospy.Time:
        """Header stamp of the latest joint state (the time it was measured)."""
        with self._lock:
            return self._stamp

    def joint_state_age(self) -> float:
        """Seconds (:func:`~dualgrasp.robot.sim_time.clock_s`: wall on the robot, simulated in the
        simulation) since the latest joint state arrived."""
        with self._lock:
            return clock_s() - self._received_at

    def joint_state_measured_age(self) -> float:
        """Seconds of ROS time since the latest joint state was measured (its header stamp; inf
        before the first). Unlike :meth:`joint_state_age` this sees a message that arrives late:
        the backlog a process reads first after it was stopped and resumed carries the angles of
        the moment it stopped. The robot's clock offset (preflight: <= 10 ms) adds to it."""
        with self._lock:
            stamp = self._stamp
        return np.inf if stamp is None else (rospy.Time.now() - stamp).to_sec()

    def endpoint_pose(self, timeout: float = 1.0) -> np.ndarray:
        """Latest ``T_base_gripper`` (4, 4) from robot/limb/<side>/endpoint_state."""
        wait_for(lambda: self._endpoint is not None, timeout,
                 description=f"the first message on {_topic(limb_namespace(self.side) + 'endpoint_state')}")
        p, o = self._endpoint.pose.position, self._endpoint.pose.orientation
        return transform_from_pose([p.x, p.y, p.z], [o.x, o.y, o.z, o.w])

    def _check_fresh(self) -> None:
        age = self.joint_state_age()
        if age > self.stale_after_s:
            raise RobotFault(f"joint states stopped: no {self.side} arm update on {_topic(JOINT_STATES_TOPIC)} "
                             f"for {age:.2f} s (limit {self.stale_after_s:.2f} s)")

    def _check_active(self) -> None:
        reason = self._robot_state.inactive_reason()
        if reason:
            raise NotEnabled(f"{reason}: the {self.side} arm ignores commands")

    # -- commands ------------------------------------------------------------------------------
    def _as_q(self, positions, name="positions") -> np.ndarray:
        if isinstance(positions, Mapping):
            missing = [n for n in self._names if n not in positions]
            if missing:
                raise ValueError(f"{name} lacks joints {missing}")
            positions = [positions[n] for n in self._names]
        return check_finite_array(positions, name, shape=(7,))

    def set_speed_ratio(self, ratio: float) -> None:
        """Fraction of the joint velocity limits used in position mode (0..1; SDK default 0.3)."""
        r = check_finite_scalar(ratio, "ratio")
        if not 0.0 <= r <= 1.0:
            raise ValueError(f"ratio must be in [0, 1], got {r}")
        _publish_when_connected(self._speed_pub, Float64(r))

    def set_command_timeout(self, timeout: float) -> None:
        """How long the robot keeps a command before holding its current angles (s; SDK default
        0.2); the kept command is forgotten after 0.75 of it."""
        timeout = check_positive(timeout, "timeout")
        with self._send_lock:
            self._keeper.set_forget_after(forget_after_for(timeout))
        _publish_when_connected(self._timeout_pub, Float64(timeout))

    def command_positions(self, positions: Union[Mapping[str, float], Sequence[float]], raw: bool = False) -> None:
        """Publish one position command ({name: rad} or (7,) in SDK order); raw skips the
        robot's safety adjustments (RAW_POSITION_MODE). It is kept (re-sent while nothing else
        is) unless ``keep_commands`` is off: then the robot drops it after its command timeout."""
        self._command(self._as_q(positions), raw)

    def _command(self, q: np.ndarray, raw: bool, defer_count: bool = False, abortable: bool = False) -> bool:
        """Send ``q``; an ``abortable`` command (a stream's point) is not sent once :meth:`abort`
        was called (False then): checked under the send lock, so after ``abort()`` returns no
        point of the stream follows the stop's hold."""
        if self.keep_commands and self._keep_timer is None:
            self._start_keeper()
        with self._send_lock:
            if abortable and self._abort.is_set():
                return False
            self._publish(q, raw, defer_count)
            self._kept_from_stream = abortable
            return True

    def _publish(self, q: np.ndarray, raw: bool, defer_count: bool) -> None:
        """Send one command (the caller holds the send lock) and note it as the one kept."""
        mode = JointCommand.RAW_POSITION_MODE if raw else JointCommand.POSITION_MODE
        self._cmd_pub.publish(JointCommand(mode=mode, command=q.tolist(), names=list(self._names)))
        self._keeper.sent(q, raw, clock_s())
        # a counted stream of the simulated workcell (no-op on the robot)
        lockstep().produced(self._cmd_pub.resolved_name, self._cmd_pub, defer=defer_count)

    def _start_keeper(self) -> None:
        with self._send_lock:
            if self._keep_timer is None:
                self._keep_timer = Periodic(f"{self.side}_keep", self._keeper.period, self._keep_tick)

    def _keep_tick(self, _event=None) -> None:
        """Re-send the kept command when it is due (a :class:`Periodic` callback: on the lockstep
        clock the ack after it carries the count)."""
        if rospy.is_shutdown():
            return
        active = self._robot_state.inactive_reason() is None
        with self._send_lock:
            now = clock_s()
            why = self._keeper.why_forgotten(now, active)
            kept = self._keeper.due(now, active)
            if kept is not None:
                self._publish(kept.positions, kept.raw, defer_count=True)
        if why and why != self._keep_warned:
            rospy.logwarn("limb %s: the last command is no longer kept: %s (the robot holds the arm's current "
                          "angles)", self.side, why)
        self._keep_warned = why

    def stop_keeping(self) -> None:
        """Keep no command from now on (until the next one): the robot drops the last one after
        its timeout and holds the arm's current angles (e.g. before another program takes the arm)."""
        with self._send_lock:
            self._keeper.forget()

    def kept_command(self) -> Optional[np.ndarray]:
        """The command being kept (7,) [rad], or None."""
        with self._send_lock:
            kept = self._keeper.command
        return None if kept is None else np.array(kept.positions)

    def abort(self) -> None:
        """Stop a running :meth:`stream_trajectory` (callable from any thread).

        Only a stream already running (or waiting for its start stamp) is stopped: each call of
        :meth:`stream_trajectory` starts with a cleared flag, so an abort sent before it is lost.
        A stream's last point sent is no longer kept: the arm holds it until the robot's command
        timeout (0.2 s by default), then its current angles, unless a new command (a stop's hold)
        comes. Any other command stays kept: a stop's hold stays kept when a second stop
        aborts again (found by the fault campaign: a resumed controller's second abort dropped the
        first one's hold, and the arm sagged 0.2 s later).
        """
        self._abort.set()
        with self._send_lock:
            if self._kept_from_stream:
                self._keeper.forget()

    def stream_trajectory(self, times, positions, start_stamp: rospy.Time, rate: float = 100.0,
                          raw: bool = False, max_gap: Optional[float] = None,
                          pace: Optional[CoupledPace] = None) -> Tuple[rospy.Time, rospy.Time]:
        """Send a joint trajectory as position commands at ``rate`` Hz.

        Args:
            times: (N,) s after ``start_stamp``, strictly increasing, times[0] >= 0.
            positions: (N, 7) rad in SDK order; between samples positions are linearly
                interpolated; before times[0] the first sample is sent.
            start_stamp: ROS time at which the first command goes out (both arms given the same
                future stamp start together).
            rate: command rate, Hz (the robot needs > 5 Hz).
            max_gap: s; when the loop comes back more than this after its previous command (the
                process was stopped or starved), it stops (Stalled) instead of commanding the
                trajectory point it fell behind to (None: never).
            pace: a :class:`~dualgrasp.robot.pacing.CoupledPace`: the trajectory is commanded at its
                progress (paced by the other arm's stream while both hold one object) instead of
                the clock; ignored on simulated time (None: the clock).

        Returns:
            (time of the first command, time of the last command) as rospy.Time.

        Raises:
            Aborted: :meth:`abort` was called (carries the times sent so far).
            Stalled: the loop stalled longer than ``max_gap`` (an Aborted; nothing more was sent).
            Shutdown: ROS shut down.
            ValueError: bad shapes, non-increasing times, rate <= 0.
        """
        times = check_finite_array(times, "times", shape=(None,), allow_empty=False)
        positions = check_finite_array(positions, "positions", shape=(len(times), 7))
        if times[0] < 0 or np.any(np.diff(times) <= 0):
            raise ValueError("times must start at >= 0 and increase strictly")
        period = 1.0 / check_positive(rate, "rate")
        self._abort.clear()
        if uses_sim_time():
            return self._stream_on_sim_time(times, positions, start_stamp, period, raw)
        # Sleep until the start in short slices, so abort() and shutdown stay responsive.
        while rospy.Time.now() < start_stamp:
            self._raise_if_stopped(None, None)
            remaining = (start_stamp - rospy.Time.now()).to_sec()
            rospy.sleep(min(0.01, max(remaining, 0.0)))
        first = last = None
        next_tick = time.monotonic()
        while True:
            self._raise_if_stopped(first, last)
            now = rospy.Time.now()
            if last is not None:
                self._raise_if_stalled(last, now, max_gap, first, last, "")
            t = (now - start_stamp).to_sec()
            if pace is not None:
                t = pace.advance(t)
            q = np.array([np.interp(t, times, positions[:, j]) for j in range(7)])
            # stopped between reading the clock and sending (SIGSTOP, starvation): this point is stale
            self._raise_if_stalled(now, rospy.Time.now(), max_gap, first, last, " before sending")
            if not self._command(q, raw, abortable=True):
                self._raise_if_stopped(first, last)
            if pace is not None:
                pace.report()
            if first is None:
                first = now
            last = now
            if t >= times[-1]:
                return first, last
            next_tick += period
            time.sleep(max(0.0, next_tick - time.monotonic()))

    def _stream_on_sim_time(self, times, positions, start_stamp: rospy.Time, period: float,
                            raw: bool) -> Tuple[rospy.Time, rospy.Time]:
        """:meth:`stream_trajectory` on simulated time: one command at each tick ``start + k
        period``. In the lockstep clock this stream is a paired actor: it starts with the other
        arm's stream at the common stamp, and each command reaches the robot before the robot
        integrates the step that follows it (dualgrasp.sim.lockstep)."""
        def stopped():
            return self._abort.is_set() or rospy.is_shutdown()

        start = start_stamp.to_sec()
        first = last = None
        wake = start
        with lockstep().actor(f"{self.side}_stream", wake=start, paired=True) as actor:
            while True:
                if actor.wait_until(wake, stopped) is None:
                    self._raise_if_stopped(first, last)
                self._raise_if_stopped(first, last)
                now = rospy.Time.now()
                t = (now - start_stamp).to_sec()
                q = np.array([np.interp(t, times, positions[:, j]) for j in range(7)])
                if not self._command(q, raw, defer_count=actor.active, abortable=True):  # the next ack counts it
                    self._raise_if_stopped(first, last)
                if first is None:
                    first = now
                last = now
                if t >= times[-1]:
                    return first, last
                # the next tick of the stream's grid after now (a late wake-up skips, never bursts)
                wake = start + (np.floor(t / period + 1e-6) + 1) * period

    def _raise_if_stalled(self, since: rospy.Time, now: rospy.Time, max_gap: Optional[float], first, last,
                          where: str) -> None:
        """Stalled when the streaming loop spent more than ``max_gap`` [s] (None: never) from
        ``since`` to ``now``."""
        gap = (now - since).to_sec()
        if max_gap is not None and gap > max_gap:
            raise Stalled(f"{self.side} trajectory stopped: the streaming loop stalled {gap:.2f} s{where} "
                          f"(limit {max_gap:.2f} s)", start=first, end=last)

    def _raise_if_stopped(self, first, last) -> None:
        if self._abort.is_set():
            raise Aborted(f"{self.side} trajectory aborted", start=first, end=last)
        if rospy.is_shutdown():
            raise Shutdown(f"shutdown while streaming the {self.side} trajectory")

    def wait_until_reached(self, positions, threshold: float = JOINT_THRESHOLD_RAD, timeout: float = 15.0,
                           resend: bool = False) -> np.ndarray:
        """Wait until every joint is within ``threshold`` rad of ``positions``; return the angles.

        ``resend=True`` re-publishes ``positions`` each cycle (100 Hz), as needed to move there.

        Raises:
            WaitTimeout: not reached in ``timeout`` s; the message gives the largest error.
            RobotFault: joint states stopped (older than ``stale_after_s``).
            NotEnabled: /robot/state reports disabled or stopped.
        """
        target = self._as_q(positions)
        reached, error_report = self._reach_checks(target, threshold)
        on_wait = (lambda: self.command_positions(target)) if resend else None
        wait_for(reached, timeout, rate=100.0, description=error_report, on_wait=on_wait,
                 **_ON_ROBOT_CLOCK)
        return self.joint_positions()

    def _reach_checks(self, target: np.ndarray, threshold: float):
        """(reached(), error_report()) of a wait for ``target`` (7,) within ``threshold`` rad."""
        threshold = check_positive(threshold, "threshold")

        def reached():
            self._check_fresh()
            if np.max(np.abs(self.joint_positions() - target)) <= threshold:
                return True
            self._check_active()
            return False

        def error_report():
            err = np.abs(self.joint_positions() - target)
            j = int(np.argmax(err))
            return (f"the {self.side} arm to reach its target within {threshold:.4g} rad "
                    f"(largest error {err[j]:.4g} rad on {self._names[j]})")
        return reached, error_report

    def move_to_positions(self, positions, threshold: float = JOINT_THRESHOLD_RAD, timeout: float = 15.0):
        """Command ``positions`` at 100 Hz until reached (speed set by the speed ratio): one
        command per cycle, the first at once. Raises as :meth:`wait_until_reached`.

        Never two commands back to back: the command publisher keeps only the latest message
        (queue_size 1), so the first of two could be dropped unsent. On the simulated workcell's
        lockstep clock the loop is an actor, as a trajectory stream is: one command per tick,
        counted in the ack that waits for the next tick, so the clock never passes a tick before
        the robot has its command, and a command is never sent before the last one arrived (a
        counted command that never arrives holds the clock until it is forgiven: 10 s a move)."""
        if not lockstep().enabled:
            return self.wait_until_reached(positions, threshold, timeout, resend=True)
        target = self._as_q(positions)
        reached, error_report = self._reach_checks(target, threshold)
        with lockstep().actor(f"{self.side}_move") as actor:
            def next_tick(seconds):
                actor.wait_until(rospy.get_time() + seconds)   # None on shutdown: wait_for sees it

            wait_for(reached, timeout, rate=100.0, description=error_report, clock=clock_s, sleep=next_tick,
                     on_wait=lambda: self._command(target, False, defer_count=actor.active))
        return self.joint_positions()


# ----------------------------------------------------------------------------------- Gripper
class Gripper:
    """One electric gripper on robot/end_effector/<side>_gripper/.

    Until :meth:`configure` (or :meth:`calibrate` with ``parameters``) the robot keeps whatever
    velocity, forces and dead zone the last program sent; ``wait_for_motion`` assumes
    baxter_interface's dead zone (5 %) until then.

    Raises:
        WaitTimeout: no state message in ``timeout`` s.
    """

    def __init__(self, side: str, timeout: float = 5.0, io: Optional[RosIO] = None):
        self.side = check_side(side)
        io = io or RosIO()
        ns = gripper_namespace(side)
        self._state: Optional[EndEffectorState] = None
        self._sequence = 0
        self._sent_at = -np.inf
        self._moving_seen = False
        self._dead_zone = GRIPPER_DEAD_ZONE_PCT
        self._parameters: Optional[GripperParameters] = None
        self._cmd_topic = ns + "command"
        self._cmd_pub = io.publisher(self._cmd_topic, EndEffectorCommand, queue_size=10)
        self._sub = io.subscriber(ns + "state", EndEffectorState, self._on_state, queue_size=1)
        wait_for(lambda: self._state is not None, timeout,
                 description=f"the first message on {_topic(ns + 'state')}", **_ON_ROBOT_CLOCK)
        # Let the command publisher connect before the first command (it would be lost).
        try:
            wait_for(lambda: self._cmd_pub.get_num_connections() > 0, timeout,
                     description=f"a subscriber on {_topic(ns + 'command')}")
        except WaitTimeout:
            rospy.logwarn("gripper %s: nobody listens on %s yet", side, _topic(ns + "command"))

    def _on_state(self, msg):
        self._state = msg
        if msg.moving == EndEffectorState.STATE_TRUE:
            self._moving_seen = True

    def _acknowledged(self) -> bool:
        """Whether the state already reflects the last command: the robot echoed its sequence
        number, or was seen moving, or (robots that echo nothing) ACK_FALLBACK_S passed."""
        return (self._state.command_sequence == self._sequence or self._moving_seen
                or clock_s() - self._sent_at > ACK_FALLBACK_S)

    def state(self) -> EndEffectorState:
        return copy.deepcopy(self._state)

    def position(self) -> float:
        """Percent of travel: 0 closed, 100 open."""
        return float(self._state.position)

    def calibrated(self) -> bool:
        return self._state.calibrated == EndEffectorState.STATE_TRUE

    def moving(self) -> bool:
        return self._state.moving == EndEffectorState.STATE_TRUE

    def gripping(self) -> bool:
        return self._state.gripping == EndEffectorState.STATE_TRUE

    def missed(self) -> bool:
        return self._state.missed == EndEffectorState.STATE_TRUE

    def ready(self) -> bool:
        return self._state.ready == EndEffectorState.STATE_TRUE

    def error(self) -> bool:
        return self._state.error == EndEffectorState.STATE_TRUE

    def hardware_id(self) -> int:
        return int(self._state.id)

    def dead_zone(self) -> float:
        """Position error [% of the stroke] within which a move counts as done (the configured
        one after :meth:`configure`)."""
        return self._dead_zone

    def parameters(self) -> Optional[GripperParameters]:
        """The parameters of the last :meth:`configure` (None before any)."""
        return self._parameters

    def _describe_state(self) -> str:
        st = self._state
        return (f"calibrated={st.calibrated}, ready={st.ready}, moving={st.moving}, error={st.error}, "
                f"position={st.position:.1f}")

    def _send(self, command: str, args: Optional[dict] = None) -> int:
        self._sequence += 1
        self._sent_at = clock_s()
        self._moving_seen = False
        self._cmd_pub.publish(EndEffectorCommand(id=self.hardware_id(), command=command,
                                                 args=json.dumps(args) if args else "", sender="dualgrasp",
                                                 sequence=self._sequence))
        lockstep().produced(self._cmd_topic, self._cmd_pub)  # a counted stream of the simulated workcell
        return self._sequence

    def reset(self, timeout: float = 2.0) -> None:
        """Clear the gripper's error (``reset`` command; over/under voltage or current, motor
        faults) and wait until the state's error flag is off.

        Raises:
            RobotFault: the error persists after ``timeout`` s.
        """
        self._send(EndEffectorCommand.CMD_RESET)
        try:
            wait_for(lambda: not self.error() and self._acknowledged(), timeout,
                     description=lambda: f"the {self.side} gripper's error to clear ({self._describe_state()})",
                     **_ON_ROBOT_CLOCK)
        except WaitTimeout as exc:
            raise RobotFault(f"{self.side} gripper reset refused: {exc}") from None

    def clear_calibration(self, timeout: float = 2.0) -> None:
        """Forget the calibration (``clear_calibration``): the next :meth:`calibrate` runs again.

        Raises:
            WaitTimeout: still calibrated after ``timeout`` s.
        """
        self._send(EndEffectorCommand.CMD_CLEAR_CALIBRATION)
        wait_for(lambda: not self.calibrated() and not self.moving() and self._acknowledged(), timeout,
                 description=lambda: f"the {self.side} gripper to clear its calibration ({self._describe_state()})",
                 **_ON_ROBOT_CLOCK)

    def configure(self, parameters: GripperParameters, timeout: float = 1.0) -> bool:
        """Send ``configure`` with ``parameters`` (velocity, moving_force, holding_force, dead_zone,
        each 0-100 %, JSON args as baxter_interface sends them); from now on :meth:`wait_for_motion`
        uses its dead zone.

        Returns:
            True when the robot echoed the command's sequence number within ``timeout`` s; False
            when it did not (the configure may still have been applied: a robot need not echo).
        """
        if not isinstance(parameters, GripperParameters):
            raise ValueError(f"parameters must be a GripperParameters, got {type(parameters).__name__}")
        sequence = self._send(EndEffectorCommand.CMD_CONFIGURE, parameters.as_args())
        self._parameters = parameters
        self._dead_zone = parameters.dead_zone
        try:
            wait_for(lambda: self._state.command_sequence == sequence, timeout,
                     description=f"the {self.side} gripper to echo configure #{sequence}", **_ON_ROBOT_CLOCK)
        except WaitTimeout:
            rospy.logwarn("gripper %s: configure #%d not echoed within %.2g s", self.side, sequence, timeout)
            return False
        return True

    def calibrate(self, timeout: float = 5.0, clear: bool = False, parameters: Optional[GripperParameters] = None,
                  reset_timeout: float = 2.0) -> None:
        """Make the gripper usable, as baxter_interface's ``calibrate`` does: reset an error first,
        clear an existing calibration only when ``clear`` (baxter_interface always does), calibrate
        unless calibrated, then :meth:`configure` with ``parameters`` when given.

        Raises:
            RobotFault: the error cannot be reset, or comes back during calibration.
            WaitTimeout: not calibrated in ``timeout`` s (robot disabled?).
        """
        if self.error():
            self.reset(reset_timeout)
        if clear and self.calibrated():
            self.clear_calibration(reset_timeout)
        if not self.calibrated():
            self._send(EndEffectorCommand.CMD_CALIBRATE)

            def calibrated():
                if self.error() and self._acknowledged():
                    raise RobotFault(f"{self.side} gripper reports an error while calibrating "
                                     f"({self._describe_state()})")
                return self.calibrated() and not self.moving() and self._acknowledged()

            wait_for(calibrated, timeout,
                     description=lambda: f"the {self.side} gripper to calibrate ({self._describe_state()})",
                     **_ON_ROBOT_CLOCK)
        if parameters is not None:
            self.configure(parameters)

    def command_position(self, position: float, block: bool = True, timeout: float = 5.0) -> None:
        """Move to ``position`` percent (clipped to 0..100); with ``block`` wait until done.

        Raises:
            NotCalibrated: the gripper is not calibrated (the robot would refuse).
            WaitTimeout: motion not done in ``timeout`` s.
            RobotFault: the gripper reports an error.
        """
        if not self.calibrated():
            raise NotCalibrated(f"{self.side} gripper is not calibrated: call calibrate() first")
        p = float(np.clip(float(check_finite_array(position, "position")), 0.0, 100.0))
        self._send(EndEffectorCommand.CMD_GO, {"position": p})
        if block:
            self.wait_for_motion(p, timeout)

    def open(self, block: bool = True, timeout: float = 5.0) -> None:
        self.command_position(100.0, block, timeout)

    def close(self, block: bool = True, timeout: float = 5.0) -> None:
        """Close (position 0); stops on an object (then gripping() is True)."""
        self.command_position(0.0, block, timeout)

    def wait_for_motion(self, target: float, timeout: float = 5.0) -> None:
        """Wait until the fingers are within the dead zone of ``target``, grip an object, or
        missed (closed on nothing), and have stopped."""
        def done():
            if self.error():
                raise RobotFault(f"{self.side} gripper reports an error")
            if self.moving() or not self._acknowledged():
                return False
            return abs(self.position() - target) <= self._dead_zone or self.gripping() or self.missed()

        wait_for(done, timeout, description=lambda: (
            f"the {self.side} gripper to reach {target:.1f} % (at {self.position():.1f} %, "
            f"moving={self._state.moving}, calibrated={self._state.calibrated})"), **_ON_ROBOT_CLOCK)


# ---------------------------------------------------------------------------------- IKClient
class IKClient:
    """Client of ExternalTools/<side>/PositionKinematicsNode/IKService (pose of <side>_gripper
    in ``base``).

    Raises:
        WaitTimeout: the service is not available within ``timeout`` s.
    """

    SEED_AUTO = SolvePositionIKRequest.SEED_AUTO
    SEED_USER = SolvePositionIKRequest.SEED_USER
    SEED_CURRENT = SolvePositionIKRequest.SEED_CURRENT

    def __init__(self, side: str, timeout: float = 5.0):
        self.side = side
        self._names = arm_joint_names(side)
        self.service_name = _topic(ik_service_name(side))
        try:
            rospy.wait_for_service(self.service_name, check_positive(timeout, "timeout"))
        except rospy.ROSException:
            raise WaitTimeout(f"timed out after {timeout:.3g} s waiting for the service {self.service_name}") from None
        self._proxy = rospy.ServiceProxy(self.service_name, SolvePositionIK)

    def solve(self, target, seed=None, seed_mode: int = SEED_USER) -> np.ndarray:
        """Joint angles (7,) rad in SDK order putting <side>_gripper at ``target``.

        Args:
            target: T_base_tip (4, 4), geometry_msgs/Pose or PoseStamped (frame 'base').
            seed: {name: rad} or (7,) in SDK order; required for SEED_USER.
            seed_mode: SEED_USER (default: keeps successive solutions on the seed's branch),
                SEED_CURRENT or SEED_AUTO.

        Raises:
            Unreachable: the service answered RESULT_INVALID.
            RobotFault: the service call itself failed.
            ValueError: bad target or seed.
        """
        frame = target.header.frame_id if isinstance(target, PoseStamped) else "base"
        T = _as_matrix(target)
        req = SolvePositionIKRequest(seed_mode=int(seed_mode))
        ps = PoseStamped()
        ps.header.frame_id = frame
        ps.header.stamp = rospy.Time.now()
        ps.pose = pose_msg(T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat())
        req.pose_stamp.append(ps)
        if seed is not None:
            if isinstance(seed, Mapping):
                seed = [seed[n] for n in self._names] if all(n in seed for n in self._names) else None
                if seed is None:
                    raise ValueError(f"seed dict must hold all of {self._names}")
            q = check_finite_array(seed, "seed", shape=(7,))
            req.seed_angles.append(JointState(name=list(self._names), position=q.tolist()))
        elif seed_mode == self.SEED_USER:
            raise ValueError("seed_mode SEED_USER needs a seed")
        try:
            resp = self._proxy(req)
        except (rospy.ServiceException, rospy.ROSException) as exc:
            raise RobotFault(f"IK service {self.service_name} failed: {exc}") from None
        result_types = list(resp.result_type)  # uint8[] arrives as bytes: indexing gives ints
        if not result_types or result_types[0] == 0 or not resp.joints or not resp.joints[0].position:
            p = T[:3, 3]
            raise Unreachable(f"{self.side} IK: no valid joint solution for the gripper at "
                              f"({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m in '{frame}' (seed_mode {seed_mode})")
        answer = dict(zip(resp.joints[0].name, resp.joints[0].position))
        return np.array([answer[n] for n in self._names])


# ------------------------------------------------------------------------------- RobotEnable
class RobotEnable:
    """Enable state of the robot (robot/state; robot/set_super_enable|reset|stop) and its
    software version (the ``rethink/software_version`` parameter).

    Raises:
        WaitTimeout: no robot/state message in ``timeout`` s.
    """

    def __init__(self, timeout: float = 5.0, io: Optional[RosIO] = None):
        self._io = io or RosIO()
        self._state: Optional[AssemblyState] = None
        self._sub = self._io.subscriber(ROBOT_STATE_TOPIC, AssemblyState, self._on_state, queue_size=1)
        self._enable_pub = self._io.publisher(ENABLE_TOPIC, Bool, queue_size=10)
        self._reset_pub = self._io.publisher(RESET_TOPIC, Empty, queue_size=10)
        self._stop_pub = self._io.publisher(STOP_TOPIC, Empty, queue_size=10)
        wait_for(lambda: self._state is not None, timeout,
                 description=f"the first message on {_topic(ROBOT_STATE_TOPIC)}", **_ON_ROBOT_CLOCK)

    def _on_state(self, msg):
        self._state = msg

    def state(self) -> AssemblyState:
        return copy.deepcopy(self._state)

    def status(self) -> RobotStatus:
        """The latest state with the e-stop fields decoded (see :mod:`dualgrasp.robot.state`)."""
        return RobotStatus.from_msg(self._state)

    def is_enabled(self) -> bool:
        return bool(self._state.enabled and not self._state.stopped)

    def software_version(self) -> Optional[str]:
        """The ``rethink/software_version`` parameter (e.g. '1.2.0.57'), None when unset."""
        value = self._io.get_param(SOFTWARE_VERSION_PARAM, None)
        return None if value is None else str(value)

    def check_software_version(self, accepted=ACCEPTED_SOFTWARE_VERSIONS) -> SoftwareVersion:
        """The robot's release if one of ``accepted`` (default: any 1.2.x).

        Raises:
            SoftwareVersionMismatch: the parameter is missing, unparsable or not accepted.
        """
        return check_software_version(self.software_version(), accepted)

    def _raise_if_button_pressed(self, action: str) -> None:
        status = self.status()
        if status.readiness is Readiness.ESTOP_PRESSED:
            raise EstopEngaged(f"cannot {action}: the e-stop button is pressed ({status.describe()}); "
                               f"{status.fix_hint()}")

    def enable(self, timeout: float = 5.0) -> None:
        """Enable, resetting first when stopped (as baxter_interface does); re-sends at 10 Hz.

        Raises:
            EstopEngaged: the e-stop button is pressed (at once, nothing is sent).
            RobotFault: the reset is refused.
            NotEnabled: still not enabled after ``timeout`` s (the message gives the state and
                what to try).
        """
        self._raise_if_button_pressed("enable")
        if self._state.stopped:
            self.reset(timeout)
        try:
            wait_for(self.is_enabled, timeout, rate=10.0, description=f"{_topic(ROBOT_STATE_TOPIC)} to report enabled",
                     on_wait=lambda: self._enable_pub.publish(Bool(True)))
        except WaitTimeout as exc:
            status = self.status()
            raise NotEnabled(f"robot not enabled: {exc}; state: {status.describe()}; {status.fix_hint()}") from None

    def disable(self, timeout: float = 5.0) -> None:
        wait_for(lambda: not self._state.enabled, timeout, rate=10.0, description="robot/state to report disabled",
                 on_wait=lambda: self._enable_pub.publish(Bool(False)))

    def reset(self, timeout: float = 5.0) -> None:
        """Clear a stop (the robot is disabled afterwards, as on the real robot).

        Raises:
            EstopEngaged: the e-stop button is pressed (at once, as baxter_interface refuses).
            RobotFault: the robot stays stopped for ``timeout`` s.
        """
        self._raise_if_button_pressed("reset")
        try:
            wait_for(lambda: not self._state.stopped, timeout, rate=10.0, description="robot/state to leave 'stopped'",
                     on_wait=lambda: self._reset_pub.publish(Empty()))
        except WaitTimeout as exc:
            raise RobotFault(f"reset refused ({self.status().describe()}): {exc}") from None
        if self._state.error:
            rospy.logwarn("robot reset: the stop is cleared but a non-fatal error persists (see /diagnostics)")

    def stop(self, timeout: float = 5.0) -> None:
        wait_for(lambda: self._state.stopped, timeout, rate=10.0, description="robot/state to report stopped",
                 on_wait=lambda: self._stop_pub.publish(Empty()))


# ------------------------------------------------------------------------ JointStateRecorder
class JointStateRecorder:
    """Records robot/joint_states (header stamps and positions) between start() and stop().

    Args:
        joint_names: joints to keep (default: both arms, SDK order, left first).
    """

    def __init__(self, joint_names: Optional[Sequence[str]] = None):
        self.joint_names = list(joint_names or (arm_joint_names("left") + arm_joint_names("right")))
        self._lock = threading.Lock()
        self._times: List[float] = []
        self._rows: List[List[float]] = []
        self._recording = False
        self._sub = rospy.Subscriber(JOINT_STATES_TOPIC, JointState, self._cb, queue_size=100, tcp_nodelay=True)

    def _cb(self, msg):
        if not self._recording:
            return
        index = {n: i for i, n in enumerate(msg.name)}
        if not all(n in index for n in self.joint_names):
            return
        with self._lock:
            self._times.append(msg.header.stamp.to_sec())
            self._rows.append([msg.position[index[n]] for n in self.joint_names])

    def start(self) -> None:
        with self._lock:
            self._times, self._rows = [], []
        self._recording = True

    def stop(self) -> Tuple[np.ndarray, np.ndarray]:
        """Stop; return (times (N,) s, positions (N, J) rad in ``joint_names`` order)."""
        self._recording = False
        with self._lock:
            return np.asarray(self._times), np.asarray(self._rows).reshape(-1, len(self.joint_names))


def departure_time(times, positions, threshold: float = 0.01) -> Optional[float]:
    """First time at which any joint leaves its first sample by more than ``threshold`` rad.

    Args:
        times: (N,) s; positions: (N, J) rad (one arm's joints).

    Returns:
        the time, or None if the joints never leave (use it per arm to measure start skew).
    """
    times = check_finite_array(times, "times", shape=(None,))
    positions = check_finite_array(positions, "positions", shape=(len(times), None))
    threshold = check_positive(threshold, "threshold")
    if len(times) == 0:
        return None
    moved = np.max(np.abs(positions - positions[0]), axis=1) > threshold
    idx = np.flatnonzero(moved)
    return float(times[idx[0]]) if idx.size else None
