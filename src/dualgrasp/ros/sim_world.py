"""ROS adapter of the simulated workcell's world (scripts/sim_world_node).

Holds a scene (dualgrasp.sim.scene) and runs, on ROS time (:class:`~dualgrasp.sim.world_timing.WorldSchedule`):

- the grasp physics of dualgrasp.sim.world at ``physics_rate`` from the grippers' TRUE poses (the
  mock's truth channel, :class:`~dualgrasp.ros.truth.TruthBuffer`: the real robot, not the URDF
  the controllers believe) and their states, with the error profile's compliance and pad shifts
  (:class:`~dualgrasp.sim.errors.WorldErrors`); it tells the mock Baxter when a rib is between a
  gripper's fingers (so its fingers stop on it and report gripping);
- the TRUE left hand camera (dualgrasp.sim.render, TRUE calibration): at each capture it renders
  the camera at its true pose on the true hand (true kinematics with the sampled camera
  extrinsic error, moved by a held bar's compliance) with the objects at their current poses;
  the image is stamped with the robot's clock at the capture (offset, drift, jitter of the mock's
  robot_errors document) and published the sampled camera latency later, once /tf has the
  (nominal) camera pose at that stamp (which is what perception looks up). A scene's gripper
  markers (the arm alignment tag) are drawn on the TRUE grippers at the capture (moved by a held
  bar's compliance as the camera is); a frame whose gripper truth is missing is rendered without
  them. A scene's operator
  hand (Table 2) is in the frames until a reaction time after the camera first moves
  (dualgrasp.sim.operator: the operator steps back when the robot moves).

On the lockstep clock (launch/sim.launch) the node is an actor: it acts at exactly the ticks its
schedule names, on the true poses of the tick before (the mock publishes a tick's truth while
acting at it: reading the previous tick's lets the two work side by side; the physics and the
capture are then of that tick, and the image is stamped at it), renders a frame while time moves
on during the camera latency, and its images and finger widths are counted streams
(dualgrasp.sim.lockstep).
Parameters: :class:`dualgrasp.sim.node_params.SimWorldParams` (``~``).

Publishes:
  cameras/left_hand_camera/image (sensor_msgs/Image bgr8), .../camera_info (NOMINAL calibration)
  dualgrasp/sim/truth (geometry_msgs/PoseArray, latched): T_base_object of each bar (scene order)
  dualgrasp/sim/truth_json (std_msgs/String, latched): dualgrasp.sim.truth.truth_document. For
      judging only: nothing in the pipeline may read these.
  dualgrasp/sim/visualization (visualization_msgs/MarkerArray, latched): dualgrasp.sim.visual boxes
      (the true table and bars, for rviz beside the estimated targets).
  <mock_ns>/<side>_gripper_object_width (std_msgs/Float64): rib thickness between the fingers
      [m], 0 = none (the mock Baxter's world input), sent when it changes.
Subscribes: robot/end_effector/<side>_gripper/state (baxter_core_msgs/EndEffectorState), the truth
  channel (dualgrasp/sim/robot_truth, dualgrasp/sim/robot_errors), /tf (the image gate, the camera
  height for ``table_below_camera``),
  <mock_ns>/camera_state (std_msgs/String, the mock's real_robot profile): once it arrives, the
  hand camera streams only while the mock reports left_hand_camera open, at the opened resolution
  (a centred window of the sensor), as the real camera does after cameras/open.
Services (std_srvs/Trigger):
  dualgrasp/sim/reset: re-reads the scene params (see SimWorldParams), puts every bar back on the
      table, clears the trial record and restarts the camera's frames; message = JSON {scene,
      object_poses: name -> [x, y, yaw], stamp: ROS time of the reset [s]} (the stamp lets a
      harness wait for perception output computed after the reset).
  dualgrasp/sim/judge: the judge's verdict (JSON in ``message``; success = RS).
"""
from __future__ import annotations

import dataclasses
import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import rospy
import tf2_ros
from baxter_core_msgs.msg import EndEffectorState
from geometry_msgs.msg import PoseArray
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger, TriggerResponse
from visualization_msgs.msg import Marker, MarkerArray

