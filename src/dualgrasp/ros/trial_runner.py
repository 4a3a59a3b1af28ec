"""rospy client that runs the protocol's trials (dualgrasp.sim.trials) on a running simulated workcell.

The workcell is launch/sim.launch (sim_world, perception, controllers, mock Baxter). Per trial:

1. the arms are at the start pose (``/dualgrasp/release``, then ``/dualgrasp/move_to_start``
   after a failed trial);
2. the world is reset to the trial's scene, table distance, lighting and object poses
   (``/sim_world/*`` params, then ``/dualgrasp/sim/reset``, which returns its ROS stamp);
3. first trial of a set of ten: ``/dualgrasp/acquire_depth`` (paper: depth acquired once per set,
   reused for the other nine), with the depth model of the trial's lighting (``depth_models``);
4. wait for fresh targets: ``window`` messages on ``/dualgrasp/targets`` stamped after the reset
   (the localizer averages positions over its last ``position_window`` frames, so older frames
   would still hold the previous pose);
5. read the truth (``/dualgrasp/sim/truth_json`` and the mock's true camera pose on
   ``dualgrasp/sim/robot_truth``: judging only) for the grasp-point errors and the true depth;
6. send the ``/dualgrasp/grasp`` goal (auto-select) and wait for its result;
7. read the judge's verdict (``/dualgrasp/sim/judge``), with the truth-based grasp errors (where
   each TRUE gripper tip was on its rib when it clamped).

Every wait has a timeout on the wall clock (a guard against a hang; on simulated time the trial's
own timeouts are the controllers'), except the grasp's result, the fresh targets and marker frames
after a reset, and the service calls: those run on the workcell's clock with a wall backstop, so
that a machine loaded by workcells side by side slows a trial without failing it; a trial that
times out is recorded as failed with the reason.
The record holds the trial's wall time and its simulated time (ROS time; equal on the wall clock).
Frames: ``base``; units: metres, radians, seconds.
"""
from __future__ import annotations

import json
import math
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import actionlib
import numpy as np
import rosgraph
import rospy
import tf2_ros
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import Vector3
from std_msgs.msg import String
from std_srvs.srv import Trigger

from dualgrasp.errors import Shutdown, WaitTimeout
from dualgrasp.msg import GraspObjectAction, GraspObjectGoal, GraspTargetArray, MarkerDetectionArray
from dualgrasp.resources import package_file
from dualgrasp.robot.sim_time import clock_s, sleep_s
from dualgrasp.ros.control_io import RosClock
from dualgrasp.ros.truth import TruthBuffer
from dualgrasp.transforms import wrap_angle
from dualgrasp.sim.trials import Trial, TrialRecord
from dualgrasp.sim.workcell import Workcell, master_uri
from dualgrasp.sim.node_params import shipped_place_offset
from dualgrasp.waiting import wait_for

__all__ = ["RunnerTimeouts", "WorkcellClient", "grasp_point_errors", "marker_pairing_correct", "open_workcell",
           "connect_client", "record_true_grip", "MASTER_TIMEOUT_S"]

MASTER_TIMEOUT_S = 60.0  # a workcell's roslaunch has its master up
_TERMINAL_GOAL_STATES = (GoalStatus.PREEMPTED, GoalStatus.SUCCEEDED, GoalStatus.ABORTED, GoalStatus.REJECTED,
                         GoalStatus.RECALLED, GoalStatus.LOST)
#: waits on the workcell's clock (simulated time in the lockstep workcell), with the wall backstop
_ON_WORKCELL_CLOCK = {"clock": clock_s, "sleep": sleep_s}
RESULT_AFTER_STATUS_S = 5.0  # the grasp's result arrives within this of its final status [s of the workcell]
_GOAL_STATE_NAMES = {getattr(GoalStatus, n): n for n in ("PENDING", "ACTIVE", "PREEMPTED", "SUCCEEDED", "ABORTED",
                                                         "REJECTED", "PREEMPTING", "RECALLING", "RECALLED", "LOST")}

#: object displacement grasp -> place [m]: config/grasp.yaml's plan.place_offset (the world judges with it too)
PLACE_OFFSET = tuple(float(v) for v in shipped_place_offset())


