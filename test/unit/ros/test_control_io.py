"""M1/M2 conversions of dualgrasp.ros.control_io (no master): the service's failure constants
mirror dualgrasp.control.outcomes.Failure, and requests and replies survive the round trip."""
import types

import numpy as np
import pytest
import rospy

from dualgrasp.control import sync
from dualgrasp.control.dual_arm import MotionReply, MotionRequest
from dualgrasp.control.outcomes import PHASE_FAILURES, Failure
from dualgrasp.errors import Aborted, RobotFault
from dualgrasp.ros import control_io as io
from dualgrasp.srv import ExecuteArmMotionRequest, ExecuteArmMotionResponse

NAMES = [f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]


def test_failure_constants_of_the_service_mirror_the_enum():
    constants = {k[len("FAILURE_"):]: getattr(ExecuteArmMotionResponse, k) for k in dir(ExecuteArmMotionResponse)
                 if k.startswith("FAILURE_")}
    assert constants == {f.name: int(f) for f in (Failure.NONE,) + PHASE_FAILURES}


@pytest.mark.parametrize("mode", sync.SYNC_MODES)
def test_motion_request_round_trip(mode):
    times = np.array([0.0, 0.25, 0.5])
    positions = np.arange(21, dtype=float).reshape(3, 7) / 10.0
    req = MotionRequest(7, "lift", mode, NAMES, times, positions, "close", start_time=1234.5, delay=0.3)
    msg = io.motion_request_msg(req)
    assert isinstance(msg, ExecuteArmMotionRequest)
    assert msg.sync_mode == (ExecuteArmMotionRequest.SYNC_STAMP if mode == sync.SYNC_STAMP
                             else ExecuteArmMotionRequest.SYNC_DELAY)
    back = io.motion_request_from_msg(msg)
    assert (back.sequence, back.phase, back.sync_mode, back.gripper_command) == (7, "lift", mode, "close")
    assert back.joint_names == NAMES and back.delay == 0.3
    assert back.start_time == pytest.approx(1234.5, abs=1e-9)  # ROS time: ns resolution
    np.testing.assert_allclose(back.times, times, atol=1e-9)
    np.testing.assert_allclose(back.positions, positions, atol=0)


def test_unknown_sync_mode_code_stays_a_number():
    msg = ExecuteArmMotionRequest(sync_mode=7)
    req = io.motion_request_from_msg(msg)
    assert req.sync_mode == 7 and np.shape(req.positions) == (0, 7)


def test_motion_reply_round_trip():
    reply = MotionReply(False, "right gripper missed the object (closed on nothing)", Failure.GRIPPER_MISSED,
                        start_stamp=100.25, end_stamp=None, final_joint_error=0.004)
    msg = io.motion_reply_msg(reply)
    assert msg.failure == ExecuteArmMotionResponse.FAILURE_GRIPPER_MISSED and msg.end_stamp == rospy.Time(0)
    back = io.motion_reply_from_msg(msg)
    assert back.failure == Failure.GRIPPER_MISSED and back.message == reply.message and not back.success
    assert back.start_stamp == pytest.approx(100.25, abs=1e-9) and back.end_stamp is None
    assert back.final_joint_error == 0.004
    msg.failure = 99  # a newer auxiliary's kind
    assert io.motion_reply_from_msg(msg).failure == Failure.AUX_FAILED


def test_trajectory_msg():
    msg = io.trajectory_msg(NAMES, [0.0, 0.5], np.zeros((2, 7)))
    assert msg.joint_names == NAMES and [p.time_from_start.to_sec() for p in msg.points] == [0.0, 0.5]


class _Limb:
    side = "left"

    def __init__(self, error=None):
        self.error = error
        self.calls = []

    def stream_trajectory(self, times, positions, start_stamp, **kwargs):
        self.calls.append(start_stamp)
        self.kwargs = kwargs
        if self.error is not None:
            raise self.error
        return start_stamp, start_stamp + rospy.Duration(0.5)

    def joint_names(self):
        return NAMES


def test_seconds_limb_converts_times_and_errors():
    limb = io.SecondsLimb(_Limb())
    first, last = limb.stream_trajectory([0.0, 0.5], np.zeros((2, 7)), 50.25)
    assert limb.calls == [rospy.Time.from_sec(50.25)] and (first, last) == pytest.approx((50.25, 50.75))
    assert limb.side == "left" and limb.joint_names() == NAMES  # everything else is the limb's
    with pytest.raises(Aborted) as err:
        io.SecondsLimb(_Limb(Aborted("left trajectory aborted", start=rospy.Time.from_sec(3.5)))).stream_trajectory(
            [0.0], np.zeros((1, 7)), 1.0)
    assert err.value.start == pytest.approx(3.5) and err.value.end is None
    with pytest.raises(RobotFault, match="publisher closed"):
        io.SecondsLimb(_Limb(rospy.ROSException("publisher closed"))).stream_trajectory([0.0], np.zeros((1, 7)), 1.0)