from dualgrasp.errors import ConfigError
from dualgrasp.perception.camera import SensorWindow
from dualgrasp.robot.messages import pose_msg
from dualgrasp.robot.sim_time import lockstep, wait_for_clock
from dualgrasp.robot.spec import HAND_CAMERA, SIDES, gripper_namespace, hand_camera_image_topic, hand_camera_info_topic
from dualgrasp.ros.bagio import camera_messages
from dualgrasp.ros.mock_habits import CAMERA_STATE_TOPIC, camera_state_open
from dualgrasp.ros.truth import ERRORS_TOPIC, TruthBuffer
from dualgrasp.sim import world as wd
from dualgrasp.sim.errors import WorldErrors, load_profile
from dualgrasp.sim.lockstep import LockstepConfig
from dualgrasp.sim.node_params import SimWorldParams
from dualgrasp.sim.operator import OperatorHand
from dualgrasp.sim.render import SceneRenderer
from dualgrasp.sim.scene import load_scene
from dualgrasp.sim.truth import reset_summary, truth_document
from dualgrasp.sim.visual import scene_boxes
from dualgrasp.sim.world_timing import (TWIST_INTERVAL_S, RenderRequest, WorldSchedule, camera_clock, camera_twist,
                                        gripper_marker_frames, gripper_render_poses, render_frame)

__all__ = ["SimWorldNode", "box_markers", "world_profile"]

WARN_PERIOD_S = 5.0
TRUTH_PERIOD_S = 0.1     # latched truth re-sent at most this often while objects move
ERRORS_DOC_TIMEOUT_S = 60.0  # wall: the mock announces its errors when it is up
POLL_S = 0.001           # wall: polling period of the truth and /tf waits
_TF_ERRORS = (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException, ValueError)


def box_markers(boxes, header) -> MarkerArray:
    """rviz CUBE markers of dualgrasp.sim.visual boxes."""
    out = MarkerArray()
    for b in boxes:
        m = Marker(header=header, ns=b.ns, id=b.id, type=Marker.CUBE, action=Marker.ADD)
        m.pose = pose_msg(b.center, b.orientation_xyzw)
        m.scale.x, m.scale.y, m.scale.z = b.size
        m.color.r, m.color.g, m.color.b, m.color.a = b.rgba
        out.markers.append(m)
    return out


def world_profile(params: SimWorldParams, doc):
    """The error profile of the world: the one the mock announced (``doc``: its robot_errors
    document, or None), or the params' (which must then be the mock's).

    Raises:
        ConfigError: the params name another profile or seed than the mock runs, or a bad profile.
    """
    seed = None if params.errors_seed < 0 else params.errors_seed
    if doc is None:
        return load_profile(params.errors or "ideal", seed)
    profile = load_profile(params.errors or doc["source"], seed if seed is not None else int(doc["seed"]))
    if (profile.name, profile.seed) != (doc["profile"], int(doc["seed"])):
        raise ConfigError(f"errors {profile.name!r} seed {profile.seed} differ from the mock Baxter's "
                          f"({doc['profile']!r} seed {doc['seed']}): give both the same (launch/sim.launch errors, "
                          f"errors_seed)", key="errors")
    return profile