@dataclass
class RunnerTimeouts:
    """Timeouts of the waits of one trial [s] (wall clock)."""

    services: float = 60.0      # workcell services and action server up
    reset: float = 15.0         # /dualgrasp/sim/reset answers
    acquire: float = 25.0       # /dualgrasp/acquire_depth answers
    targets: float = 30.0       # fresh targets after a reset
    # a hand selection (Eq. 11) appears in the targets: 3 hand frames after the hand appears, ~0.6 s
    # median and 1.5 s at worst at load ~7 (hand_selection_latency.test); a 10x margin
    selection: float = 15.0
    # the grasp action's result, on the workcell's clock (a grasp takes ~30 s of it); on simulated
    # time with the wall backstop of dualgrasp.waiting.default_wall_limit (a stopped clock)
    grasp: float = 150.0
    move_to_start: float = 60.0


def grasp_point_errors(target, truth: dict) -> Dict[str, float]:
    """Grasp-point errors of one GraspTarget against the world's truth document.

    Returns ``left``/``right``: 3-D distance of each grasp point from the true centre of the
    marker of that id [m] (NaN if the id is not in the truth) and ``yaw``: the target's object
    yaw minus the true bar yaw, wrapped to [-pi/2, pi/2) (a bar is symmetric under a half turn) [rad].
    """
    centres = {int(m["id"]): np.asarray(m["center_base"], float) for m in truth.get("markers", [])}
    out = {}
    for side, mid in (("left", target.left_id), ("right", target.right_id)):
        p = getattr(target, side).position
        c = centres.get(int(mid))
        out[side] = float(np.linalg.norm(np.array([p.x, p.y, p.z]) - c)) if c is not None else float("nan")
    owner = {int(m["id"]): m.get("object") for m in truth.get("markers", [])}
    obj = next((o for o in truth.get("objects", []) if o["name"] == owner.get(int(target.left_id))), None)
    if obj is None:
        out["yaw"] = float("nan")
    else:
        d = wrap_angle(float(target.yaw) - float(obj["yaw"]))
        out["yaw"] = float((d + math.pi / 2) % math.pi - math.pi / 2)
    return out


def marker_pairing_correct(target_array, truth: dict) -> bool:
    """MP: every object of the truth with two markers is one target made of exactly its markers,
    and no target holds a marker that belongs to no object (an interference marker)."""
    by_object: Dict[str, List[int]] = {}
    free = set()
    for m in truth.get("markers", []):
        if m.get("object"):
            by_object.setdefault(m["object"], []).append(int(m["id"]))
        else:
            free.add(int(m["id"]))
    pairs = {tuple(sorted(int(i) for i in t.marker_ids)) for t in target_array.targets}
    expected = {tuple(sorted(ids)) for ids in by_object.values() if len(ids) == 2}
    used = {i for p in pairs for i in p}
    return expected <= pairs and not (used & free)


