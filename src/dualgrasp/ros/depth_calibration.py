"""calibrate_depth: Eq. 1 samples at known table depths from bags (rosbag, no master) or live
from /dualgrasp/markers (a rospy node), the Eq. 2 fit per mode
(:mod:`dualgrasp.perception.calibration`), the model file (written atomically) and its plot.

:func:`run_calibration` does the whole run for :class:`CalibrationOptions`.
"""
from __future__ import annotations

import pathlib
import queue
import sys
import threading
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple, Union

import rosbag
import rospy
from std_srvs.srv import Trigger, TriggerResponse

from dualgrasp.config import load_yaml, shipped_config_path
from dualgrasp.errors import ConfigError
from dualgrasp.msg import MarkerDetectionArray
from dualgrasp.perception.calibration import (PAPER_ORDER, CalibrationCollector, calibration_configs,
                                              calibration_points, calibration_summary, fit_calibration,
                                              plot_calibration, truth_ray_points, write_calibration)
from dualgrasp.perception.detection import (Frame, check_image_matches_camera, detect_markers, find_markers,
                                            marker_setup_from_dict)
from dualgrasp.perception.hand_eye import camera_calibration_of
from dualgrasp.perception.markers import make_detector
from dualgrasp.perception.settings import PerceptionSettings
from dualgrasp.ros import bagio
from dualgrasp.ros import conversions as ros_conv

__all__ = ["CalibrationOptions", "collect_from_bag", "LiveCalibration", "run_calibration"]

Report = Callable[[str], None]


@dataclass(frozen=True)
class CalibrationOptions:
    """One calibrate_depth run.

    Attributes:
        out: the depth model file to write (its plot: the same name with .png).
        bags: (bag, true depth [m], a number or its text) pairs: every marker of the bag at that depth (marker centre Z
            in the camera frame).
        live: collect from /dualgrasp/markers instead (one table height at a time).
        depths: live: the true depths [m] in order (None: ask for each on stdin).
        order: the improved mode's Eq. 2 order, 0-3 or 'cv' (None: perception.yaml's
            ``depth.fit_order``); the paper's mode always fits its cubic.
        n_frames: Eq. 1 valid frames per depth (None: perception.yaml's ``depth.n_frames``).
        max_residual: refuse a fit whose residual RMS exceeds this [m].
        markers, perception: markers.yaml and perception.yaml (None: the shipped ones).
        image_topic, info_topic: the camera's topics in the bags.
        truth: bags: also fit the improved mode's ray correction from each bag's truth file.
        timeout: live: seconds to collect one depth.
        prompt: live: also record on Enter (stdin), not only on the ~record service.
    """

    out: str
    bags: Tuple[Tuple[str, Union[float, str]], ...] = ()
    live: bool = False
    depths: Optional[Tuple[float, ...]] = None
    order: Optional[Union[int, str]] = None
    n_frames: Optional[int] = None
    max_residual: float = 0.003
    markers: Optional[str] = None
    perception: Optional[str] = None
    image_topic: str = bagio.IMAGE_TOPIC
    info_topic: str = bagio.CAMERA_INFO_TOPIC
    truth: bool = False
    timeout: float = 60.0
    prompt: bool = True