class _Pacer:
    def __init__(self):
        self.phases = []

    def phase(self, sequence):
        self.phases.append(sequence)
        return types.SimpleNamespace(sequence=sequence, held_back=0.0)


def test_seconds_limb_paces_only_the_streams_that_ask_with_a_pacer():
    pacer = _Pacer()
    limb = io.SecondsLimb(_Limb(), max_gap=0.2, pacer=pacer)
    limb.stream_trajectory([0.0, 0.5], np.zeros((2, 7)), 1.0)
    assert limb._limb.kwargs == {"max_gap": 0.2} and pacer.phases == []
    limb.stream_trajectory([0.0, 0.5], np.zeros((2, 7)), 1.0, pace=12)
    assert limb._limb.kwargs["pace"].sequence == 12 and limb._limb.kwargs["max_gap"] == 0.2 and pacer.phases == [12]
    unpaced = io.SecondsLimb(_Limb())  # no pacer (pacing off, or simulated time): the clock
    unpaced.stream_trajectory([0.0, 0.5], np.zeros((2, 7)), 1.0, pace=12)
    assert unpaced._limb.kwargs == {}


def test_motion_request_round_trip_with_the_hold_reference():
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = [0.01, -0.30, 0.002]
    req = MotionRequest(8, "place", sync.SYNC_STAMP, NAMES, [0.0, 0.5], np.zeros((2, 7)), holding=True,
                        hold_reference=T)
    msg = io.motion_request_msg(req)
    assert msg.holding
    back = io.motion_request_from_msg(msg)
    assert back.holding
    np.testing.assert_allclose(back.hold_reference, T, atol=1e-12)
    plain = io.motion_request_from_msg(io.motion_request_msg(MotionRequest(9, "approach", sync.SYNC_STAMP, NAMES,
                                                                           [0.0], np.zeros((1, 7)))))
    assert not plain.holding and plain.hold_reference is None
    # holding without a reference (nothing to watch against) goes out as not holding
    assert not io.motion_request_msg(MotionRequest(10, "lift", sync.SYNC_STAMP, NAMES, [0.0], np.zeros((1, 7)),
                                                   holding=True)).holding


def test_heartbeat_status_round_trip():
    from dualgrasp.control.safety import ControllerStatus

    status = ControllerStatus("lift", 41, True)
    msg = io.heartbeat_msg("main", 7, status, rospy.Time(12))
    assert (msg.node, msg.count, msg.header.stamp) == ("main", 7, rospy.Time(12))
    assert io.status_from_heartbeat(msg) == status
    busy = ControllerStatus("release", 42, False, task="grasp", peer_lost="the main controller fell silent")
    msg = io.heartbeat_msg("aux", 8, busy, rospy.Time(13))
    assert (msg.task, msg.peer_lost) == ("grasp", "the main controller fell silent")
    assert io.status_from_heartbeat(msg) == busy


def test_robot_state_watch():
    from baxter_core_msgs.msg import AssemblyState

    class Enable:
        state_msg = AssemblyState(enabled=True)

        def state(self):
            return self.state_msg

    enable = Enable()
    watch = io.RobotStateWatch(enable)
    assert watch() is None
    enable.state_msg = AssemblyState(enabled=False, stopped=True, estop_button=1, estop_source=1)
    assert watch().kind == Failure.ESTOP


# ------------------------------------------------------------------------------ verification (issue 16)
def test_readings_from_a_verify_markers_response():
    from geometry_msgs.msg import Point

    from dualgrasp.control.verification import VerificationError
    from dualgrasp.ros.control_io import readings_from_response
    from dualgrasp.srv import VerifyMarkersResponse

    resp = VerifyMarkersResponse(success=True, message="ok", marker_ids=[3, 7],
                                 positions=[Point(0.7, 0.1, -0.06), Point(0.7, -0.2, -0.06)],
                                 spreads=[0.0004, 0.0006], frames=[5, 5])
    readings = readings_from_response(resp)
    assert sorted(readings) == [3, 7]
    np.testing.assert_allclose(readings[7].position, [0.7, -0.2, -0.06])
    assert readings[3].spread == 0.0004 and readings[3].frames == 5 and readings[3].id == 3
    resp.success, resp.message = False, "markers not located in 5 frames within 5 s (id 3: 5/5, id 7: 0/5)"
    with pytest.raises(VerificationError, match="id 7: 0/5"):
        readings_from_response(resp)