class WorkcellClient:
    """Drives a running simulated workcell (launch/sim.launch) through trials.

    Args:
        mode, sync_mode: what the workcell runs with (recorded in each TrialRecord).
        window: fresh target messages to wait for after a reset (the localizer's position window).
        timeouts: :class:`RunnerTimeouts`.
        scene_dir: where the Table 1/2 scene files are (default: the package's config/scenes).
        work_dir: where generated scene files go (Table 2 hand placement).
    """

    def __init__(self, mode: str, sync_mode: str, window: int = 20, timeouts: Optional[RunnerTimeouts] = None,
                 scene_dir: Optional[Path] = None, work_dir: Optional[Path] = None):
        self.mode, self.sync_mode, self.window = mode, sync_mode, int(window)
        self.t = timeouts or RunnerTimeouts()
        self.scene_dir = Path(scene_dir) if scene_dir else package_file("config", "scenes")
        self.work_dir = Path(work_dir) if work_dir else None
        self._lock = threading.Lock()
        self._targets: List[GraspTargetArray] = []
        self._truth: Optional[dict] = None
        self.true_robot = TruthBuffer("/dualgrasp/sim/robot_truth")  # the true camera pose (judging only)
        rospy.Subscriber("/dualgrasp/targets", GraspTargetArray, self._on_targets, queue_size=50)
        rospy.Subscriber("/dualgrasp/sim/truth_json", String, self._on_truth, queue_size=1)
        self._marker_stamps: List[float] = []
        rospy.Subscriber("/dualgrasp/markers", MarkerDetectionArray, self._on_markers, queue_size=20)
        self.reset_srv = rospy.ServiceProxy("/dualgrasp/sim/reset", Trigger)
        self.judge_srv = rospy.ServiceProxy("/dualgrasp/sim/judge", Trigger)
        self.acquire_srv = rospy.ServiceProxy("/dualgrasp/acquire_depth", Trigger)
        self.start_srv = rospy.ServiceProxy("/dualgrasp/move_to_start", Trigger)
        self.release_srv = rospy.ServiceProxy("/dualgrasp/release", Trigger)
        self.reset_selection_srv = rospy.ServiceProxy("/dualgrasp/reset_selection", Trigger)
        self.client = actionlib.SimpleActionClient("/dualgrasp/grasp", GraspObjectAction)
        self.last_depth_message = ""
        #: the last grasp's GraspObjectResult (None: none yet, or no result within the timeout) and
        #: its goal state when it ended (None: it did not end in time)
        self.last_result = None
        self.last_state = None
        self.needs_start = False
        #: optional hook called as before_grasp(trial, targets_msg, truth) just before the goal is sent
        self.before_grasp = None
        #: {lighting preset: depth model file}: set on the localizer before each acquisition
        self.depth_models: Dict[str, str] = {}

    # ------------------------------------------------------------------ plumbing
    def _on_targets(self, msg):
        with self._lock:
            self._targets.append(msg)
            del self._targets[:-200]

    def _on_markers(self, msg):
        with self._lock:
            self._marker_stamps.append(msg.header.stamp.to_sec())
            del self._marker_stamps[:-50]

    def fresh_marker_frames(self, after_stamp: float, count: int, timeout: float) -> None:
        """Wait until ``count`` detector frames stamped after ``after_stamp`` went by, so the
        frames still in flight from before a reset cannot enter a depth sample."""
        def n_fresh():
            with self._lock:
                return sum(1 for t in self._marker_stamps if t > after_stamp)
        wait_for(lambda: n_fresh() >= count, timeout, rate=20.0,
                 description=lambda: f"{count} detector frames after the reset (got {n_fresh()})",
                 **_ON_WORKCELL_CLOCK)

    def _on_truth(self, msg):
        try:
            self._truth = json.loads(msg.data)
        except ValueError:
            rospy.logwarn_throttle(5.0, "trial_runner: unreadable truth JSON")

    def wait_until_ready(self) -> None:
        """Wait for every service and the action server. Raises WaitTimeout."""
        deadline = time.monotonic() + self.t.services
        for srv in (self.reset_srv, self.judge_srv, self.acquire_srv, self.start_srv, self.reset_selection_srv):
            left = max(0.5, deadline - time.monotonic())
            try:
                srv.wait_for_service(timeout=left)
            except rospy.ROSException:
                raise WaitTimeout(f"service {srv.resolved_name} not up within {self.t.services:.0f} s") from None
        if not self.client.wait_for_server(rospy.Duration(max(0.5, deadline - time.monotonic()))):
            raise WaitTimeout("action server /dualgrasp/grasp not up")

    def _call(self, srv, timeout: float, what: str):
        """A Trigger call with a timeout (rospy service calls block without one) of ``timeout``
        seconds of ROS time: on simulated time the clock may run slower than the wall on a loaded
        machine, so it is not a wall timeout there (a wall backstop remains: RosClock.join)."""
        box = {}

        def run():
            try:
                box["resp"] = srv()
            except (rospy.ServiceException, rospy.ROSException) as exc:
                box["error"] = str(exc)

        th = threading.Thread(target=run, daemon=True)
        th.start()
        RosClock.join(th, timeout)
        if th.is_alive():
            raise WaitTimeout(f"{what}: no answer within {timeout:.0f} s")
        if "error" in box:
            raise WaitTimeout(f"{what}: service call failed: {box['error']}")
        return box["resp"]

    def camera_z(self, timeout: float = 2.0) -> float:
        """The TRUE hand camera's height in base [m] (the mock's truth channel)."""
        def latest():
            try:
                return [self.true_robot.pose("left_hand_camera")[0]]
            except tf2_ros.TransformException:
                return None
        return float(wait_for(latest, timeout, rate=50.0,
                              description="the true camera pose on /dualgrasp/sim/robot_truth")[0][2, 3])

    # ------------------------------------------------------------------ steps
    def move_to_start(self) -> None:
        """Release first (a failed trial may have left the bar held: move_to_start refuses then;
        with nothing held, release only opens the grippers), then to the start pose."""
        resp = self._call(self.release_srv, self.t.move_to_start, "release")
        if not resp.success:
            # e.g. no table height yet (a trial that failed before any plan): move_to_start still
            # refuses while a gripper holds the bar or an arm is below the approach height
            rospy.logwarn("run_trials: %s; moving to the start anyway", resp.message)
        resp = self._call(self.start_srv, self.t.move_to_start, "move_to_start")
        if not resp.success:
            raise WaitTimeout(f"move_to_start refused: {resp.message}")
        self.needs_start = False

    def reset(self, scene_path: str, below_camera: Optional[float], lighting: str,
              objects: Dict[str, tuple], seed: int = -1) -> float:
        """Set the world's params and reset it; returns the reset's ROS stamp [s]."""
        rospy.set_param("/sim_world/scene", str(scene_path))
        rospy.set_param("/sim_world/variant", "")
        if below_camera is None:
            if rospy.has_param("/sim_world/table_below_camera"):
                rospy.delete_param("/sim_world/table_below_camera")
        else:
            rospy.set_param("/sim_world/table_below_camera", float(below_camera))
        rospy.set_param("/sim_world/lighting", lighting or "")
        rospy.set_param("/sim_world/seed", int(seed))
        rospy.set_param("/sim_world/object_poses", json.dumps({k: list(v) for k, v in objects.items()}))
        self._truth = None
        resp = self._call(self.reset_srv, self.t.reset, "sim reset")
        if not resp.success:
            raise ValueError(resp.message)
        # a new scene is a new Eq. 11 selection (the controller resets it only after a grasp)
        self._call(self.reset_selection_srv, self.t.reset, "reset_selection")
        return float(json.loads(resp.message)["stamp"])

    def acquire_depth(self) -> str:
        """Re-run Eq. 1-3 (paper: once per set of ten). Raises WaitTimeout with the reason."""
        resp = self._call(self.acquire_srv, self.t.acquire, "acquire_depth")
        if not resp.success:
            raise WaitTimeout(resp.message)
        self.last_depth_message = resp.message
        return resp.message

    def fresh_targets(self, after_stamp: float, count: int, timeout: float, need_selection: bool = False):
        """The newest targets once ``count`` messages stamped after ``after_stamp`` arrived
        (and, with ``need_selection``, one with a selected target). Raises WaitTimeout."""
        def ready():
            with self._lock:
                fresh = [m for m in self._targets if m.header.stamp.to_sec() > after_stamp and m.targets]
            if len(fresh) < count:
                return None
            if need_selection and fresh[-1].selected < 0:
                return None
            return fresh[-1]

        def describe():
            with self._lock:
                n = sum(1 for m in self._targets if m.header.stamp.to_sec() > after_stamp and m.targets)
            extra = " with a hand-selected target" if need_selection else ""
            return f"{count} fresh target messages{extra} (got {n})"

        return wait_for(ready, timeout, rate=20.0, description=describe, **_ON_WORKCELL_CLOCK)

    def truth(self, timeout: float = 5.0) -> dict:
        return wait_for(lambda: self._truth, timeout, rate=20.0, description="the world's truth JSON")

    def grasp(self):
        """Send the auto-select goal; returns the result or None after the timeout (goal cancelled)."""
        goal = GraspObjectGoal(target_index=GraspObjectGoal.AUTO_SELECT, use_place_offset=True,
                               place_offset=Vector3(*PLACE_OFFSET))
        self.last_result = None
        self.last_state = None
        self.client.send_goal(goal)
        try:  # on the workcell's clock: on simulated time a loaded machine slows the trial, not its outcome
            wait_for(lambda: self.client.get_state() in _TERMINAL_GOAL_STATES, self.t.grasp, rate=20.0,
                     description="the grasp result", **_ON_WORKCELL_CLOCK)
        except WaitTimeout:
            self.client.cancel_goal()
            return None
        self.last_state = self.client.get_state()
        try:  # the goal's status can arrive before its result (two topics): give the result a moment
            self.last_result = wait_for(self.client.get_result, RESULT_AFTER_STATUS_S, rate=20.0,
                                        description="the grasp result after its final status",
                                        **_ON_WORKCELL_CLOCK)
        except WaitTimeout:  # the client lost the goal (LOST), or the result never came
            self.last_result = None
        return self.last_result

    def judge(self) -> dict:
        resp = self._call(self.judge_srv, 10.0, "sim judge")
        return json.loads(resp.message)

    # ------------------------------------------------------------------ trials
    def hand_scene(self, trial: Trial, targets_msg, truth: dict) -> Optional[Path]:
        """A scene file extending the trial's with the operator's hand over the selected object:
        its pixel is the centre of that object's Eq. 11 box in the current image."""
        ids = sorted(int(m["id"]) for m in truth.get("markers", []) if m.get("object") == trial.selected_object)
        tgt = next((t for t in targets_msg.targets if sorted(int(i) for i in t.marker_ids) == ids), None)
        if tgt is None or self.work_dir is None:
            return None
        u = 0.5 * (tgt.pixel_box[0] + tgt.pixel_box[2])
        v = 0.5 * (tgt.pixel_box[1] + tgt.pixel_box[3])
        path = self.work_dir / f"hand_{trial.row}_{trial.index:02d}.yaml"
        base = (self.scene_dir / trial.scene).resolve()
        path.write_text(f"extends: {base}\nhand: {{pixel: [{u:.1f}, {v:.1f}], over_object: null, "
                        f"pixel_offset: [0.0, 0.0], scale: 0.45, rotation: -1.5708}}\n")
        return path

    def handless_scene(self, trial: Trial) -> Path:
        """The trial's scene without the operator's hand (the hand comes in once targets exist)."""
        if self.work_dir is None:
            raise ValueError("a work_dir is needed for the generated scene files of hand selection")
        path = self.work_dir / f"nohand_{trial.row}.yaml"
        path.write_text(f"extends: {(self.scene_dir / trial.scene).resolve()}\nhand: null\n")
        return path

    def run_trial(self, trial: Trial, scene_override: Optional[str] = None, note: str = "") -> TrialRecord:
        """Run one trial and return its record (failures are recorded, not raised)."""
        rec = TrialRecord(trial.trial_id, trial.table, trial.row, trial.set_id, trial.index, trial.deflected,
                          self.mode, self.sync_mode, trial.seed, note=note)
        t0, sim0 = time.monotonic(), rospy.get_time()
        self.last_result = None
        try:
            self._run(trial, rec, scene_override)
        except (WaitTimeout, ValueError, tf2_ros.TransformException) as exc:
            rec.reason = rec.reason or str(exc)
            self.needs_start = True
        except Shutdown:
            rec.reason = "ROS shut down"
            raise
        finally:
            rec.wall_time = time.monotonic() - t0
            rec.sim_time = rospy.get_time() - sim0
        if not rec.rs:
            self.needs_start = True
        return rec

    def _run(self, trial: Trial, rec: TrialRecord, scene_override: Optional[str]) -> None:
        if self.needs_start:
            self.move_to_start()
        scene = scene_override or str(self.handless_scene(trial) if trial.selected_object
                                      else self.scene_dir / trial.scene)
        stamp = self.reset(scene, trial.below_camera, trial.lighting, trial.objects)
        if trial.acquire_depth:
            model = self.depth_models.get(trial.lighting)
            if model:  # the localizer re-reads its model file at each acquisition
                rospy.set_param("/target_localizer/depth_model_file", model)
            # frames of the previous scene (another table height, other markers) must not enter
            # the Eq. 1 sample or fix Eq. 3's marker set
            self.fresh_marker_frames(stamp, 3, self.t.targets)
            self.acquire_depth()
        targets = self.fresh_targets(stamp, self.window, self.t.targets)
        truth = self.truth()
        if trial.selected_object:
            hand = self.hand_scene(trial, targets, truth)
            if hand is None:
                rec.ts = 0
                raise ValueError(f"the selected object {trial.selected_object} is not among the targets")
            stamp = self.reset(str(hand), trial.below_camera, trial.lighting, trial.objects)
            try:
                targets = self.fresh_targets(stamp, self.window, self.t.selection, need_selection=True)
            except WaitTimeout as exc:
                rec.ts = 0
                rec.mp = int(marker_pairing_correct(targets, truth))
                raise WaitTimeout(f"no hand selection (Eq. 11): {exc}") from None
            truth = self.truth()
        rec.mp = int(marker_pairing_correct(targets, truth))
        chosen = targets.targets[targets.selected if 0 <= targets.selected < len(targets.targets) else 0]
        if trial.selected_object:
            ids = sorted(int(m["id"]) for m in truth["markers"] if m.get("object") == trial.selected_object)
            # a selection among fewer targets than objects is no selection (Eq. 11 needs both)
            rec.ts = int(len(targets.targets) >= 2 and sorted(int(i) for i in chosen.marker_ids) == ids)
        errs = grasp_point_errors(chosen, truth)
        rec.left_error, rec.right_error, rec.yaw_error = errs["left"], errs["right"], errs["yaw"]
        rec.depth = float(chosen.depth)
        cz = self.camera_z()
        mz = [m["center_base"][2] for m in truth["markers"] if int(m["id"]) in (chosen.left_id, chosen.right_id)]
        rec.true_depth = float(cz - np.mean(mz)) if mz else float("nan")
        if self.before_grasp is not None:
            self.before_grasp(trial, targets, truth)
        result = self.grasp()
        if result is None and self.last_state is not None:  # an actionlib client that lost track of its goal
            rec.reason = (f"no grasp result: the action client reports the goal "
                          f"{_GOAL_STATE_NAMES.get(self.last_state, self.last_state)} without a result")
        elif result is None:
            rec.reason = f"no grasp result within {self.t.grasp:.0f} s (goal cancelled)"
        else:
            rec.action_success = bool(result.success)
            rec.reason = result.reason
            rec.max_skew = float(result.max_start_skew)
        verdict = self.judge()
        if "error" in verdict:
            rec.reason = rec.reason or f"judge: {verdict['error']}"
            return
        rec.sg, rec.rs = bool(verdict.get("sg")), bool(verdict.get("rs"))
        if verdict.get("position_error") is not None:
            rec.place_error = float(verdict["position_error"])
        if verdict.get("yaw_error") is not None:
            rec.place_yaw_error = float(verdict["yaw_error"])
        record_true_grip(rec, verdict)
        if not rec.rs and verdict.get("reason"):
            rec.reason = (rec.reason + "; " if rec.reason else "") + "judge: " + verdict["reason"]


