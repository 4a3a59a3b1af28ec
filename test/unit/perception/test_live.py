"""Unit tests of dualgrasp.perception.live: the perception nodes' logic with fake publishers and
clocks, no ROS master. Frames are the synthetic, noise-free ones of test_localizer (markers of
known poses seen by a pinhole camera), so targets are exact."""
import threading
import time

import numpy as np
import pytest

from dualgrasp.errors import ConfigError
from dualgrasp.perception.depth import DepthModel, write_depth_model_file
from dualgrasp.perception.live import (AcquisitionFailure, AcquisitionResult, AcquisitionState, LiveLocalizer,
                                       LiveMarkerDetector, TargetClearing)
from dualgrasp.perception.localizer import FrameOutcome, FrameStatus, PipelineConfig
from dualgrasp.perception.selection import SelectionTracker
from test_localizer import BAR, PINHOLE, SYNTHETIC_WIDTH, TABLE_Z, camera_pose, make_frame

T = camera_pose(0.5)
TWO_BARS = {0: ((0.75, 0.30, TABLE_Z), 0.0), 1: ((0.75, 0.12, TABLE_Z), 0.0),
            2: ((0.58, 0.32, TABLE_Z), 0.2), 3: ((0.58, 0.14, TABLE_Z), 0.2)}


class Stamp:
    """An opaque stamp (a rospy.Time in the node): the publishers must get this very object."""

    def __init__(self, t):
        self.t = float(t)


class Rig:
    """A LiveLocalizer with recording publishers and loggers and a settable clock."""

    def __init__(self, model_path, n_frames=2, clear_after=3, timeout=10.0, max_empty=30, k=3, hand_timeout=0.0):
        self.t = 100.0
        self.targets, self.states, self.warnings, self.infos = [], [], [], []
        self.path = str(model_path)
        self.live = LiveLocalizer(
            PipelineConfig.from_perception_config({"targets": {"default_width": SYNTHETIC_WIDTH}}, mode="improved",
                                                  n_frames=n_frames),
            model_path=lambda: self.path,
            tracker=SelectionTracker.from_config({"k": k, "max_age_s": 1000.0, "forget_after_s": 1000.0}),
            publish_targets=lambda result, stamp, sel: self.targets.append((result, stamp, sel)),
            publish_selection=self.states.append,
            warn=lambda fmt, *a: self.warnings.append(fmt % a if a else fmt),
            info=lambda fmt, *a: self.infos.append(fmt % a if a else fmt),
            now=lambda: Stamp(self.t), seconds=lambda s: s.t, acquire_timeout_s=timeout,
            max_empty_frames=max_empty, clear_after_frames=clear_after, hand_timeout_s=hand_timeout)

    def frame(self, markers=BAR, pose=T, with_tf=True):
        self.t += 0.1
        stamp = Stamp(self.t)
        out = self.live.process_markers(make_frame(pose, markers, stamp=self.t), pose if with_tf else None, stamp)
        return out, stamp


@pytest.fixture
def model_file(tmp_path):
    path = tmp_path / "model.yaml"
    DepthModel.identity(valid_range=(0.2, 0.8)).save(path)
    return path


def test_the_start_acquisition_gives_targets_with_the_image_stamp(model_file):
    rig = Rig(model_file)
    out, _ = rig.frame()
    assert out.status is FrameStatus.ACQUIRING and rig.targets == []
    out, stamp = rig.frame()
    assert out.status is FrameStatus.ACQUIRED and rig.live.acquisition.settled
    (result, published_stamp, selected), = rig.targets
    assert published_stamp is stamp and selected == 0               # one object: T_1 (Eq. 11)
    (target,) = result.targets
    assert target.ids == (0, 1) and np.linalg.norm(target.left.position - BAR[0][0]) < 1e-4
    assert rig.states[-1]["selected_index"] == 0 and rig.states[-1]["stamp"] == stamp.t
    assert any("depth acquired over 2 frames" in m for m in rig.infos)
    rig.frame()
    assert len(rig.targets) == 2 and len(rig.states) == 1              # selection unchanged: not republished


def test_a_frame_missing_a_marker_does_not_count_and_says_so(model_file):
    rig = Rig(model_file, n_frames=3)
    rig.frame()                                                         # fixes Eq. 3's M = {0, 1}
    out, _ = rig.frame(markers={0: BAR[0]})
    assert out.status is FrameStatus.ACQUIRING and out.missing == (1,)
    assert rig.warnings == ["acquisition: markers [1] missing (Eq. 3): frame not counted"]
    assert rig.live.localizer.acquisition_count == 1
    out, _ = rig.frame()
    assert out.missing == () and rig.live.localizer.acquisition_count == 2


