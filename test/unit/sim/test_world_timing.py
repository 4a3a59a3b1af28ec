"""When the world node acts and how its camera frames are stamped (dualgrasp.sim.world_timing)."""
import numpy as np
import pytest

from dualgrasp.sim.errors import RobotClock, load_profile, rng_stream, sample_robot_errors
from dualgrasp.sim.world_timing import (CAMERA_JITTER_STREAM, RenderRequest, WorldSchedule, camera_clock, camera_twist,
                                        gripper_marker_frames, gripper_render_poses, render_frame)

T0 = 1000.0


def drive(schedule, until):
    """Wake at every time the schedule names up to ``until``: yields (t, Due) (the caller may
    schedule publications between wakes)."""
    while True:
        t = schedule.next_wake()
        if t > until + 1e-9:
            return
        yield t, schedule.due(t)


def test_physics_on_the_grid_captures_from_the_start():
    s = WorldSchedule(physics_period=0.02, camera_period=0.1, latency=0.0, start=T0 + 0.005)
    log = list(drive(s, T0 + 0.3))
    physics = [round(t, 3) for t, d in log if d.physics]
    captures = [round(d.capture, 3) for _, d in log if d.capture is not None]
    assert physics[:3] == [1000.02, 1000.04, 1000.06] and len(physics) == 15
    assert captures == [1000.005, 1000.105, 1000.205]


def test_frames_are_published_latency_after_their_capture_in_order():
    s = WorldSchedule(0.02, 0.1, latency=0.08, start=T0)
    published = []
    for t, d in drive(s, T0 + 0.5):
        published += [(round(t, 3), f) for f in d.publish]
        if d.capture is not None:
            assert s.publish_later(d.capture, f"frame@{d.capture:.2f}") == pytest.approx(d.capture + 0.08)
    assert published == [(1000.08, "frame@1000.00"), (1000.18, "frame@1000.10"), (1000.28, "frame@1000.20"),
                         (1000.38, "frame@1000.30"), (1000.48, "frame@1000.40")]


def test_a_latency_longer_than_the_frame_period_keeps_frames_in_flight():
    s = WorldSchedule(0.02, 0.1, latency=0.25, start=T0)
    for t, d in drive(s, T0 + 0.2):
        if d.capture is not None:
            s.publish_later(d.capture, d.capture)
    assert s.pending == 3 and s.next_publication() == pytest.approx(T0 + 0.25)


def test_next_publication_is_the_next_capture_plus_latency_when_none_is_pending():
    s = WorldSchedule(0.02, 0.1, latency=0.08, start=T0)
    assert s.next_publication() == pytest.approx(T0 + 0.08)
    d = s.due(T0)
    assert d.capture == pytest.approx(T0)
    assert s.next_publication() == pytest.approx(T0 + 0.18)   # nothing pending: the next capture's
    s.publish_later(d.capture, "f0")
    assert s.next_publication() == pytest.approx(T0 + 0.08)


def test_a_reset_restarts_the_captures_and_keeps_frames_in_flight():
    s = WorldSchedule(0.02, 0.1, latency=0.08, start=T0)
    for t, d in drive(s, T0 + 0.15):
        if d.capture is not None:
            s.publish_later(d.capture, d.capture)
    s.reset(T0 + 0.16)
    log = list(drive(s, T0 + 0.4))
    assert [round(d.capture, 2) for _, d in log if d.capture is not None] == [1000.16, 1000.26, 1000.36]
    assert round(log[0][0], 2) <= 1000.16 and any(1000.1 in [round(f, 2) for f in d.publish] for _, d in log)


def test_a_late_wake_collapses_missed_steps():
    s = WorldSchedule(0.02, 0.1, latency=0.0, start=T0)
    d = s.due(T0 + 0.25)                          # woke late (wall clock): one step, one capture now
    assert d.physics and d.capture == pytest.approx(T0 + 0.25)
    assert s.next_wake() == pytest.approx(T0 + 0.26)


def test_schedule_arguments_are_checked():
    for bad in ((0.0, 0.1, 0.0), (0.02, 0.0, 0.0), (0.02, 0.1, -0.01)):
        with pytest.raises(ValueError):
            WorldSchedule(*bad, start=T0)


class _Renderer:
    def __init__(self):
        self.calls = []

    def render(self, T_base_camera=None, frame_index=0, object_poses=None, **extra):
        self.calls.append((T_base_camera, frame_index, object_poses, extra))
        return np.zeros((2, 2, 3), np.uint8)


def test_render_frame_passes_the_request():
    r = _Renderer()
    req = RenderRequest(np.eye(4), {"bar": np.eye(4)}, 7, T0, T0 + 0.001, extra={"exposure": 0.5})
    assert render_frame(r, req).shape == (2, 2, 3)
    T, index, poses, extra = r.calls[0]
    assert T is req.T_base_camera and index == 7 and poses is req.object_poses and extra == {"exposure": 0.5}


def test_the_camera_clock_is_the_robot_clock_with_its_own_jitter_stream():
    profile = load_profile("baxter", seed=3)
    sample = sample_robot_errors(profile)
    robot = RobotClock.from_profile(profile, sample, t0=T0)
    doc = {"clock": {"offset_s": robot.offset_s, "drift_ppm": robot.drift_ppm, "jitter_sd_s": robot.jitter_sd_s,
                     "t0_s": robot.t0}}
    cam = camera_clock(doc, sample.seed)
    assert cam.time(T0 + 5.0) == pytest.approx(robot.time(T0 + 5.0), abs=1e-12)  # same offset and drift
    ref = RobotClock(robot.offset_s, robot.drift_ppm, robot.jitter_sd_s, T0, rng_stream(3, CAMERA_JITTER_STREAM))
    stamps = [cam.stamp(T0 + 0.1 * k) for k in range(20)]
    assert stamps == [ref.stamp(T0 + 0.1 * k) for k in range(20)]  # seeded: the same stamps every run
    residual = np.array(stamps) - np.array([robot.time(T0 + 0.1 * k) for k in range(20)])
    assert np.std(residual) < 5 * robot.jitter_sd_s and np.any(residual != 0)


