"""Unit tests of the verification's near-range reading: dualgrasp.perception.verification
(NearRangeSample), Localizer.locate_markers and LiveLocalizer.verify_markers, on the synthetic
noise-free frames of test_localizer (markers of known poses, pinhole camera).

Ground truth: the markers' true centres. The depth is acquired at 0.5 m; the near view is
0.23 m above the markers (the left pre-grasp pose), where each frame's positions must be the
true centres within 0.1 mm (noise-free frames: PnP/ray round-off), the median of noisy
positions within their spread, and frames taken before the request must not count."""
import threading
import time

import numpy as np
import pytest

from dualgrasp.perception.depth import DepthModel
from dualgrasp.perception.localizer import Localizer, PipelineConfig
from dualgrasp.perception.verification import NearRangeSample
from test_live import Rig
from test_localizer import BAR, SYNTHETIC_WIDTH, camera_pose, make_frame

NEAR = camera_pose(0.23, xy=(0.69, 0.28))  # 0.23 m above the table, near the left marker
FAR = camera_pose(0.5)
TOL = 1e-4  # [m]


@pytest.fixture
def model_file(tmp_path):
    path = tmp_path / "model.yaml"
    DepthModel.identity(valid_range=(0.2, 0.8)).save(path)
    return path


def test_sample_takes_median_and_spread_of_frames_after_the_request():
    s = NearRangeSample([0, 1], frames=3, after_stamp=10.0)
    assert not s.add(9.9, {0: [9, 9, 9]})  # taken before the request: the arm may still have moved
    for k, dx in enumerate((0.0, 0.001, -0.0005)):
        assert s.add(10.1 + k, {0: [1.0 + dx, 2.0, 3.0], 1: [0.0, 0.0, 0.0]} if k != 1 else {0: [1.0 + dx, 2.0, 3.0]})
    assert not s.complete and s.counts() == {0: 3, 1: 2}
    s.add(20.0, {0: [5, 5, 5], 1: [0.0, 0.0, 0.0003]})  # id 0 has its frames: not added
    assert s.complete
    fixes = s.fixes()
    np.testing.assert_allclose(fixes[0].position, [1.0, 2.0, 3.0])
    assert fixes[0].spread == pytest.approx(0.001) and fixes[0].frames == 3
    np.testing.assert_allclose(fixes[1].position, [0.0, 0.0, 0.0])
    assert fixes[1].spread == pytest.approx(0.0003)
    assert s.frames_seen == 4


def test_sample_refuses_bad_arguments():
    for ids, frames in (([], 3), ([1, 1], 3), ([1], 0), ([1], True)):
        with pytest.raises(ValueError):
            NearRangeSample(ids, frames, 0.0)


def test_locate_markers_from_the_near_view_gives_the_true_centres(model_file):
    config = PipelineConfig.from_perception_config({"targets": {"default_width": SYNTHETIC_WIDTH}}, mode="improved",
                                                   n_frames=2)
    loc = Localizer(config, DepthModel.identity(valid_range=(0.2, 0.8)))
    with pytest.raises(ValueError, match="no depth"):
        loc.locate_markers(make_frame(NEAR, BAR), NEAR)
    for k in range(2):
        loc.add_frame(make_frame(FAR, BAR, stamp=k), FAR)
    positions = loc.locate_markers(make_frame(NEAR, BAR, stamp=3.0), NEAR)
    assert sorted(positions) == [0, 1]
    for i, (p, _) in BAR.items():
        assert np.linalg.norm(positions[i] - p) < TOL, (i, positions[i], p)
    # a marker the acquisition did not have is left out
    extra = {**BAR, 5: ((0.62, 0.25, BAR[0][0][2]), 0.0)}
    assert 5 not in loc.locate_markers(make_frame(NEAR, extra, stamp=4.0), NEAR)


def _verify_in_thread(rig, **kw):
    answer = {}
    thread = threading.Thread(target=lambda: answer.update(r=rig.live.verify_markers([0, 1], rate_hz=200.0, **kw)))
    thread.start()
    deadline = time.monotonic() + 5.0
    while not rig.live.verifying and time.monotonic() < deadline:  # frames before the request do not count
        time.sleep(0.005)
    return thread, answer


def test_verify_markers_answers_with_frames_taken_after_the_request(model_file):
    rig = Rig(model_file)
    rig.frame(), rig.frame()  # the depth acquisition at 0.5 m
    thread, answer = _verify_in_thread(rig, frames=3, timeout_s=5.0)
    for _ in range(3):
        rig.frame(pose=NEAR)
    thread.join(5.0)
    result = answer["r"]
    assert result.complete and "located in 3 frames" in result.message
    for i, (p, _) in BAR.items():
        assert np.linalg.norm(result.fixes[i].position - p) < TOL and result.fixes[i].frames == 3
        assert result.fixes[i].spread < TOL


def test_verify_markers_times_out_with_what_it_saw(model_file):
    """The timeout runs on the frames' clock (ROS time: simulated in the workcell, where a slow
    machine slows both), not on the wall clock."""
    rig = Rig(model_file)
    rig.frame(), rig.frame()
    thread, answer = _verify_in_thread(rig, frames=3, timeout_s=1.0)
    rig.frame(markers={0: BAR[0]}, pose=NEAR)  # the right marker out of view
    time.sleep(1.2)  # more than the timeout of wall time, while ROS time stands still: still waiting
    assert thread.is_alive() and rig.live.verifying
    rig.t += 1.0
    thread.join(5.0)
    result = answer["r"]
    assert not rig.live.verifying and not result.complete and "id 0: 1/3, id 1: 0/3" in result.message
    assert sorted(result.fixes) == [0]


def test_verify_markers_without_a_depth_refuses_at_once(model_file):
    rig = Rig(model_file)
    result = rig.live.verify_markers([0, 1], frames=3, timeout_s=5.0)
    assert not result.complete and "no depth" in result.message