def collect_from_bag(path, configs, detector, sizes, image_topic: str = bagio.IMAGE_TOPIC,
                     info_topic: str = bagio.CAMERA_INFO_TOPIC, calibration=None) -> CalibrationCollector:
    """Eq. 1 samples of every calibrated mode from one bag (images paired with the latest
    camera_info). ``calibration`` (a perception.hand_eye.CameraCalibration, the improved mode's
    camera_calibration_file): the improved mode's samples use its intrinsics, as it will at run
    time (the paper mode's keep camera_info's).

    Raises:
        ValueError: unreadable bag, a topic missing, or fewer than n valid frames.
    """
    collector = CalibrationCollector(configs)
    try:
        bag = rosbag.Bag(str(path))
    except (OSError, rosbag.ROSBagException) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    with bag:
        topics = bag.get_type_and_topic_info().topics
        for needed in (image_topic, info_topic):
            if needed not in topics:
                raise ValueError(f"{path} has no topic {needed}")
        info_camera = calibrated = None   # the latest camera_info's model, and the calibration's for it
        for topic, msg, _ in bag.read_messages(topics=[image_topic, info_topic]):
            if topic == info_topic:
                if collector.done:
                    continue
                info_camera = ros_conv.camera_model_from_info(msg)
                if calibration is not None and "improved" in configs:
                    calibrated = calibration.image_model(msg.width, msg.height, roi=msg.roi,
                                                         binning_x=msg.binning_x, binning_y=msg.binning_y)
                continue
            if info_camera is None or collector.done:
                continue
            stamp, frame_id = msg.header.stamp.to_sec(), ros_conv.strip_leading_slash(msg.header.frame_id)
            image = check_image_matches_camera(ros_conv.image_to_numpy(msg), info_camera)
            found = find_markers(image, detector)   # once: the corners do not depend on the intrinsics

            def frame(camera):
                return Frame(stamp, frame_id, camera,
                             detect_markers(image, camera, detector, sizes, found=found).observations)
            per_mode = {} if calibrated is None else {"improved": frame(calibrated)}
            collector.add_frame(frame(info_camera), per_mode)
    if not collector.done:
        n = next(iter(configs.values())).n_frames
        raise ValueError(f"{path}: fewer than n = {n} valid frames (valid frames per mode: {collector.counts()})")
    return collector


class LiveCalibration:
    """The live collection node (``calibrate_depth``): /dualgrasp/markers in, the service
    ``~record`` (std_srvs/Trigger) and, with ``prompt`` on a terminal, Enter start one depth.

    Args:
        configs: mode -> PipelineConfig (:func:`~dualgrasp.perception.calibration.calibration_configs`).
        prompt: also record on Enter.
    """

    def __init__(self, configs, prompt: bool = True):
        rospy.init_node("calibrate_depth")
        self.configs = configs
        self._lock = threading.Lock()
        self._collector: Optional[CalibrationCollector] = None
        self._triggers: "queue.Queue[bool]" = queue.Queue()

        def on_record(_req):
            self._triggers.put(True)
            return TriggerResponse(success=True, message="recording the next depth")

        self._sub = rospy.Subscriber("/dualgrasp/markers", MarkerDetectionArray, self._on_markers, queue_size=5)
        self._srv = rospy.Service("~record", Trigger, on_record)
        if prompt and sys.stdin.isatty():
            threading.Thread(target=self._read_stdin, daemon=True).start()

    def _read_stdin(self):
        for _ in sys.stdin:
            self._triggers.put(True)

    def _on_markers(self, msg):
        with self._lock:
            c = self._collector
            if c is None or c.done:
                return
            try:
                c.add_frame(ros_conv.frame_from_marker_array(msg))
            except ValueError as exc:
                rospy.logwarn_throttle(5.0, f"calibrate_depth: frame skipped: {exc}")

    def _wait_for_trigger(self):
        while not rospy.is_shutdown():
            try:
                self._triggers.get(timeout=0.5)
                return
            except queue.Empty:
                continue

    def collect(self, depths: Optional[Sequence[float]], timeout: float, report: Report) -> list:
        """[(true depth, collector)], one table height at a time: the heights of ``depths`` in
        order (each on a trigger), or (None) each true depth typed on stdin, empty to finish.

        Raises:
            ValueError: a depth that did not give n valid frames within ``timeout`` [s], or a
                typed depth that is not a number.
        """
        results = []
        k = 0
        while not rospy.is_shutdown():
            if depths is not None:
                if k >= len(depths):
                    break
                depth = float(depths[k])
                report(f"set the table to depth {depth:.3f} m, then press Enter or call "
                       f"{rospy.resolve_name('~record')}")
                self._wait_for_trigger()
            else:
                text = input("true depth of the table markers [m] (empty = finish): ").strip()
                if not text:
                    break
                depth = float(text)
            with self._lock:
                self._collector = CalibrationCollector(self.configs)
            deadline = rospy.get_time() + timeout
            rate = rospy.Rate(20)
            while not rospy.is_shutdown() and not self._collector.done and rospy.get_time() < deadline:
                rate.sleep()
            c = self._collector
            if not c.done:
                n = next(iter(self.configs.values())).n_frames
                raise ValueError(f"depth {depth:.3f} m: fewer than n = {n} valid frames in {timeout:.0f} s "
                                 f"({c.counts()})")
            report(f"depth {depth:.3f} m: samples {c.samples}")
            results.append((depth, c))
            k += 1
        return results