def test_targets_are_cleared_after_frames_without_an_object(model_file):
    rig = Rig(model_file, n_frames=1, clear_after=3)
    rig.frame()
    assert rig.targets[-1][0] is not None
    for _ in range(2):
        out, _ = rig.frame(markers={0: BAR[0]})                       # Eq. 3 fails: incomplete
        assert out.status is FrameStatus.INCOMPLETE
    assert all(r is not None for r, _, _ in rig.targets)
    _, stamp = rig.frame(markers={0: BAR[0]})
    assert rig.targets[-1] == (None, stamp, -1) and rig.states[-1]["selected_index"] == -1
    assert "no complete object for 3 frames: targets cleared" in rig.warnings
    rig.frame(markers={0: BAR[0]})
    assert rig.targets[-1][1] is stamp                                  # cleared once, not every frame
    rig.frame()
    assert rig.targets[-1][0] is not None                               # back when the object is


def test_missing_tf_gives_no_target_and_is_warned(model_file):
    rig = Rig(model_file, n_frames=1)
    rig.frame()
    out, _ = rig.frame(with_tf=False)
    assert out.status is FrameStatus.NO_TF and len(rig.targets) == 1
    assert rig.warnings[-1] == "no camera transform at the image stamp: no targets"


def test_empty_frames_are_warned_after_max_empty_frames(model_file):
    rig = Rig(model_file, max_empty=2)
    rig.frame(markers={})
    assert rig.warnings == []
    rig.frame(markers={})
    assert rig.warnings == ["no markers for 2 consecutive frames: no targets"]
    rig.frame()
    rig.frame(markers={})
    assert len(rig.warnings) == 1                                       # the count restarted


def test_an_overdue_acquisition_is_warned_by_the_periodic_check(model_file):
    rig = Rig(model_file, timeout=10.0)
    assert rig.live.check_acquisition() is False
    rig.t += 10.5
    assert rig.live.check_acquisition() is True
    assert rig.warnings == ["depth acquisition: only 0/2 valid frames after 10 s (markers missing?)"]
    rig.frame(), rig.frame()
    rig.t += 100.0
    assert rig.live.check_acquisition() is False                        # acquired: nothing overdue


def _request_in_thread(rig):
    answer = {}
    thread = threading.Thread(target=lambda: answer.update(r=rig.live.request_acquisition(rate_hz=200.0)))
    thread.start()
    deadline = time.monotonic() + 5.0
    while not any("depth acquisition requested" in m for m in rig.infos) and time.monotonic() < deadline:
        time.sleep(0.005)
    return thread, answer


def test_a_request_rereads_a_rewritten_model_clears_targets_and_answers_with_the_depth(model_file):
    rig = Rig(model_file, n_frames=2)
    rig.frame(), rig.frame()
    shifted = DepthModel(coefficients=[0.0, 0.0, 1.0, 0.001], order=0, valid_range=(0.2, 0.8))
    write_depth_model_file(model_file, shifted.to_dict())             # a recalibration into the same file
    thread, answer = _request_in_thread(rig)
    assert rig.targets[-1][0] is None                                   # cleared when the request started
    assert any("replaces" in m for m in rig.infos) and rig.live.model.coefficients[3] == 0.001
    rig.frame(), rig.frame()
    thread.join(5.0)
    r = answer["r"]
    success, message = r.success, r.message
    assert success and message.startswith("depth 0.") and "2 frames" in message and "id 0:" in message
    assert r.failure is None and r.depth is rig.live.localizer.depth
    assert rig.live.localizer.depth.markers[0].depth == pytest.approx(rig.live.localizer.depth.markers[0].sample
                                                                      + 0.001)


def test_a_request_with_an_unusable_model_keeps_the_old_one(model_file, tmp_path):
    rig = Rig(model_file)
    bad = tmp_path / "bad.yaml"
    bad.write_text("p1: 0\np2: 0\np3: 1\np4: 0\nvalid_range: [0.2, 0.8]\nmargin: null\n")
    rig.path = str(bad)
    r = rig.live.request_acquisition()
    success, message = r.success, r.message
    assert not success and str(bad) in message and "'margin'" in message
    assert r.failure is AcquisitionFailure.MODEL_UNUSABLE and r.depth is None
    assert message.endswith(f"still using {model_file}") and rig.live.model_file.path == str(model_file)