class SimWorldNode:
    """The world node (see the module docstring); raises ConfigError/ValueError on bad params or scene."""

    def __init__(self):
        self.params = self._read_params()
        p = self.params
        self.geometry = p.geometry()
        self.tolerances = p.grasp_tolerances()
        self.lock = threading.RLock()
        self.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.truth = TruthBuffer()
        self.lockstep = lockstep()
        # on the lockstep clock the world acts on the truth of the tick before (see the docstring)
        self.truth_delay = float(rospy.get_param("/sim_clock/step", LockstepConfig.step)) if self.lockstep.enabled \
            else 0.0
        self.gripper_state = {s: None for s in SIDES}
        self.frame_index = 0
        self.scene_key = None
        self.scene = self.renderer = self.world = None
        self.operator = None   # the Table 2 operator's hand (OperatorHand) of a scene with one
        self._last_truth = (None, 0.0)
        self._widths = {s: None for s in SIDES}
        self._render_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="render")

        self.errors_doc = self._robot_errors()
        self.profile = world_profile(p, self.errors_doc)
        self.world_errors = WorldErrors.from_profile(self.profile)
        self.image_clock = camera_clock(self.errors_doc, self.profile.seed)
        self.latency = float((self.errors_doc or {}).get("sample", {}).get("camera_latency_s", 0.0))

        self.image_topic, self.info_topic = hand_camera_image_topic(), hand_camera_info_topic()
        self.pub_image = rospy.Publisher(self.image_topic, Image, queue_size=1)
        self.pub_info = rospy.Publisher(self.info_topic, CameraInfo, queue_size=1)
        self.pub_truth = rospy.Publisher("dualgrasp/sim/truth", PoseArray, queue_size=1, latch=True)
        self.pub_truth_json = rospy.Publisher("dualgrasp/sim/truth_json", String, queue_size=1, latch=True)
        self.pub_viz = rospy.Publisher("dualgrasp/sim/visualization", MarkerArray, queue_size=1, latch=True)
        mock_ns = p.mock_ns.rstrip("/")
        self.width_topics = {s: f"{mock_ns}/{s}_gripper_object_width" for s in SIDES}
        self.pub_width = {s: rospy.Publisher(self.width_topics[s], Float64, queue_size=10) for s in SIDES}
        wait_for_clock()
        self._load(p)  # raises on a bad scene: the node must not run on one
        for s in SIDES:
            rospy.Subscriber(gripper_namespace(s) + "state", EndEffectorState, self.on_gripper_state, s,
                             queue_size=1)
        self.camera_rate = p.camera_rate or self.scene.camera.rate
        self.schedule = WorldSchedule(1.0 / p.physics_rate, 1.0 / self.camera_rate, self.latency, rospy.get_time(),
                                      delay=self.truth_delay)
        self._camera_state = None  # the mock's camera state: None = no camera services (always stream)
        rospy.Subscriber(f"{mock_ns}/{CAMERA_STATE_TOPIC}", String, self.on_camera_state, queue_size=1)
        rospy.Service("dualgrasp/sim/reset", Trigger, self.on_reset)
        rospy.Service("dualgrasp/sim/judge", Trigger, self.on_judge)
        self._thread = threading.Thread(target=self.run, name="sim_world", daemon=True)
        self._thread.start()
        rospy.loginfo("sim_world: scene %s, table z %.3f m, %d object(s), camera %.1f Hz (latency %.3f s), "
                      "physics %.0f Hz, errors %s seed %d%s", self.scene.name, self.scene.table.z,
                      len(self.scene.objects), self.camera_rate, self.latency, p.physics_rate, self.profile.name,
                      self.profile.seed, ", lockstep" if self.lockstep.enabled else "")

    # ------------------------------------------------------------------ scene
    @staticmethod
    def _read_params() -> SimWorldParams:
        return SimWorldParams.from_mapping(rospy.get_param("~", {}), source=f"~ ({rospy.get_name()})")

    def _robot_errors(self):
        """The mock's robot_errors document (latched), or None (warned) when none comes."""
        box = {}
        done = threading.Event()

        def on_doc(msg):
            box["doc"] = json.loads(msg.data)
            done.set()

        sub = rospy.Subscriber(ERRORS_TOPIC, String, on_doc, queue_size=1)
        if not done.wait(ERRORS_DOC_TIMEOUT_S):
            rospy.logwarn("sim_world: no %s from the mock Baxter within %.0f s: the world runs with ~errors "
                          "(%s) and an ideal camera clock", rospy.resolve_name(ERRORS_TOPIC), ERRORS_DOC_TIMEOUT_S,
                          self.params.errors or "ideal")
        sub.unregister()
        return box.get("doc")

    def _camera_z(self, params: SimWorldParams):
        """The TRUE camera's z in base [m] when the params need it, else None."""
        if params.table_below_camera is None:
            return None
        found = self._true_pose(params.camera_frame, None, wait=5.0)
        return None if found is None else float(found[2, 3])

    def _load(self, params: SimWorldParams) -> None:
        """(Re)load the scene of ``params``; rebuild the renderer only when the scene changed."""
        over = params.scene_overrides(self._camera_z(params))
        camera_over = self.profile.camera.scene_overrides()   # the error profile's true camera
        if camera_over:
            over["camera"] = {**over.get("camera", {}), **camera_over}
        key = (params.scene, params.variant or None, json.dumps(over, sort_keys=True))
        if key != self.scene_key:
            scene = load_scene(params.scene, variant=params.variant or None, overrides=over)
            renderer = SceneRenderer(scene, supersample=self.params.supersample)
            world = wd.World(scene, self.geometry, self.tolerances, errors=self.world_errors)
            with self.lock:
                self.scene, self.renderer, self.world, self.scene_key = scene, renderer, world, key
        with self.lock:
            self.world.reset(params.poses())
            self.camera_setup = self.scene.camera
            self.frame_index = 0
            # the operator points again (Table 2): the hand is in the frames until the robot moves
            hand = self.scene.hand
            self.operator = None if hand is None else OperatorHand(hand.withdraw, hand.withdraw_after_s)
            # auto-exposure starts each trial afresh (same seed, same gains: the trial repeats)
            self.renderer.exposure = self.renderer.exposure_state()
        self._publish_truth(force=True)
        self._publish_widths()

    # ------------------------------------------------------------------ inputs
    def on_gripper_state(self, msg, side):
        self.gripper_state[side] = msg

    def _true_pose(self, frame, t, wait: float):
        """True T_base_frame (4, 4) of one frame (:meth:`_true_poses`), or None (warned)."""
        found = self._true_poses([frame], t, wait)
        return None if found is None else found[frame]

    def _true_poses(self, frames, t, wait: float):
        """{frame: true T_base_frame (4, 4)} from the truth channel, all of one robot tick: at ROS
        time ``t`` [s] exactly (waiting up to ``wait`` wall seconds for the mock's message of that
        tick), or the latest tick they all have (``t`` None, or on the wall clock: then no older
        than ``max_tf_age``); None (warned) if none."""
        exact = t is not None and self.lockstep.enabled
        stamp = rospy.Time.from_sec(t) if exact else None
        deadline = time.monotonic() + wait
        while True:
            try:
                poses, got = self.truth.poses(frames, stamp)
                break
            except _TF_ERRORS + (tf2_ros.TransformException,) as exc:
                if time.monotonic() > deadline or rospy.is_shutdown():
                    rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: no true pose of %s%s: %s", ", ".join(frames),
                                           f" at {t:.3f}" if exact else "", exc)
                    return None
                time.sleep(POLL_S)
        if not exact and t is not None:
            age = t - got.to_sec()
            if age > self.params.max_tf_age:
                rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: the true pose of %s is %.2f s old",
                                       ", ".join(frames), age)
                return None
        return poses

    def _gripper_inputs(self, t):
        """{side: GripperInput} from the true poses at ``t`` and the gripper states, or None
        (warned) while one is missing."""
        inputs = {}
        # both grippers of one robot tick (the physics judges their relative pose)
        poses = self._true_poses([self.params.gripper_frames[s] for s in SIDES], t, self.params.truth_timeout)
        if poses is None:
            return None
        for s in SIDES:
            state = self.gripper_state[s]
            if state is None:
                rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: waiting for the %s gripper state", s)
                return None
            T = poses[self.params.gripper_frames[s]]
            try:
                inputs[s] = wd.GripperInput(T, wd.gap_from_position(state.position, self.geometry))
            except ValueError as exc:
                rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: bad %s gripper state: %s", s, exc)
                return None
        return inputs

    # ------------------------------------------------------------------ the loop
    def run(self):
        """Act at every time the schedule names (an actor of the lockstep clock)."""
        with self.lockstep.actor("step") as actor:
            t = rospy.get_time()
            while t is not None and not rospy.is_shutdown():
                try:
                    self.act(t)
                except Exception as exc:  # noqa: BLE001 (the world must keep running: log and go on)
                    rospy.logerr("sim_world: step at %.3f failed: %s: %s", t, type(exc).__name__, exc)
                with self.lock:
                    wake, produce = self.schedule.next_wake(), self.schedule.next_publication()
                t = actor.wait_until(wake, produce=produce)

    def act(self, t):
        with self.lock:
            due = self.schedule.due(t)
        if due.physics:
            self.on_physics(t - self.truth_delay)
        if due.capture is not None:
            self.capture(due.capture)
        for frame in due.publish:
            self.publish_frame(frame)

    def on_physics(self, t):
        inputs = self._gripper_inputs(t)
        if inputs is None:
            return
        try:
            with self.lock:
                events = self.world.step(t, inputs)
        except ValueError as exc:
            rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: physics step skipped: %s", exc)
            return
        for e in events:
            rospy.loginfo("sim_world: %s", e)
        self._publish_widths()
        self._publish_truth(force=bool(events))

    def on_camera_state(self, msg):
        try:
            self._camera_state = ("open", camera_state_open(msg.data, HAND_CAMERA))
        except ValueError as exc:
            rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: bad camera state: %s", exc)

    def _camera_gate(self) -> bool:
        """Whether the hand camera streams now: always without the mock's camera state; with it
        only while the hand camera is open, the renderer then windowed to the opened resolution."""
        if self._camera_state is None:
            return True
        size = self._camera_state[1]
        if size is None:
            return False
        with self.lock:
            windows = {(c.window.width, c.window.height) for c in (self.camera_setup, self.renderer.scene.camera)}
            if windows == {size}:
                return True
            sensor = self.scene.camera.window
            camera = dataclasses.replace(self.scene.camera, window=SensorWindow.centred(
                size[0], size[1], sensor.sensor_width, sensor.sensor_height))
            self.renderer = SceneRenderer(dataclasses.replace(self.scene, camera=camera),
                                          supersample=self.params.supersample)
            self.camera_setup = camera
        rospy.loginfo("sim_world: hand camera opened at %dx%d", *size)
        return True

    def capture(self, wake):
        """Render the true camera at ``t`` = ``wake`` - the truth delay; published at the wake (no
        latency) or ``latency`` after ``t``."""
        if not self._camera_gate():
            return
        t = wake - self.truth_delay
        T_cam = self._true_pose(self.params.camera_frame, t, self.params.truth_timeout)
        if T_cam is None:
            return
        marker_frames, T_grippers = self._true_marker_grippers(t)
        T_prev = self._previous_camera_pose(t) if self.profile.camera.motion_blur else None
        with self.lock:
            self.frame_index += 1
            correction = self.world.gripper_correction("left")
            extra = {} if T_prev is None else {
                "camera_twist": camera_twist(correction @ T_prev, correction @ T_cam, TWIST_INTERVAL_S)}
            if self.operator is not None:
                extra["hand"] = self._operator_hand_visible(t, correction @ T_cam)
            if T_grippers is not None:
                extra["gripper_poses"] = gripper_render_poses(
                    marker_frames, T_grippers, {s: self.world.gripper_correction(s) for s in marker_frames})
            request = RenderRequest(correction @ T_cam, self.world.object_poses(), self.frame_index, t,
                                    self.image_clock.stamp(t), extra)
            renderer, camera = self.renderer, self.camera_setup
        job = self._render_pool.submit(render_frame, renderer, request)
        frame = (request, camera, job)
        with self.lock:
            now = self.schedule.publication_time(wake) <= wake
            if not now:
                self.schedule.publish_later(wake, frame)
        if now:
            self.publish_frame(frame)

    def _true_marker_grippers(self, t):
        """({side: truth frame}, {frame: true T_base_frame} or None) of the grippers that carry
        the scene's gripper markers, at the camera's tick ``t`` (already in the truth buffer: no
        wait; on the wall clock the latest tick). None (warned, throttled) when missing: the
        frame is then rendered without those markers rather than dropped."""
        frames = gripper_marker_frames(self.scene, self.params.gripper_frames)
        if not frames:
            return frames, None
        poses = self._true_poses(list(frames.values()), t, wait=0.0)
        if poses is None:
            rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: frame at %.3f rendered without the markers on the "
                                   "%s gripper(s) (no true pose)", t, ", ".join(frames))
        return frames, poses

    def _operator_hand_visible(self, t, T_cam) -> bool:
        """Whether the operator's hand is in the frame captured at ``t`` (dualgrasp.sim.operator);
        logs the withdrawal once. Called under the lock."""
        was = self.operator.motion_onset
        visible = self.operator.visible(t, T_cam)
        if was is None and self.operator.motion_onset is not None:
            rospy.loginfo("sim_world: the robot moves (t = %.2f s): the operator's hand leaves the view in %.2f s",
                          self.operator.motion_onset, self.operator.withdraw_after_s)
        return visible

    def _previous_camera_pose(self, t):
        """The true camera pose TWIST_INTERVAL_S before ``t`` (the motion blur's velocity), or None
        when the truth does not reach back that far (a still camera)."""
        try:
            T, _ = self.truth.pose(self.params.camera_frame, rospy.Time.from_sec(t - TWIST_INTERVAL_S))
            return T
        except _TF_ERRORS + (tf2_ros.TransformException,):
            return None

    def publish_frame(self, frame):
        request, camera, job = frame
        try:
            img = job.result()
        except ValueError as exc:
            rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: render failed: %s", exc)
            return
        stamp = rospy.Time.from_sec(request.stamp)
        self._wait_for_tf(stamp)
        msg, info = camera_messages(camera, img, stamp, seq=request.frame_index, frame_id=self.params.camera_frame)
        self.pub_image.publish(msg)
        self.pub_info.publish(info)
        self.lockstep.produced(self.image_topic, self.pub_image)

    def _wait_for_tf(self, stamp) -> bool:
        """Wait (wall) until /tf has the camera's pose at ``stamp``: perception looks it up there."""
        base, frame = self.params.base_frame, self.params.camera_frame
        deadline = time.monotonic() + self.params.tf_timeout
        while not self.tf_buffer.can_transform(base, frame, stamp):
            if time.monotonic() > deadline or rospy.is_shutdown():
                rospy.logwarn_throttle(WARN_PERIOD_S, "sim_world: /tf has no %s -> %s at the image stamp %.3f: "
                                       "image sent anyway", base, frame, stamp.to_sec())
                return False
            time.sleep(POLL_S)
        return True

    # ------------------------------------------------------------------ services
    def on_reset(self, _req):
        try:
            self._load(self._read_params())
        except ValueError as exc:  # ConfigError included: a bad param or scene refuses the reset
            return TriggerResponse(success=False, message=f"reset refused: {exc}")
        now = rospy.get_time()
        with self.lock:
            poses = reset_summary(self.world)
            self.schedule.reset(now)
        rospy.loginfo("sim_world: reset (%s): %s", self.scene.name, poses)
        return TriggerResponse(success=True, message=json.dumps({"scene": self.scene.name, "object_poses": poses,
                                                                 "stamp": now}))

    def on_judge(self, _req):
        with self.lock:
            try:
                params = self._read_params()  # ~place_offset and ~judge_object as they are now
                verdict = self.world.judge_place(params.place_offset, params.judge_object or None)
            except ValueError as exc:
                return TriggerResponse(success=False, message=json.dumps({"error": str(exc)}))
        d = verdict.to_dict()
        d["scene"] = self.scene.name
        d["errors"] = {"profile": self.profile.name, "seed": self.profile.seed}
        return TriggerResponse(success=verdict.rs, message=json.dumps(d))

    # ------------------------------------------------------------------ outputs
    def _publish_widths(self):
        with self.lock:
            widths = {s: self.world.width_between_fingers(s) for s in SIDES}
        for s, w in widths.items():
            if w != self._widths[s]:
                self.pub_width[s].publish(Float64(w))
                self.lockstep.produced(self.width_topics[s], self.pub_width[s])
                self._widths[s] = w

    def _publish_truth(self, force=False):
        now = rospy.get_time()
        with self.lock:
            poses = self.world.object_poses()
            key = tuple((n, T.round(6).tobytes()) for n, T in poses.items())
            if not force and (key == self._last_truth[0] or now - self._last_truth[1] < TRUTH_PERIOD_S):
                return
            self._last_truth = (key, now)
            doc = truth_document(self.scene, self.world, self.renderer.hand_truth)
            boxes = scene_boxes(self.scene, poses)
        msg = PoseArray()
        msg.header.stamp = rospy.Time.now()
        msg.header.frame_id = self.params.base_frame
        for T in poses.values():
            msg.poses.append(pose_msg(T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat()))
        self.pub_truth.publish(msg)
        self.pub_truth_json.publish(String(json.dumps(doc)))
        self.pub_viz.publish(box_markers(boxes, msg.header))