def _collect_bags(options: CalibrationOptions, configs, calibration=None) -> List[Tuple[float, CalibrationCollector]]:
    markers = options.markers or str(shipped_config_path("markers.yaml"))
    setup = marker_setup_from_dict(load_yaml(markers), markers)
    detector = make_detector(setup.detector_config)
    collected = []
    for path, depth in options.bags:
        depth = float(depth)
        if not depth > 0:
            raise ValueError(f"true depth must be > 0 m, got {depth}")
        collected.append((depth, collect_from_bag(path, configs, detector, setup.sizes, options.image_topic,
                                                  options.info_topic, calibration)))
    return collected


def _truth_rays(options: CalibrationOptions, collected):
    """(ray points, nominal camera) from the bags' truth files (--truth)."""
    ray_points, camera = [], None
    for (path, _), (_, c) in zip(options.bags, collected):
        truth_file = bagio.truth_path_for(path)
        ray_points += truth_ray_points(load_yaml(truth_file), c, str(truth_file))
        camera = c.camera
    return ray_points, camera


def run_calibration(options: CalibrationOptions, report: Report = print) -> Tuple[int, str]:
    """Collect, fit, write ``options.out`` (atomically) and its plot; progress and the result's
    summary go to ``report``.

    Returns:
        (exit code, message): 0 and '' when the model was written; 2 and why not (bad input,
        fewer than 5 depths, a residual above ``max_residual``: nothing is written then).
    """
    try:
        perception = PerceptionSettings.load(options.perception)
        n_frames = options.n_frames if options.n_frames is not None else perception.depth.n_frames
        order = options.order if options.order is not None else perception.depth.fit_order
        configs = calibration_configs(perception, n_frames)
        # the improved mode's intrinsics at run time: Eq. 2 corrects the PnP depth they give
        camera_calibration = camera_calibration_of(perception, log=lambda fmt, *a: report(fmt % a))
        if options.live:
            collected = LiveCalibration(configs, options.prompt).collect(options.depths, options.timeout, report)
            source = "live"
        else:
            collected = _collect_bags(options, configs, camera_calibration)
            source = "bags " + ", ".join(pathlib.Path(b).name for b, _ in options.bags)
    except ValueError as exc:
        return 2, str(exc)
    points = calibration_points(collected)
    ray_points, camera = [], None
    if options.truth and not options.live:
        try:
            ray_points, camera = _truth_rays(options, collected)
        except ConfigError as exc:
            return 2, f"--truth: {exc}"
    try:
        result = fit_calibration(points, {"paper": PAPER_ORDER, "improved": order}, primary="improved",
                                 max_residual=options.max_residual,
                                 note=f"calibrate_depth from {source}, n = {n_frames}",
                                 ray_points=ray_points, camera=camera)
    except ValueError as exc:
        return 2, f"fit refused: {exc}"
    out = pathlib.Path(options.out)
    write_calibration(out, result)
    png = out.with_suffix(".png")
    plot_calibration(points, result, png)
    for line in calibration_summary(result):
        report(line)
    report(f"wrote {out} and {png}")
    return 0, ""
