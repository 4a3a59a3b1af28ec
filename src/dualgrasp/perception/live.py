"""The perception nodes' logic on live streams, without ROS (pure: no rospy).

- :class:`LiveMarkerDetector`: what marker_detector does with each image: detection, the markers
  (also empty ones) and the debug image handed to injected publishers, throttled warnings, the
  paper's "no markers for many frames" exception, and a watchdog for images that arrive without
  a matching camera_info.
- :class:`LiveLocalizer`: what target_localizer does: Eq. 1-3 acquisitions (at start and on
  request, :class:`AcquisitionState`; a request answers an :class:`AcquisitionResult`: the depth
  or an :class:`AcquisitionFailure`), the Eq. 2 model re-read when its file or parameter changed
  (:class:`~dualgrasp.perception.depth.DepthModelFile`), per-frame targets, the latched targets
  cleared after frames without an object (:class:`TargetClearing`), and Eq. 11 selection
  bookkeeping (:class:`~dualgrasp.perception.selection.SelectionTracker`, its JSON state). One
  lock owns all of it: a frame (add, record, publish) is atomic with respect to a request, a
  clear and a selection change, and a request waits on a condition of that lock.

Publishers, loggers and clocks are injected callables: the ROS adapters (``dualgrasp.ros``)
pass rospy's, tests pass fakes. Stamps are opaque to these classes (a rospy.Time from the
adapters) and turned into seconds by the injected ``seconds``; the same object is handed back to
the publishers, so a message keeps the exact stamp of its image.
"""
from __future__ import annotations

import enum
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

from dualgrasp.errors import ConfigError
from dualgrasp.perception.depth import DepthModelFile
from dualgrasp.perception.detection import Frame, annotate_image, check_image_matches_camera, detect_markers
from dualgrasp.perception.localizer import (DepthEstimate, FrameOutcome, FrameStatus, LocalizationResult, Localizer,
                                            PipelineConfig)
from dualgrasp.perception.selection import SelectionTracker
from dualgrasp.perception.verification import MarkerFix, NearRangeSample
from dualgrasp.validation import check_positive
from dualgrasp.waiting import default_wall_limit, ros_is_shutdown

__all__ = ["LiveMarkerDetector", "AcquisitionState", "AcquisitionFailure", "AcquisitionResult", "TargetClearing",
           "LiveLocalizer", "VerificationResult"]

Log = Callable[..., Any]


