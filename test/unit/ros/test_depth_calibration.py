"""Unit tests of dualgrasp.ros.depth_calibration on bad input (no master; fits from rendered bags:
test/unit/package/test_perception_cli.py)."""
from pathlib import Path

import numpy as np
import pytest
import rosbag
from sensor_msgs.msg import CameraInfo

from dualgrasp.config import load_yaml, shipped_config_path
from dualgrasp.perception.calibration import calibration_configs
from dualgrasp.perception.detection import marker_setup_from_dict
from dualgrasp.perception.hand_eye import CameraCalibration
from dualgrasp.perception.markers import make_detector
from dualgrasp.perception.settings import PerceptionSettings
from dualgrasp.ros import bagio
from dualgrasp.ros.depth_calibration import CalibrationOptions, collect_from_bag, run_calibration
from dualgrasp.sim.render import SceneRenderer
from dualgrasp.sim.scene import load_scene

SCENES = Path(__file__).resolve().parents[3] / "config" / "scenes"


@pytest.fixture
def info_only_bag(tmp_path):
    path = tmp_path / "info_only.bag"
    with rosbag.Bag(str(path), "w") as bag:
        bag.write("/cameras/left_hand_camera/camera_info", CameraInfo())
    return path


def test_collect_refuses_an_unreadable_bag_and_missing_topics(tmp_path, info_only_bag):
    configs = calibration_configs(PerceptionSettings.load(), 2)
    with pytest.raises(ValueError, match="cannot read"):
        collect_from_bag(tmp_path / "missing.bag", configs, None, None)
    with pytest.raises(ValueError, match="has no topic /cameras/left_hand_camera/image"):
        collect_from_bag(info_only_bag, configs, None, None)


class CountingDetector:
    """A marker detector that counts the images it is given."""

    def __init__(self, detector):
        self.detector, self.calls = detector, 0

    def detect(self, image):
        self.calls += 1
        return self.detector.detect(image)


def test_a_camera_calibration_detects_each_image_once_and_fits_its_own_intrinsics(tmp_path):
    # one rendered calibration view (table 0.48 m below the camera), five frames of it
    scene = load_scene(SCENES / "calibration.yaml", variant="h0480")
    image = SceneRenderer(scene, supersample=1).render()
    path = tmp_path / "h0480.bag"
    with rosbag.Bag(str(path), "w") as bag:
        for k in range(5):
            img, info = bagio.camera_messages(scene.camera, image, 10.0 + 0.1 * k, seq=k)
            bag.write(bagio.CAMERA_INFO_TOPIC, info, info.header.stamp)
            bag.write(bagio.IMAGE_TOPIC, img, img.header.stamp)
    setup = marker_setup_from_dict(load_yaml(shipped_config_path("markers.yaml")))
    detector = CountingDetector(make_detector(setup.detector_config))
    configs = calibration_configs(PerceptionSettings.load(), 3)
    calibration = CameraCalibration(camera=scene.camera.true_model)
    collector = collect_from_bag(path, configs, detector, setup.sizes, calibration=calibration)
    assert collector.done
    assert detector.calls == 3   # n = 3 frames, each detected once for both modes' intrinsics
    # the improved mode's PnP depth is of the calibrated (true) intrinsics, the paper mode's of
    # camera_info's (focal +1 %: depth +1 %); the marker lies 0.48 m - the bar's 0.04 m below
    improved, paper = (np.mean(list(collector.samples[m].values())) for m in ("improved", "paper"))
    assert paper / improved == pytest.approx(1.01, abs=0.002)


@pytest.mark.parametrize("depth, match", [("abc", "could not convert"), ("-0.4", "true depth must be > 0")])
def test_bad_true_depths_are_refused_before_anything_is_written(tmp_path, info_only_bag, depth, match):
    out = tmp_path / "model.yaml"
    code, message = run_calibration(CalibrationOptions(out=str(out), bags=((str(info_only_bag), depth),)))
    assert code == 2 and match in message and not out.exists()


def test_a_perception_typo_is_refused_naming_the_key_and_the_file(tmp_path, info_only_bag):
    config = tmp_path / "perception.yaml"
    config.write_text("depth: {n_frame: 5}\n")
    out = tmp_path / "model.yaml"
    code, message = run_calibration(CalibrationOptions(out=str(out), bags=((str(info_only_bag), 0.4),),
                                                       perception=str(config)))
    assert code == 2 and "'depth.n_frame'" in message and str(config) in message and not out.exists()
