"""The simulated workcell's truth channel for the robot: where the mock Baxter's grippers, hands and
hand cameras really are (issue 15).

With an error profile (:mod:`dualgrasp.sim.errors`) the true arm geometry differs from the URDF on
``/robot_description``, so ``/tf`` (robot_state_publisher: URDF + reported joint angles) shows the
poses the controllers and perception believe, not the real ones. The mock publishes the real ones
on :data:`TRUTH_TOPIC` only: ``tf2_msgs/TFMessage``, one ``base -> frame`` transform per frame of
:data:`dualgrasp.sim.mock_robot.TRUTH_FRAMES`, stamped with the workstation's (the true) clock at
the moment the pose held, every cycle of the mock (100 Hz). The sampled errors themselves (mount,
joint-zero and camera offsets, clock offset, camera latency) are latched as JSON on
:data:`ERRORS_TOPIC`.

Only the simulation (world/judge, renderer, test harnesses) may read these; controllers and
perception must not. :class:`TruthBuffer` gives them as a tf2 buffer of their own (so a consumer
swaps ``tf_buffer.lookup_transform`` for ``truth.lookup_transform`` and keeps interpolation at a
stamp), :func:`truth_message` builds the message.
"""
from __future__ import annotations

import json
from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped
from scipy.spatial.transform import Rotation
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from dualgrasp.robot.messages import matrix_from_transform

__all__ = ["TRUTH_TOPIC", "ERRORS_TOPIC", "TRUTH_AUTHORITY", "truth_message", "errors_message", "TruthBuffer"]

#: true base -> frame poses of the robot (tf2_msgs/TFMessage), relative name
TRUTH_TOPIC = "dualgrasp/sim/robot_truth"
#: the sampled errors of the simulated robot (std_msgs/String, JSON, latched), relative name
ERRORS_TOPIC = "dualgrasp/sim/robot_errors"
TRUTH_AUTHORITY = "mock_baxter_truth"


def truth_message(poses: Mapping[str, np.ndarray], stamp, base: str = "base") -> TFMessage:
    """A TFMessage of ``base -> frame`` transforms from {frame: T_base_frame (4, 4)} (rigid
    transforms from forward kinematics: not re-validated, this runs at 100 Hz)."""
    msg = TFMessage()
    quats = Rotation.from_matrix(np.array([T[:3, :3] for T in poses.values()])).as_quat() if poses else []
    for (frame, T), q in zip(poses.items(), quats):
        t = TransformStamped()
        t.header.frame_id, t.header.stamp, t.child_frame_id = base, stamp, frame
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (float(v) for v in T[:3, 3])
        t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w = (
            float(v) for v in q)
        msg.transforms.append(t)
    return msg


def errors_message(profile, sample, clock=None) -> String:
    """The JSON document of :data:`ERRORS_TOPIC`: profile name and file, seed, the sample and the
    robot clock's parameters (``clock``: offset_s, drift_ppm, jitter_sd_s, t0_s, so that a renderer
    can stamp images with the same clock)."""
    doc = {"profile": profile.name, "source": profile.source, "seed": sample.seed, "sample": sample.to_dict()}
    if clock is not None:
        doc["clock"] = {"offset_s": clock.offset_s, "drift_ppm": clock.drift_ppm, "jitter_sd_s": clock.jitter_sd_s,
                        "t0_s": clock.t0}
    return String(json.dumps(doc))


class TruthBuffer:
    """True robot frames from :data:`TRUTH_TOPIC` in a tf2 buffer of their own.

    Args:
        topic: the truth topic (relative names resolve in the node's namespace); None: no
            subscription (feed messages with :meth:`feed`, e.g. from a bag or a test).
        cache_time: seconds of history kept (for lookups at an image's stamp).
    """

    def __init__(self, topic: Optional[str] = TRUTH_TOPIC, cache_time: float = 10.0):
        # debug=False: no ~tf2_frames service (the node's /tf buffer may already offer one)
        self.buffer = tf2_ros.Buffer(cache_time=rospy.Duration(cache_time), debug=False)
        self.received = 0
        # a deep queue: on simulated time the truth may arrive much faster than 100 Hz of wall time
        self._sub = None if topic is None else rospy.Subscriber(topic, TFMessage, self.feed, queue_size=200,
                                                                tcp_nodelay=True)

    def feed(self, msg: TFMessage) -> None:
        """Add one truth message's transforms."""
        for t in msg.transforms:
            self.buffer.set_transform(t, TRUTH_AUTHORITY)
        self.received += 1

    def lookup_transform(self, target: str, source: str, stamp, timeout=rospy.Duration(0)):
        """As ``tf2_ros.Buffer.lookup_transform`` (TransformStamped), on the true frames."""
        return self.buffer.lookup_transform(target, source, stamp, timeout)

    def poses(self, frames: Sequence[str], stamp=None, base: str = "base") -> Tuple[Dict[str, np.ndarray], rospy.Time]:
        """({frame: true T_base_frame (4, 4)}, their one stamp) at ``stamp`` (default: the latest
        time every one of ``frames`` has). One robot tick for all: a reader that looked each frame
        up at its own latest could mix ticks far apart, since this buffer's subscriber may feed a
        backlog of messages between two lookups of a starved reader (at the holding speed 0.3 s
        between the two grippers' poses are 10 mm of a squeeze that never happened).

        Raises:
            tf2_ros.LookupException, ConnectivityException, ExtrapolationException: not available.
        """
        if stamp is None:
            stamp = min(self.buffer.lookup_transform(base, f, rospy.Time(0)).header.stamp for f in frames)
        return {f: matrix_from_transform(self.buffer.lookup_transform(base, f, stamp)) for f in frames}, stamp

    def pose(self, frame: str, stamp=None, base: str = "base",
             timeout: Optional[rospy.Duration] = None) -> Tuple[np.ndarray, rospy.Time]:
        """(true T_base_frame (4, 4), its stamp) at ``stamp`` (default: the latest).

        Raises:
            tf2_ros.LookupException, ConnectivityException, ExtrapolationException: not available.
        """
        tf = self.buffer.lookup_transform(base, frame, stamp if stamp is not None else rospy.Time(0),
                                          timeout if timeout is not None else rospy.Duration(0))
        return matrix_from_transform(tf), tf.header.stamp