def _has_param(name: str) -> bool:
    """Whether the master (ROS_MASTER_URI) has parameter ``name`` (no node needed)."""
    try:
        return bool(rosgraph.Master("/run_trials_probe").hasParam(name))
    except (OSError, rosgraph.MasterException):
        return False


def record_true_grip(rec: TrialRecord, verdict: dict) -> None:
    """The judge's truth-based grasp errors into ``rec``: each gripper tip's horizontal distance
    from its rib's grasp point and its depth below the rib's top when it clamped (or, when it
    closed on nothing, relative to the nearest rib then: a negative depth is a tip above the
    rib), and the strain."""
    offsets = dict(verdict.get("missed_offsets") or {})
    offsets.update(verdict.get("clamp_offsets") or {})
    for side, offset in offsets.items():
        lateral, along, height = (float(v) for v in offset)
        setattr(rec, f"true_grip_{side}", math.hypot(lateral, along))
        setattr(rec, f"true_tip_depth_{side}", -height)
    if verdict.get("strain") is not None:
        rec.strain = float(verdict["strain"])


def open_workcell(launch: Path, port: int, log: Path) -> Workcell:
    """A :class:`dualgrasp.sim.workcell.Workcell` on ``port`` (started by ``with``); this
    process's ROS clients will use its master (set before the first rospy call)."""
    os.environ["ROS_MASTER_URI"] = master_uri(port)
    return Workcell(launch, port, log)


def connect_client(cell: Workcell, mode: str, sync_mode: str, window: int, work_dir: Path) -> WorkcellClient:
    """This process's node and a :class:`WorkcellClient` of the running ``cell``, once its
    master, services and action server are up. Raises WaitTimeout or WorkcellDied."""
    cell.wait_for_master(MASTER_TIMEOUT_S)
    if not rospy.core.is_initialized():
        # rospy reads /use_sim_time once, at init: wait until roslaunch has set it (sim.launch always does)
        wait_for(lambda: _has_param("/use_sim_time") or not cell.alive(), MASTER_TIMEOUT_S, rate=10.0,
                 description="/use_sim_time on the workcell's parameter server")
        rospy.init_node("run_trials", anonymous=True, disable_signals=True)
    client = WorkcellClient(mode, sync_mode, window=window, work_dir=work_dir)
    client.wait_until_ready()
    return client