def test_a_request_times_out_or_reports_the_failure(model_file, tmp_path):
    rig = Rig(model_file, timeout=0.2)
    r = rig.live.request_acquisition(rate_hz=200.0)
    success, message = r.success, r.message
    assert not success and message.startswith("depth acquisition failed: timed out") and "0/2 valid frames" in message
    assert r.failure is AcquisitionFailure.TIMEOUT and r.depth is None
    far = tmp_path / "far.yaml"                                          # a model that refuses 0.5 m
    DepthModel.identity(valid_range=(0.9, 1.2)).save(far)
    rig = Rig(far, timeout=5.0)
    rig.frame(), rig.frame()                                            # the start acquisition fails
    thread, answer = _request_in_thread(rig)
    rig.frame(), rig.frame()
    thread.join(5.0)
    r = answer["r"]
    success, message = r.success, r.message
    assert not success and "outside the depth model's calibrated range" in message
    assert r.failure is AcquisitionFailure.DEPTH_FAILED and r.depth is None


def _request_during_next_frame(rig):
    """Make the next frame start /dualgrasp/acquire_depth on another thread and give that thread
    0.2 s to run into the localizer before the frame is processed: a service call arriving while
    a frame is in flight (issue 17's race, made deterministic by the hook)."""
    real = rig.live.localizer.add_frame
    answer = {}

    def hooked(frame, T_base_cam=None):
        rig.live.localizer.add_frame = real                              # once
        answer["thread"] = threading.Thread(
            target=lambda: answer.update(r=rig.live.request_acquisition(rate_hz=200.0)))
        answer["thread"].start()
        time.sleep(0.2)
        return real(frame, T_base_cam)

    rig.live.localizer.add_frame = hooked
    return answer


def _wait_until(condition, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.005)
    assert condition()


def test_a_request_during_a_frame_publishes_no_stale_target_after_its_clear(model_file):
    rig = Rig(model_file, n_frames=2)
    rig.frame(), rig.frame()                                            # acquired: targets latched
    answer = _request_during_next_frame(rig)
    _, stamp = rig.frame()                                              # the old depth's frame, in flight
    _wait_until(lambda: any("depth acquisition requested" in m for m in rig.infos))
    # the frame in flight published its targets before the request cleared them, never after
    assert rig.targets[-2][0] is not None and rig.targets[-2][1] is stamp
    assert rig.targets[-1][0] is None and rig.states[-1]["selected_index"] == -1
    out, _ = rig.frame()
    assert out.status is FrameStatus.ACQUIRING and rig.targets[-1][0] is None    # nothing until the new depth
    assert answer["thread"].is_alive()
    _, last = rig.frame()
    answer["thread"].join(5.0)
    r = answer["r"]
    assert r.success and r.depth is rig.live.localizer.depth and r.depth.stamp == last.t
    assert rig.targets[-1][0] is not None and rig.targets[-1][1] is last


def test_a_request_while_the_previous_acquisition_completes_waits_for_its_own_depth(model_file):
    rig = Rig(model_file, n_frames=2)
    rig.frame()                                                         # 1/2 of the start acquisition
    answer = _request_during_next_frame(rig)
    out, first = rig.frame()                                            # completes the START acquisition
    assert out.status is FrameStatus.ACQUIRED
    _wait_until(lambda: any("depth acquisition requested" in m for m in rig.infos))
    assert rig.live.localizer.depth is None and rig.targets[-1][0] is None
    time.sleep(0.1)
    assert answer["thread"].is_alive()                                  # not answered by the old depth
    rig.frame()
    _, last = rig.frame()
    answer["thread"].join(5.0)
    r = answer["r"]
    assert r.success and r.failure is None and r.depth is not None and r.depth.stamp == last.t