def _count(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


# ---------------------------------------------------------------------------- marker detector
class LiveMarkerDetector:
    """marker_detector's per-image logic (not thread-safe: the adapter calls it under its lock).

    Args:
        detector: a markers.MarkerDetector (or detection.TrackingDetector).
        sizes: markers.MarkerSizes.
        publish_markers: ``(header, camera, observations)``: the dualgrasp/MarkerDetectionArray of
            every image, also an empty one (the localizer counts empty frames).
        publish_debug: ``(header, annotated bgr8 image)``; called only when ``debug_wanted()``.
        debug_wanted: whether someone subscribes to the debug image.
        warn: a (throttled) warning logger ``warn(fmt, *args)``.
        no_marker_warn_frames: consecutive frames without markers before the warning.
        info_timeout_s: images without a matching camera_info for this long are reported [s].
        clock: monotonic seconds (the watchdog's clock).
    """

    def __init__(self, detector, sizes, publish_markers: Callable, publish_debug: Callable,
                 debug_wanted: Callable[[], bool], warn: Log, no_marker_warn_frames: int, info_timeout_s: float,
                 clock: Callable[[], float] = time.monotonic):
        self.detector = detector
        self.sizes = sizes
        self.publish_markers = publish_markers
        self.publish_debug = publish_debug
        self.debug_wanted = debug_wanted
        self.warn = warn
        self.no_marker_warn_frames = _count(no_marker_warn_frames, "no_marker_warn_frames")
        self.info_timeout_s = check_positive(info_timeout_s, "info_timeout_s")
        self.clock = clock
        self.empty_frames = 0
        self._last_image: Optional[float] = None
        self._last_pair: Optional[float] = None

    def image_seen(self) -> None:
        """An image arrived (before it is paired with its camera_info)."""
        self._last_image = self.clock()

    def pair_seen(self) -> None:
        """An image and its camera_info arrived together."""
        self._last_pair = self.clock()

    def check_camera_info(self) -> bool:
        """Warn when images arrive but none was paired with a camera_info for ``info_timeout_s``
        (such images never reach :meth:`process`). True if it warned."""
        now = self.clock()
        if self._last_image is None or now - self._last_image > self.info_timeout_s:
            return False
        if self._last_pair is None or now - self._last_pair > self.info_timeout_s:
            self.warn("images arrive but no camera_info with a matching stamp for %.1f s: "
                      "is camera_info published (and remapped)?", self.info_timeout_s)
            return True
        return False

    def process(self, image, camera, header) -> list:
        """Detect the markers of one image (uint8 mono8/bgr8) taken with ``camera``; returns the
        observations published (none when the image does not match camera_info's size)."""
        try:
            check_image_matches_camera(image, camera)
        except ValueError as exc:  # one wording for this refusal, here and in localize_bag
            self.warn("%s: skipped", exc)
            return []
        report = detect_markers(image, camera, self.detector, self.sizes, undistort=True)
        for reason in report.dropped + report.warnings:
            self.warn(reason)
        self.publish_markers(header, camera, report.observations)
        if report.observations:
            self.empty_frames = 0
        else:
            self.empty_frames += 1
            if self.empty_frames >= self.no_marker_warn_frames:
                # The paper: "if the marker detection result is empty continuously, an exception
                # needs to be prompted".
                self.warn("no markers detected for %d consecutive frames", self.empty_frames)
        if self.debug_wanted():
            self.publish_debug(header, annotate_image(image, report.observations))
        return report.observations


# ---------------------------------------------------------------------------- localizer
class AcquisitionFailure(enum.Enum):
    """Why a requested acquisition gave no depth (:attr:`AcquisitionResult.failure`)."""

    MODEL_UNUSABLE = "model_unusable"  # the depth model file could not be read: nothing started
    DEPTH_FAILED = "depth_failed"      # the sample was complete but Eq. 2 refused it (outside its range)
    TIMEOUT = "timeout"                # n valid frames did not arrive in time
    SUPERSEDED = "superseded"          # another request started a new acquisition meanwhile
    SHUTDOWN = "shutdown"              # the node shut down while waiting


@dataclass(frozen=True)
class AcquisitionResult:
    """What /dualgrasp/acquire_depth answers: the depth, or why there is none.

    ``success`` holds exactly when ``depth`` is set (and ``failure`` is None); ``message`` is
    for the caller (the Trigger response)."""

    depth: Optional[DepthEstimate]
    failure: Optional[AcquisitionFailure]
    message: str

    def __post_init__(self):
        if (self.depth is None) == (self.failure is None):
            raise ValueError("an AcquisitionResult has either a depth or a failure")

    @property
    def success(self) -> bool:
        return self.depth is not None


@dataclass(frozen=True)
class VerificationResult:
    """What /dualgrasp/verify_markers answers: the near-range readings {id: MarkerFix} (of the ids
    located at least once) and, when not every id has all its frames, why (``message``)."""

    fixes: Dict[int, MarkerFix]
    complete: bool
    message: str


class AcquisitionState:
    """The Eq. 1-3 acquisition the live localizer is waiting for (not thread-safe: the
    LiveLocalizer calls it under its lock).

    :meth:`start` begins one (at start-up and on each request) and numbers it (``generation``);
    the Localizer's outcomes end it (:meth:`record`: ``acquired``, keeping the ``depth``) or mark
    it failed (``failed``: the Localizer itself starts collecting again, and a later ``acquired``
    still ends it). ``settled`` is what a request waits for; :meth:`overdue` says when to warn.

    Args:
        timeout_s: how long an acquisition may take before it is overdue [s].
        now_s: the start time of the first acquisition [s].
    """

    def __init__(self, timeout_s: float, now_s: float):
        self.timeout_s = check_positive(timeout_s, "timeout_s")
        self.generation = 0
        self.start(now_s)

    def start(self, now_s: float) -> None:
        self.active = True
        self.failure = ""
        self.depth: Optional[DepthEstimate] = None
        self.started_s = float(now_s)
        self.generation += 1

    def record(self, outcome: FrameOutcome) -> None:
        """Take one frame's outcome into account."""
        if outcome.status is FrameStatus.FAILED:
            self.failure = outcome.message
        elif outcome.status is FrameStatus.ACQUIRED:
            if outcome.depth is None:
                raise ValueError("an acquired outcome without a depth")
            self.active = False
            self.failure = ""
            self.depth = outcome.depth

    @property
    def settled(self) -> bool:
        """Done or failed: a request for this acquisition can be answered."""
        return not self.active or bool(self.failure)

    def overdue(self, now_s: float) -> bool:
        """Still collecting ``timeout_s`` after the start."""
        return self.active and now_s - self.started_s > self.timeout_s


class TargetClearing:
    """Latched targets must not outlive the scene they describe: after ``after_frames``
    consecutive frames without a complete object (Eq. 3 failing, markers gone, no TF) the
    targets are replaced by an empty array, so no controller acts on a target no longer seen.
    """

    def __init__(self, after_frames: int):
        self.after_frames = _count(after_frames, "after_frames")
        self.published = False
        self.without_target = 0

    def targets_published(self) -> None:
        self.published = True
        self.without_target = 0

    def frame_without_target(self) -> bool:
        """Count one frame without a target; True when the targets must be cleared now."""
        self.without_target += 1
        return self.published and self.without_target >= self.after_frames

    def cleared(self) -> None:
        self.published = False


class LiveLocalizer:
    """target_localizer's logic: frames of /dualgrasp/markers in, latched targets and the Eq. 11
    selection state out (thread-safe: markers, hands and services may arrive on their threads).

    One lock owns the Localizer, the acquisition state, the clearing counters, the tracker and
    what was published: a frame is processed and its targets published in one critical section,
    so a request (which clears the targets of the previous depth) never sees a half-processed
    frame and no target of a stale depth is published after it cleared them. A request waits on
    a condition of that lock, notified by every frame.

    An acquisition runs from the start (the paper acquires the depth once at the start) and again
    on :meth:`request_acquisition`, which first re-reads the Eq. 2 model if its file (the path
    ``model_path()`` returns) is another one or was rewritten, and clears the latched targets.

    Args:
        config: the Localizer's parameters (its ``mode`` picks the model in the file).
        model_path: returns the depth model file to use now (read at start and each request).
        tracker: the Eq. 11 selection tracker.
        publish_targets: ``(result, stamp, selected index)``; ``result`` None means an empty
            target array (the targets are cleared), with selected -1. Called with the lock held.
        publish_selection: ``(state)``: :meth:`SelectionTracker.state`'s JSON-ready mapping.
        warn: a (throttled) warning logger ``warn(fmt, *args)``; info: ``info(fmt, *args)``.
        now: the current time as a stamp (rospy.Time.now); seconds: stamp -> seconds.
        acquire_timeout_s: a request gives up (and the timer warns) after this [s].
        max_empty_frames: consecutive frames without markers before a warning.
        clear_after_frames: see :class:`TargetClearing`.
        is_shutdown: whether the node is shutting down (a waiting request then gives up).
        hand_timeout_s: :meth:`check_hands` warns when a selection is pending and no hand frame
            arrived for this long [s] (0: never).
    Raises:
        ConfigError: the depth model file is unreadable or invalid.
    """

    def __init__(self, config: PipelineConfig, model_path: Callable[[], str], tracker: SelectionTracker,
                 publish_targets: Callable[[Optional[LocalizationResult], Any, int], None],
                 publish_selection: Callable[[dict], None], warn: Log, info: Log, now: Callable[[], Any],
                 acquire_timeout_s: float, max_empty_frames: int, clear_after_frames: int,
                 seconds: Callable[[Any], float] = float, is_shutdown: Callable[[], bool] = ros_is_shutdown,
                 hand_timeout_s: float = 0.0):
        self.config = config
        self.model_path = model_path
        self.tracker = tracker
        self.publish_targets = publish_targets
        self.publish_selection = publish_selection
        self.warn = warn
        self.info = info
        self.now = now
        self.seconds = seconds
        self.is_shutdown = is_shutdown
        self.max_empty_frames = _count(max_empty_frames, "max_empty_frames")
        self.clearing = TargetClearing(clear_after_frames)
        self._lock = threading.Lock()
        self._frame_done = threading.Condition(self._lock)
        self._use_model(DepthModelFile.load(model_path(), config.mode))
        self.acquisition = AcquisitionState(acquire_timeout_s, seconds(now()))
        self.hand_timeout_s = float(hand_timeout_s)
        self._last_hand = seconds(now())  # arrival of the newest hand frame (or the start) [s]
        self.empty_frames = 0
        self._last_published = None  # (result, stamp, selected index) of the newest targets
        self._near: Optional[NearRangeSample] = None  # the running verification's sample
        for warning in config.warnings():
            self.warn(warning)

    def _use_model(self, model_file: DepthModelFile) -> None:
        self.model_file = model_file
        self.localizer = Localizer(self.config, model_file.model, model_file.ray_correction)

    @property
    def model(self):
        """The Eq. 2 model in use."""
        return self.model_file.model

    # -------------------------------------------------------------- acquisition
    def check_acquisition(self) -> bool:
        """The periodic check: warn while an acquisition is overdue (True if it warned)."""
        with self._lock:
            if not self.acquisition.overdue(self.seconds(self.now())):
                return False
            count = self.localizer.acquisition_count
        self.warn("depth acquisition: only %d/%d valid frames after %.0f s (markers missing?)",
                  count, self.config.n_frames, self.acquisition.timeout_s)
        return True

    def request_acquisition(self, rate_hz: float = 20.0) -> AcquisitionResult:
        """/dualgrasp/acquire_depth: a new Eq. 1-3 acquisition, answered once it completed,
        failed or timed out (``rate_hz``: how often a waiting request checks for shutdown)."""
        path = self.model_path()
        with self._lock:
            if not self.model_file.is_current(path):
                # a recalibration (or the model of another lighting) takes effect at the next
                # acquisition, without restarting the node
                previous = self.model_file.path
                try:
                    self._use_model(DepthModelFile.load(path, self.config.mode))
                except ConfigError as exc:
                    return AcquisitionResult(None, AcquisitionFailure.MODEL_UNUSABLE,
                                             f"depth model {path} unusable ({exc}); still using {previous}")
                self.info("depth model %s (order %d) replaces %s", path, self.model.order, previous)
            self.localizer.start_acquisition()
            # the latched targets belong to the previous depth: no controller may act on them
            # while (or if) the new one is not acquired
            now = self.now()
            self._clear_targets(now, "depth acquisition started")
            self.acquisition.start(self.seconds(now))
            generation = self.acquisition.generation
        self.info("depth acquisition requested (n = %d)", self.config.n_frames)
        return self._wait_for_depth(generation, check_positive(rate_hz, "rate_hz"))

    def _wait_for_depth(self, generation: int, rate_hz: float) -> AcquisitionResult:
        timeout = self.acquisition.timeout_s
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                acq = self.acquisition
                if acq.generation != generation:
                    return AcquisitionResult(None, AcquisitionFailure.SUPERSEDED,
                                             "depth acquisition superseded by a newer request")
                if acq.depth is not None:
                    return AcquisitionResult(acq.depth, None, _depth_message(acq.depth))
                if acq.failure:
                    return AcquisitionResult(None, AcquisitionFailure.DEPTH_FAILED, acq.failure)
                remaining = deadline - time.monotonic()
                count = f"{self.localizer.acquisition_count}/{self.config.n_frames} valid frames"
                if remaining <= 0.0:
                    return AcquisitionResult(None, AcquisitionFailure.TIMEOUT,
                                             f"depth acquisition failed: timed out after {timeout:.3g} s waiting "
                                             f"for n valid frames; {count}")
                if self.is_shutdown():
                    return AcquisitionResult(None, AcquisitionFailure.SHUTDOWN,
                                             f"depth acquisition failed: shutdown while waiting; {count}")
                self._frame_done.wait(min(remaining, 1.0 / rate_hz))

    # -------------------------------------------------------------- verification
    def verify_markers(self, ids: Sequence[int], frames: int, timeout_s: float,
                       rate_hz: float = 20.0) -> VerificationResult:
        """/dualgrasp/verify_markers: re-localise ``ids`` in ``frames`` frames whose images are
        taken after now (the camera at rest where the caller put it), answered once every id has
        them, or after ``timeout_s`` with what was seen (see dualgrasp.perception.verification).
        One verification at a time: a newer request ends an older one's wait."""
        timeout_s = check_positive(timeout_s, "timeout_s")
        with self._lock:
            if self.localizer.depth is None:
                return VerificationResult({}, False, "no depth acquired: nothing to verify against")
            sample = self._near = NearRangeSample(ids, frames, self.seconds(self.now()))
        # on ROS time (the frames' clock): in the simulated workcell a loaded machine slows the
        # frames and this wait alike; the wall backstop ends it if that clock stops
        deadline = self.seconds(self.now()) + timeout_s
        wall_deadline = time.monotonic() + default_wall_limit(timeout_s)
        with self._lock:
            try:
                while not sample.complete:
                    remaining = deadline - self.seconds(self.now())
                    if self._near is not sample:
                        return VerificationResult(sample.fixes(), False, "superseded by a newer verification")
                    if remaining <= 0.0 or time.monotonic() >= wall_deadline or self.is_shutdown():
                        counts = ", ".join(f"id {i}: {n}/{sample.frames}" for i, n in sample.counts().items())
                        return VerificationResult(sample.fixes(), False,
                                                  f"markers not located in {sample.frames} frames within "
                                                  f"{timeout_s:.3g} s ({counts}; {sample.frames_seen} frames)")
                    self._frame_done.wait(min(remaining, 1.0 / check_positive(rate_hz, "rate_hz")))
                counts = ", ".join(f"id {i}: spread {1000 * f.spread:.2f} mm" for i, f in sample.fixes().items())
                return VerificationResult(sample.fixes(), True, f"located in {sample.frames} frames ({counts})")
            finally:
                if self._near is sample:
                    self._near = None

    @property
    def verifying(self) -> bool:
        """A verification waits for its frames."""
        with self._lock:
            return self._near is not None

    def _add_near(self, frame: Frame, T_base_cam, stamp) -> None:
        """Feed the running verification (call with the lock held)."""
        if self._near is None or T_base_cam is None or self.localizer.depth is None:
            return
        try:
            positions = self.localizer.locate_markers(frame, T_base_cam)
        except ValueError as exc:
            self.warn("verification frame skipped: %s", exc)
            return
        self._near.add(self.seconds(stamp), positions)

    # -------------------------------------------------------------- frames
    def process_markers(self, frame: Frame, T_base_cam, stamp) -> FrameOutcome:
        """One marker frame with its camera pose (None: no TF, or no markers to place) at the
        image ``stamp``; publishes targets when the frame gives some (all under the lock)."""
        with self._lock:
            try:
                return self._process(frame, T_base_cam, stamp)
            finally:
                self._frame_done.notify_all()

    def _process(self, frame: Frame, T_base_cam, stamp) -> FrameOutcome:
        self._count_markers(frame)
        outcome = self.localizer.add_frame(frame, T_base_cam)
        self._add_near(frame, T_base_cam, stamp)
        self._report(outcome)
        result = outcome.result
        if result is None or not result.targets:
            if outcome.status is not FrameStatus.ACQUIRING:
                self._frame_without_target(stamp)
            if result is not None:
                self.warn("no complete object in this frame: targets not updated")
            return outcome
        self.clearing.targets_published()
        ids = [t.ids for t in result.targets]
        self.tracker.update_targets(self.seconds(stamp), ids, [t.pixel_box for t in result.targets])
        selected = self.tracker.selected_index(ids)
        changed = self._last_published is None or self._last_published[2] != selected
        self._last_published = (result, stamp, selected)
        self.publish_targets(result, stamp, selected)
        if changed:
            self._publish_selection(stamp, selected)
        return outcome

    def _count_markers(self, frame: Frame) -> None:
        if frame.markers:
            self.empty_frames = 0
            return
        self.empty_frames += 1
        if self.empty_frames >= self.max_empty_frames:
            self.warn("no markers for %d consecutive frames: no targets", self.empty_frames)

    def _report(self, outcome: FrameOutcome) -> None:
        self.acquisition.record(outcome)
        status = outcome.status
        if status is FrameStatus.FAILED:
            self.warn(outcome.message)
        elif status is FrameStatus.ACQUIRED:
            self.info("%s", outcome.message)
        elif status in (FrameStatus.INCOMPLETE, FrameStatus.NO_TF):
            self.warn(outcome.message)
        elif status is FrameStatus.ACQUIRING and outcome.missing:
            self.warn("acquisition: " + outcome.message)
        if outcome.result is not None:
            for note in outcome.result.notes:
                self.warn(note)

    def _frame_without_target(self, stamp) -> None:
        if self.clearing.frame_without_target():
            self.warn("no complete object for %d frames: targets cleared", self.clearing.without_target)
            self._clear_targets(stamp, "targets cleared: no object in view")

    def _clear_targets(self, stamp, reason: str) -> None:
        """Replace the latched targets by an empty array (call with the lock held)."""
        self.clearing.cleared()
        self.tracker.clear(reason)
        self._last_published = None
        self.publish_targets(None, stamp, -1)
        self._publish_selection(stamp, -1)

    # -------------------------------------------------------------- selection (Eq. 11)
    def check_hands(self) -> bool:
        """The periodic check: warn while a selection is pending and no hand frame arrived for
        ``hand_timeout_s`` (the hand detector is down or silent); True if it warned."""
        if self.hand_timeout_s <= 0:
            return False
        with self._lock:
            pending, silent = self.tracker.pending, self.seconds(self.now()) - self._last_hand
        if not pending or silent <= self.hand_timeout_s:
            return False
        self.warn("target selection pending (%d objects, none chosen) but no hand frame for %.0f s "
                  "(limit %.1f s): is hand_detector running?", len(self.tracker.known_objects()), silent,
                  self.hand_timeout_s)
        return True

    def process_hands(self, stamp, centres: Sequence) -> Optional[Tuple[int, ...]]:
        """One hand-detector frame: hand centres (M, 2) [px] of the image at ``stamp``; returns
        the selected object's marker ids (or None)."""
        with self._lock:
            self._last_hand = self.seconds(self.now())
            before = self.tracker.selected_ids
            after = self.tracker.update_hands(self.seconds(stamp), centres, now=self.seconds(self.now()))
            reason = self.tracker.reason
            if after != before:
                selected = self._republish_with_selection()
            else:
                selected = self._last_published[2] if self._last_published else -1
            self._publish_selection(stamp, selected)
        if after is not None and after != before:
            self.info("object %s selected (%s)", list(after), reason)
        elif after is None:
            self.warn("target selection: nothing selected: %s", reason)
        return after

    def reset_selection(self) -> None:
        """/dualgrasp/reset_selection: a new Eq. 11 selection; hand frames of images taken
        before now (still in flight) do not count."""
        now = self.now()
        with self._lock:
            self.tracker.reset("selection reset by request", stamp=self.seconds(now))
            selected = self._republish_with_selection()
            self._publish_selection(now, selected)

    def _republish_with_selection(self) -> int:
        """The newest targets again with the current selection (call with the lock held)."""
        if self._last_published is None:
            return -1
        result, stamp, _ = self._last_published
        selected = self.tracker.selected_index([t.ids for t in result.targets])
        self._last_published = (result, stamp, selected)
        self.publish_targets(result, stamp, selected)
        return selected

    def _publish_selection(self, stamp, selected_index: int) -> None:
        """The latched selection state (call with the lock held)."""
        self.publish_selection(self.tracker.state(self.seconds(stamp), selected_index))


def _depth_message(depth: DepthEstimate) -> str:
    """The acquire_depth answer of an acquired depth."""
    per = ", ".join(f"id {i}: {m.depth:.4f} m" for i, m in sorted(depth.markers.items()))
    table = "" if depth.table_z is None else f"; table z {depth.table_z:.4f} m"
    return f"depth {depth.depth:.4f} m (std {depth.std * 1000:.2f} mm, {depth.frames} frames; {per}{table})"