def test_without_a_clock_document_the_camera_clock_is_ideal():
    for doc in (None, {}, {"profile": "ideal"}):
        c = camera_clock(doc, 0)
        assert c.is_ideal and c.stamp(T0 + 1.234) == T0 + 1.234


def test_with_a_delay_a_capture_shows_the_tick_before_and_keeps_the_latency_from_it():
    s = WorldSchedule(0.02, 0.1, latency=0.08, start=T0, delay=0.01)
    d = s.due(T0)
    assert d.capture == pytest.approx(T0) and s.delay == pytest.approx(0.01)
    assert s.publication_time(T0) == pytest.approx(T0 + 0.07)      # 0.08 after the world it shows (T0 - 0.01)
    assert s.publish_later(T0, "f") == pytest.approx(T0 + 0.07)
    assert s.next_publication() == pytest.approx(T0 + 0.07)
    no_latency = WorldSchedule(0.02, 0.1, latency=0.0, start=T0, delay=0.01)
    assert no_latency.publication_time(T0) == pytest.approx(T0)      # never before the wake
    assert no_latency.next_publication() == pytest.approx(T0)


def test_camera_twist_is_the_velocity_in_the_camera_frame():
    from scipy.spatial.transform import Rotation
    R = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    T_prev = np.eye(4)
    T_prev[:3, :3], T_prev[:3, 3] = R, [0.6, 0.2, 0.3]
    v_cam, w_cam = np.array([0.05, -0.02, 0.01]), np.array([0.0, 0.2, -0.1])   # [m/s, rad/s] in the camera frame
    dt = 0.01
    T_now = T_prev.copy()
    T_now[:3, 3] += R @ v_cam * dt
    T_now[:3, :3] = R @ Rotation.from_rotvec(w_cam * dt).as_matrix()
    twist = camera_twist(T_prev, T_now, dt)
    # the translation is exact; the rotation moves the axes by 2 mrad during dt: the velocity is
    # expressed in the axes at the end, within w * dt of the start's
    np.testing.assert_allclose(twist[3:], w_cam, atol=1e-9)
    np.testing.assert_allclose(twist[:3], v_cam, atol=np.linalg.norm(v_cam) * np.linalg.norm(w_cam) * dt)
    assert not np.any(camera_twist(T_prev, T_prev, dt))


def _scene(sides):
    from types import SimpleNamespace
    return SimpleNamespace(gripper_markers=[SimpleNamespace(side=s) for s in sides])


FRAMES = {"left": "left_gripper", "right": "right_gripper_true"}


def test_gripper_marker_frames_are_those_of_the_sides_that_carry_a_marker():
    assert gripper_marker_frames(_scene([]), FRAMES) == {}
    assert gripper_marker_frames(_scene(["right"]), FRAMES) == {"right": "right_gripper_true"}
    assert list(gripper_marker_frames(_scene(["right", "left", "right"]), FRAMES).items()) == \
        [("left", "left_gripper"), ("right", "right_gripper_true")]


def test_gripper_render_poses_move_the_true_gripper_by_its_correction():
    from scipy.spatial.transform import Rotation
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [3.1, 0.1, -0.4]).as_matrix()
    T[:3, 3] = [0.6, -0.1, 0.05]
    C = np.eye(4)
    C[:3, :3] = Rotation.from_euler("z", 0.01).as_matrix()
    C[:3, 3] = [0.002, 0.0, -0.001]
    out = gripper_render_poses({"right": "right_gripper_true"}, {"right_gripper_true": T, "other": np.eye(4)},
                               {"right": C, "left": np.eye(4)})
    assert list(out) == ["right"]
    np.testing.assert_allclose(out["right"], C @ T, atol=1e-15)
    np.testing.assert_allclose(gripper_render_poses({"right": "right_gripper_true"}, {"right_gripper_true": T},
                                                    {"right": np.eye(4)})["right"], T, atol=0)
    assert gripper_render_poses({}, {}, {}) == {}


def test_render_frame_hands_the_gripper_poses_to_the_renderer():
    """The keyword sim_world puts in the request is the renderer's: the tag is drawn."""
    from dualgrasp.resources import package_file
    from dualgrasp.sim.render import SceneRenderer
    from dualgrasp.sim.scene import load_scene
    scene = load_scene(package_file("config", "scenes", "arm_alignment.yaml"))
    renderer = SceneRenderer(scene, supersample=1)
    T_base_gripper = np.diag([1.0, -1.0, -1.0, 1.0])        # pointing down: the tag's face up
    T_base_gripper[:3, 3] = [0.62, 0.19, -0.07]              # the tag about 0.25 m under the camera
    T = scene.camera.T_base_camera
    req = RenderRequest(T, {}, 1, T0, T0, extra={"gripper_poses": {"right": T_base_gripper}})
    img = render_frame(renderer, req)
    assert np.array_equal(img, renderer.render(T, frame_index=1, gripper_poses={"right": T_base_gripper}))
    assert not np.array_equal(img, renderer.render(T, frame_index=1))