def test_concurrent_frames_and_requests_never_publish_targets_of_a_cleared_depth(model_file):
    """Frames and requests from two threads, free-running: every published target array after a
    clear belongs to an acquisition completed after that clear, and every successful answer
    carries a depth."""
    rig = Rig(model_file, n_frames=2, timeout=5.0)
    events, lock = [], threading.Lock()
    publish = rig.live.publish_targets

    def recording(result, stamp, selected):
        with lock:
            events.append(("targets", result))
        publish(result, stamp, selected)

    rig.live.publish_targets = recording
    info = rig.live.info

    def recording_info(fmt, *args):
        if fmt == "%s" and args and str(args[0]).startswith("depth acquired"):
            with lock:
                events.append(("acquired", None))
        info(fmt, *args)

    rig.live.info = recording_info
    stop = threading.Event()
    frame_lock = threading.Lock()

    def frames():
        while not stop.is_set():
            with frame_lock:
                rig.frame()
            time.sleep(0.001)

    feeder = threading.Thread(target=frames)
    feeder.start()
    answers = []
    try:
        for _ in range(15):
            answers.append(rig.live.request_acquisition(rate_hz=500.0))
    finally:
        stop.set()
        feeder.join(5.0)
    assert all(a.success and a.depth is not None and a.failure is None for a in answers)
    cleared = False
    for kind, result in events:
        if kind == "targets" and result is None:
            cleared = True
        elif kind == "acquired":
            cleared = False
        else:
            assert not cleared, "targets published after a clear and before a new depth"


def test_acquisition_result_has_a_depth_or_a_failure():
    with pytest.raises(ValueError):
        AcquisitionResult(None, None, "neither")
    with pytest.raises(ValueError):
        AcquisitionState(1.0, 0.0).record(FrameOutcome(FrameStatus.ACQUIRED))


def test_a_start_with_an_unusable_model_is_a_config_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("p1: 0\n")
    with pytest.raises(ConfigError, match="missing"):
        Rig(bad)


