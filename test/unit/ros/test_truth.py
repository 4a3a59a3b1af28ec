"""The sim's truth channel (dualgrasp.ros.truth, no master): messages round-trip through a
TruthBuffer, lookups interpolate at a stamp, the errors document is JSON."""
import json

import numpy as np
import pytest
import rospy
import tf2_ros

from dualgrasp.ros import truth as tr
from dualgrasp.sim import errors as se
from dualgrasp.transforms import make_transform


def pose(x):
    return make_transform(np.eye(3), [x, 0.2, -0.1])


def test_truth_message_round_trips_through_the_buffer():
    buf = tr.TruthBuffer(topic=None)
    for t, x in ((10.0, 0.5), (10.1, 0.6)):
        buf.feed(tr.truth_message({"left_gripper": pose(x), "left_hand_camera": pose(-x)}, rospy.Time.from_sec(t)))
    assert buf.received == 2
    T, stamp = buf.pose("left_gripper", rospy.Time.from_sec(10.05))
    np.testing.assert_allclose(T[:3, 3], [0.55, 0.2, -0.1], atol=1e-9)  # interpolated at the stamp
    T, stamp = buf.pose("left_hand_camera")
    assert stamp.to_sec() == pytest.approx(10.1) and T[0, 3] == pytest.approx(-0.6)
    with pytest.raises(tf2_ros.LookupException):
        buf.pose("right_gripper")


def test_poses_of_several_frames_are_of_one_tick():
    buf = tr.TruthBuffer(topic=None)
    buf.feed(tr.truth_message({"left_gripper": pose(0.5), "right_gripper": pose(-0.5)}, rospy.Time.from_sec(10.0)))
    # a backlog fed between two lookups: the left gripper's transform of the next ticks is in,
    # the right's not yet (a message is added one transform at a time)
    for t, x in ((10.1, 0.6), (10.2, 0.7), (10.3, 0.8)):
        buf.buffer.set_transform(tr.truth_message({"left_gripper": pose(x)}, rospy.Time.from_sec(t)).transforms[0],
                                 tr.TRUTH_AUTHORITY)
    poses, stamp = buf.poses(["left_gripper", "right_gripper"])
    assert stamp.to_sec() == pytest.approx(10.0)   # the latest tick both have
    assert poses["left_gripper"][0, 3] == pytest.approx(0.5) and poses["right_gripper"][0, 3] == pytest.approx(-0.5)
    poses, _ = buf.poses(["left_gripper"], rospy.Time.from_sec(10.25))
    assert poses["left_gripper"][0, 3] == pytest.approx(0.75)   # at a stamp: interpolated
    with pytest.raises(tf2_ros.LookupException):
        buf.poses(["left_gripper", "left_hand_camera"])


def test_errors_message_is_the_sample_as_json():
    profile = se.load_profile("baxter")
    sample = se.sample_robot_errors(profile)
    doc = json.loads(tr.errors_message(profile, sample).data)
    assert doc["profile"] == "baxter" and doc["seed"] == 0 and doc["sample"] == sample.to_dict()
    clock = se.RobotClock.from_profile(profile, sample, t0=12.5)
    doc = json.loads(tr.errors_message(profile, sample, clock).data)
    assert doc["clock"] == {"offset_s": sample.clock_offset_s, "drift_ppm": 0.0,
                            "jitter_sd_s": profile.clock.jitter_sd_s, "t0_s": 12.5}