def test_hand_frames_select_one_of_two_objects_and_a_reset_starts_over(model_file):
    rig = Rig(model_file, n_frames=1, k=2)
    rig.frame(markers=TWO_BARS)
    result, _, selected = rig.targets[-1]
    assert [t.ids for t in result.targets] == [(0, 1), (2, 3)] and selected == -1
    box = result.targets[1].pixel_box
    centre = [((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)]
    assert rig.live.process_hands(Stamp(rig.t), centre) is None
    assert rig.states[-1]["count"] == 1 and "nothing selected" in rig.warnings[-1]
    rig.t += 0.1
    assert rig.live.process_hands(Stamp(rig.t), centre) == (2, 3)
    assert rig.targets[-1][2] == 1 and rig.targets[-1][0] is result    # the newest targets again, selected
    assert rig.states[-1]["selected_ids"] == [2, 3] and "object [2, 3] selected" in rig.infos[-1]
    rig.t += 0.1
    rig.live.reset_selection()
    assert rig.targets[-1][2] == -1 and rig.states[-1]["selected_ids"] is None
    assert rig.states[-1]["reason"] == "selection reset by request"


def test_acquisition_state_and_target_clearing():
    acq = AcquisitionState(timeout_s=5.0, now_s=0.0)
    assert acq.active and not acq.settled and not acq.overdue(5.0) and acq.overdue(5.1)
    acq.record(FrameOutcome(FrameStatus.FAILED, "depth acquisition failed: x"))
    assert acq.settled and acq.active and acq.failure.endswith("x")
    depth = object()                                                    # stands for the DepthEstimate
    acq.record(FrameOutcome(FrameStatus.ACQUIRED, depth=depth))
    assert not acq.active and not acq.overdue(100.0) and acq.depth is depth
    generation = acq.generation
    acq.start(10.0)
    assert acq.failure == "" and not acq.settled and acq.started_s == 10.0
    assert acq.depth is None and acq.generation == generation + 1
    clear = TargetClearing(2)
    assert clear.frame_without_target() is False                       # nothing published yet
    clear.targets_published()
    assert [clear.frame_without_target() for _ in range(3)] == [False, True, True]
    clear.cleared()
    assert clear.frame_without_target() is False
    with pytest.raises(ValueError):
        TargetClearing(0)


# ---------------------------------------------------------------------------- marker detector
class FakeDetection:
    def __init__(self, marker_id, corners):
        self.id, self.family, self.corners = marker_id, "tag36h11", np.asarray(corners, float)
        self.center = self.corners.mean(axis=0)
        self.decision_margin, self.hamming, self.duplicate = 80.0, 0, False


class FakeDetector:
    def __init__(self):
        self.detections = []

    def detect(self, image):
        return list(self.detections)


def _detector_rig(no_marker_warn_frames=2, debug=False):
    from dualgrasp.perception.markers import MarkerSizes

    clock = {"t": 0.0}
    out = {"markers": [], "debug": [], "warn": []}
    det = FakeDetector()
    live = LiveMarkerDetector(det, MarkerSizes(default_size=0.04),
                              publish_markers=lambda h, cam, obs: out["markers"].append((h, obs)),
                              publish_debug=lambda h, img: out["debug"].append((h, img.shape)),
                              debug_wanted=lambda: debug,
                              warn=lambda fmt, *a: out["warn"].append(fmt % a if a else fmt),
                              no_marker_warn_frames=no_marker_warn_frames, info_timeout_s=2.0,
                              clock=lambda: clock["t"])
    return live, det, out, clock


def test_detector_publishes_every_image_and_warns_after_frames_without_markers():
    live, det, out, _ = _detector_rig(no_marker_warn_frames=2, debug=True)
    image = np.zeros((PINHOLE.height, PINHOLE.width), np.uint8)
    frame = make_frame(T, BAR)
    det.detections = [FakeDetection(o.id, o.corners) for o in frame.markers]
    assert [o.id for o in live.process(image, PINHOLE, "h0")] == [0, 1]
    assert out["markers"][-1][0] == "h0" and out["debug"] == [("h0", (PINHOLE.height, PINHOLE.width, 3))]
    det.detections = []
    live.process(image, PINHOLE, "h1")
    assert out["markers"][-1] == ("h1", []) and out["warn"] == []    # an empty frame is published too
    live.process(image, PINHOLE, "h2")
    assert out["warn"] == ["no markers detected for 2 consecutive frames"]


def test_detector_skips_an_image_of_another_size():
    live, _, out, _ = _detector_rig()
    assert live.process(np.zeros((10, 20), np.uint8), PINHOLE, "h") == []
    assert out["markers"] == [] and out["warn"] == [f"image is 20x10 but its camera_info describes a "
                                                    f"{PINHOLE.width}x{PINHOLE.height} image: expected the same size "
                                                    f"(camera_info of another camera mode?): skipped"]


def test_camera_info_watchdog():
    live, _, out, clock = _detector_rig()
    assert live.check_camera_info() is False                           # no image at all: nothing to say
    live.image_seen()
    clock["t"] = 1.0
    assert live.check_camera_info() is True and "no camera_info with a matching stamp" in out["warn"][0]
    live.pair_seen()
    assert live.check_camera_info() is False
    clock["t"] = 4.0                                                    # images stopped too: silent
    assert live.check_camera_info() is False


def test_a_pending_selection_without_hand_frames_is_warned_by_the_periodic_check(model_file):
    """Two objects, none chosen: once no hand frame arrived for hand_timeout_s (5 s, on the
    injected clock) the periodic check warns; a hand frame restarts the count; one object (T_1)
    or a made selection is not pending."""
    rig = Rig(model_file, n_frames=1, k=2, hand_timeout=5.0)
    rig.frame(markers=TWO_BARS)                                 # t = 100.1, started at 100.0
    assert rig.live.tracker.pending
    rig.t = 105.0
    assert not rig.live.check_hands() and rig.warnings == []    # 5.0 s: not beyond the bound
    rig.t = 105.1
    assert rig.live.check_hands()
    assert rig.warnings[-1] == ("target selection pending (2 objects, none chosen) but no hand frame for 5 s "
                                "(limit 5.0 s): is hand_detector running?")
    rig.live.process_hands(Stamp(rig.t), [])                    # a hand frame (no hand in it)
    rig.t = 110.0
    assert not rig.live.check_hands()                           # 4.9 s since it
    rig.t = 110.2
    assert rig.live.check_hands()
    box = rig.targets[-1][0].targets[0].pixel_box
    centre = [((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)]
    for _ in range(2):
        rig.t += 0.1
        rig.live.process_hands(Stamp(rig.t), centre)
    assert rig.live.tracker.selected_ids == (0, 1) and not rig.live.tracker.pending
    rig.t += 60.0
    assert not rig.live.check_hands()                           # chosen: nothing awaited


def test_one_object_or_no_bound_is_never_pending_a_warning(model_file):
    rig = Rig(model_file, n_frames=1, hand_timeout=5.0)
    rig.frame()                                                 # one object: T_1, no hand needed
    rig.t += 60.0
    assert not rig.live.tracker.pending and not rig.live.check_hands()
    off = Rig(model_file, n_frames=1, hand_timeout=0.0)         # 0: never
    off.frame(markers=TWO_BARS)
    off.t += 60.0
    assert off.live.tracker.pending and not off.live.check_hands() and off.warnings == []
