"""Unit tests of the pure Baxter mock (dualgrasp.sim.mock_robot) with injected time."""
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from dualgrasp.robot import spec
from dualgrasp.sim import mock_robot as mr
from dualgrasp.errors import DualgraspError, Shutdown, WaitTimeout
from dualgrasp.waiting import wait_for

# Baxter SDK 1.2.0 limits (baxter-sdk-facts.md section 3).
LOWER = np.array([-1.70167993878, -2.147, -3.05417993878, -0.05, -3.059, -1.57079632679, -3.059])
UPPER = np.array([1.70167993878, 1.047, 3.05417993878, 2.618, 3.059, 2.094, 3.059])
VEL = np.array([1.5, 1.5, 1.5, 1.5, 4.0, 4.0, 4.0])
NEUTRAL = np.array([0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])
DT = 0.01  # the node steps at 100 Hz


SHIPPED = mr.MockConfig.from_dict({})  # the robot settings of config/mock_baxter.yaml


def make_arm(**kw):
    values = dict(speed_ratio=SHIPPED.speed_ratio, command_timeout=SHIPPED.command_timeout_s)
    values.update(kw)
    return mr.ArmSim("left", LOWER, UPPER, VEL, q0=NEUTRAL, **values)


def make_gripper(**kw):
    values = dict(speed_pct_per_s=SHIPPED.gripper_speed_pct_per_s, calibration_s=SHIPPED.gripper_calibration_s,
                  min_gap_m=SHIPPED.gripper_min_gap_m, max_gap_m=SHIPPED.gripper_max_gap_m,
                  hardware_id=SHIPPED.left_gripper_id)
    values.update(kw)
    return mr.GripperSim(**values)


def run(arm, t0, t1, command=None):
    """Step ``arm`` from t0 to t1 at 100 Hz, re-sending ``command`` (7,) every step if given."""
    t = t0
    while t < t1 - 1e-12:
        t = round(t + DT, 9)
        if command is not None:
            assert arm.command(arm.names, command, mr.POSITION_MODE, t)
        arm.step(t)
    return t


# ---------------------------------------------------------------------------------------- arm
def test_arm_reaches_target_at_limited_speed():
    arm = make_arm(speed_ratio=0.5)
    arm.step(0.0)
    target = NEUTRAL + np.array([0.3, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    qs = [arm.q]
    t = 0.0
    for _ in range(100):
        t = run(arm, t, t + DT, command=target)
        qs.append(arm.q)
    speeds = np.abs(np.diff(qs, axis=0)) / DT
    # Per joint the speed never exceeds limit x ratio (float round-off only).
    assert np.all(speeds <= VEL * 0.5 + 1e-9)
    # s0 needs 0.3 / 0.75 = 0.4 s, w0 needs 1.0 / 2.0 = 0.5 s: both done within 1 s.
    np.testing.assert_allclose(arm.q, target, atol=1e-12)
    # s0 moved at exactly its limited speed while far from the target.
    assert speeds[5, 0] == pytest.approx(0.75, rel=1e-9)


def test_command_timeout_holds_the_arm():
    arm = make_arm(speed_ratio=1.0, command_timeout=0.2)
    arm.step(0.0)
    target = NEUTRAL.copy()
    target[0] = 1.5  # far: 1.5 rad at 1.5 rad/s takes 1 s
    assert arm.command(arm.names, target, mr.POSITION_MODE, 0.0)
    run(arm, 0.0, 1.0)
    # Moved for exactly the 0.2 s the command was valid, then held.
    assert arm.q[0] == pytest.approx(0.2 * 1.5, abs=1e-9)
    assert arm.target is None
    np.testing.assert_allclose(arm.velocity, 0.0)


def test_timeout_counts_from_the_last_command_even_between_steps():
    arm = make_arm(speed_ratio=1.0, command_timeout=0.2)
    arm.step(0.0)
    target = NEUTRAL + np.array([1.0, 0, 0, 0, 0, 0, 0])
    arm.command(arm.names, target, mr.POSITION_MODE, 0.0)
    arm.step(0.5)  # one long step: the command was valid only for 0.2 s of it
    assert arm.q[0] == pytest.approx(0.3, abs=1e-12)


def test_speed_ratio_and_timeout_setters_validate():
    arm = make_arm()
    assert arm.set_speed_ratio(2.0) == 1.0
    assert arm.set_speed_ratio(-1.0) == 0.0
    with pytest.raises(ValueError, match="speed_ratio"):
        arm.set_speed_ratio(float("nan"))
    with pytest.raises(ValueError, match="command_timeout"):
        arm.set_command_timeout(0.0)


def test_out_of_limit_command_is_clipped_and_reported():
    arm = make_arm(speed_ratio=1.0)
    arm.step(0.0)
    target = NEUTRAL.copy()
    target[3] = 5.0  # e1 upper limit 2.618
    outcome = arm.command(arm.names, target, mr.POSITION_MODE, 0.0)
    assert outcome.accepted and "left_e1" in outcome.reason
    assert arm.target[3] == pytest.approx(UPPER[3])
    run(arm, 0.0, 3.0, command=target)
    assert arm.q[3] == pytest.approx(UPPER[3])


@pytest.mark.parametrize("names,positions,mode,match", [
    (["left_s0", "bogus"], [0.0, 0.0], mr.POSITION_MODE, "unknown joint"),
    (["right_s0"], [0.0], mr.POSITION_MODE, "unknown joint"),
    (["left_s0"], [0.0, 1.0], mr.POSITION_MODE, "names but"),
    (["left_s0"], [float("nan")], mr.POSITION_MODE, "NaN"),
    (["left_s0"], [0.1], spec.VELOCITY_MODE, "mode 2"),
])
def test_bad_commands_are_rejected_and_arm_holds(names, positions, mode, match):
    arm = make_arm()
    arm.step(0.0)
    outcome = arm.command(names, positions, mode, 0.0)
    assert not outcome and match in outcome.reason
    run(arm, 0.0, 0.5)
    np.testing.assert_allclose(arm.q, NEUTRAL)


def test_partial_command_keeps_other_joints():
    arm = make_arm(speed_ratio=1.0)
    arm.step(0.0)
    t = 0.0
    for _ in range(50):
        t = round(t + DT, 9)
        arm.command(["left_w2"], [0.5], mr.RAW_POSITION_MODE, t)
        arm.step(t)
    assert arm.q[6] == pytest.approx(0.5)
    np.testing.assert_allclose(arm.q[:6], NEUTRAL[:6])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-4, 4), min_size=7, max_size=7), st.floats(0.05, 1.0))
def test_arm_never_leaves_limits_nor_exceeds_speed(target, ratio):
    arm = make_arm(speed_ratio=ratio)
    arm.step(0.0)
    q_prev = arm.q
    t = 0.0
    for _ in range(30):
        t = round(t + DT, 9)
        arm.command(arm.names, target, mr.POSITION_MODE, t)
        arm.step(t)
        q = arm.q
        assert np.all(q >= LOWER - 1e-12) and np.all(q <= UPPER + 1e-12)
        assert np.all(np.abs(q - q_prev) <= VEL * ratio * DT + 1e-12)
        q_prev = q


# ------------------------------------------------------------------------------------ gripper
def step_gripper(g, t0, t1):
    t = t0
    while t < t1 - 1e-12:
        t = round(t + DT, 9)
        g.step(t)
    return t


def test_gripper_refuses_position_commands_before_calibration():
    g = make_gripper()
    assert SHIPPED.gripper_calibration_s == 1.5
    g.step(0.0)
    for cmd, args in [("go", json.dumps({"position": 10})), ("grip", ""), ("release", "")]:
        outcome = g.command(cmd, args, 0.0)
        assert not outcome and "not calibrated" in outcome.reason
    assert g.position == 100.0 and not g.moving
    assert g.command("calibrate", "", 0.0)
    assert g.moving and not g.calibrated
    assert not g.command("go", json.dumps({"position": 10}), 0.5), "refused while calibrating"
    step_gripper(g, 0.0, 1.4)
    assert not g.calibrated
    step_gripper(g, 1.4, 1.6)  # calibration takes 1.5 s
    assert g.calibrated and g.ready and not g.moving and g.position == 100.0


def calibrated_gripper(**kw):
    g = make_gripper(**kw)
    g.calibrated = True
    g.step(0.0)
    return g


def test_gripper_go_moves_at_finite_speed():
    g = calibrated_gripper(speed_pct_per_s=100.0)
    assert g.command("go", '{"position": 40}', 0.0)
    assert g.moving
    step_gripper(g, 0.0, 0.3)
    assert g.position == pytest.approx(70.0) and g.moving
    step_gripper(g, 0.3, 0.7)
    assert g.position == pytest.approx(40.0) and not g.moving and not g.gripping and not g.missed


def test_grip_on_object_stops_at_its_width_and_sets_gripping():
    g = calibrated_gripper(min_gap_m=0.0, max_gap_m=0.04)
    g.set_object_width(0.01)  # a quarter of the stroke
    assert g.command("grip", "", 0.0)
    step_gripper(g, 0.0, 1.5)
    assert g.position == pytest.approx(25.0) and g.gripping and not g.missed and not g.moving
    assert g.finger_positions()[0] == pytest.approx(mr.FINGER_TRAVEL_M * 0.25)
    assert g.command("release", "", 1.5)
    assert not g.gripping
    step_gripper(g, 1.5, 2.5)
    assert g.position == 100.0 and not g.gripping


def test_grip_without_object_closes_fully_and_reports_missed():
    g = calibrated_gripper()
    g.command("grip", "", 0.0)
    step_gripper(g, 0.0, 1.2)
    assert g.position == 0.0 and not g.gripping and g.missed


def test_gripper_miss_fault_passes_through_the_object():
    g = calibrated_gripper()
    g.ignore_object = True
    g.set_object_width(0.02)
    g.command("grip", "", 0.0)
    step_gripper(g, 0.0, 1.2)
    assert g.position == 0.0 and g.missed and not g.gripping


def test_gripper_bad_go_args_rejected():
    g = calibrated_gripper()
    assert not g.command("go", "{}", 0.0)
    assert not g.command("go", "not json", 0.0)
    assert not g.command("go", '{"position": NaN}', 0.0)
    assert not g.command("fly", "", 0.0)
    assert g.command("go", '{"position": 500}', 0.0)  # clipped to 100, as baxter_interface does


# --------------------------------------------------------------------------- enable and faults
def arm_specs():
    return {s: mr.ArmSpec(LOWER, UPPER, VEL) for s in mr.SIDES}


def test_disabled_robot_ignores_commands_and_estop_needs_reset():
    robot = mr.MockBaxter(arm_specs(), mr.MockConfig.from_dict({"start_enabled": False, "start_calibrated": True}))
    names = robot.arms["left"].names
    out = robot.joint_command("left", names, np.ones(7) * 0.2, mr.POSITION_MODE, 0.01)
    assert not out and "disabled" in out.reason
    assert not robot.gripper_command("left", "grip", "", 0.01)
    assert robot.set_enable(True, 0.02)
    assert robot.joint_command("left", names, np.ones(7) * 0.2, mr.POSITION_MODE, 0.02)
    robot.stop(0.03, button_pressed=True)
    assert robot.state.stopped and robot.state.estop_button == mr.ESTOP_BUTTON_PRESSED
    assert robot.arms["left"].target is None, "arms hold on stop"
    out = robot.set_enable(True, 0.04)
    assert not out and "reset" in out.reason
    assert not robot.reset(0.045), "no reset while the button is pressed"
    assert robot.state.release_button() and robot.state.estop_button == spec.ESTOP_BUTTON_RELEASED
    robot.reset(0.05)
    assert not robot.state.stopped and not robot.state.enabled
    assert robot.set_enable(True, 0.06) and robot.state.accepts_commands


def test_injected_estop_fires_once_at_its_time():
    faults = mr.FaultConfig.from_dict({"estop_at_s": 1.0, "estop_release_after_s": 0.5})
    robot = mr.MockBaxter(arm_specs(), faults=faults, start_time=10.0)
    assert robot.step(10.99) == []
    assert robot.step(11.0) and robot.state.stopped
    assert robot.state.estop_button == spec.ESTOP_BUTTON_PRESSED
    out = robot.reset(11.1)  # as on the robot: no reset while the button is pressed
    assert not out and "pressed" in out.reason and robot.state.stopped
    assert robot.step(11.49) == [] and robot.state.estop_button == spec.ESTOP_BUTTON_PRESSED
    assert robot.step(11.5) and robot.state.estop_button == spec.ESTOP_BUTTON_RELEASED and robot.state.stopped
    assert robot.reset(11.6) and not robot.state.stopped and not robot.state.enabled
    assert robot.state.estop_button == spec.ESTOP_BUTTON_UNPRESSED
    assert robot.step(12.0) == [] and not robot.state.stopped


def test_software_stop_reports_button_unknown_as_the_robot_does():
    robot = mr.MockBaxter(arm_specs(), faults=mr.FaultConfig.from_dict({}), start_time=0.0)
    robot.stop(0.1)
    assert robot.state.stopped and robot.state.estop_button == spec.ESTOP_BUTTON_UNKNOWN
    assert robot.reset(0.2) and not robot.state.stopped


def test_fault_config_validation_and_decisions():
    with pytest.raises(ValueError, match="unknown key 'ik_fail_probability'"):
        mr.FaultConfig.from_dict({"ik_fail_probability": 0.5})
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        mr.FaultConfig.from_dict({"ik_failure_probability": 1.5})
    with pytest.raises(ValueError, match="ignore_commands_arm"):
        mr.FaultConfig.from_dict({"ignore_commands_arm": "middle"})
    cfg = mr.FaultConfig.from_dict({
        "ik_fail_poses": [{"min": [0.5, 0.0, 0.0], "max": [0.7, 1.0, 0.3], "side": "left"}],
        "joint_state_drop_probability": 0.3, "joint_states_stop_after_s": 2.0,
        "ignore_commands_arm": "right", "gripper_miss": "both", "seed": 7,
    })
    inj = mr.FaultInjector(cfg, start_time=0.0)
    assert inj.ik_fails("left", [0.6, 0.5, 0.1]) and not inj.ik_fails("right", [0.6, 0.5, 0.1])
    assert not inj.ik_fails("left", [0.8, 0.5, 0.1])
    drops = np.mean([inj.drop_joint_state() for _ in range(4000)])
    assert drops == pytest.approx(0.3, abs=0.03)  # 4000 Bernoulli draws: sd 0.007
    assert not inj.joint_states_stopped(1.99) and inj.joint_states_stopped(2.0)
    assert inj.ignores_commands("right") and not inj.ignores_commands("left")
    assert inj.gripper_misses("left") and inj.gripper_misses("right")
    # Seeded: the same config gives the same decisions.
    a = mr.FaultInjector(cfg, 0.0)
    b = mr.FaultInjector(cfg, 0.0)
    assert [a.drop_joint_state() for _ in range(50)] == [b.drop_joint_state() for _ in range(50)]


def test_ignore_commands_fault_and_joint_state_layout():
    robot = mr.MockBaxter(arm_specs(), faults=mr.FaultConfig.from_dict({"ignore_commands_arm": "left"}))
    out = robot.joint_command("left", robot.arms["left"].names, np.zeros(7), mr.POSITION_MODE, 0.0)
    assert not out and "ignores" in out.reason
    assert robot.joint_command("right", robot.arms["right"].names, np.zeros(7), mr.POSITION_MODE, 0.0)
    names, pos, vel = robot.joint_state()
    assert len(names) == 19 == len(pos) == len(vel)
    assert set(mr.arm_joint_names("left")) <= set(names) and "head_pan" in names
    assert "r_gripper_r_finger_joint" in names


def test_delay_line():
    line = mr.DelayLine(0.1)
    line.push(0.0, "a")
    line.push(0.05, "b")
    assert line.pop_ready(0.09) == []
    assert line.pop_ready(0.1) == ["a"]
    assert line.pop_ready(0.2) == ["b"]
    with pytest.raises(ValueError):
        mr.DelayLine(-1)


# ------------------------------------------------------------------------------------ IK rules
def fake_solver(reachable_x=1.0):
    """IK stand-in: solvable when the tip is within reachable_x of the origin; returns the seed
    (so the test sees which seed was used) unless the seed holds a NaN-free 'bad' marker 9.0."""
    def solve(T, seed):
        if np.linalg.norm(T[:3, 3]) > reachable_x or seed[0] == 9.0:
            return None
        return np.asarray(seed, dtype=float)
    return solve


def pose(x):
    T = np.eye(4)
    T[0, 3] = x
    return T


def test_ik_seed_modes_and_result_types():
    cur = np.full(7, 0.5)
    user = np.full(7, 0.1)
    bad = np.full(7, 9.0)
    solve = fake_solver()
    r = mr.solve_ik_request([("base", pose(0.5))], [user], mr.SEED_AUTO, cur, solve)
    assert r[0][0] == mr.SEED_USER and np.allclose(r[0][1], user)
    r = mr.solve_ik_request([("base", pose(0.5))], [bad], mr.SEED_AUTO, cur, solve)
    assert r[0][0] == mr.SEED_CURRENT and np.allclose(r[0][1], cur), "AUTO falls back to current"
    r = mr.solve_ik_request([("base", pose(0.5))], [bad], mr.SEED_USER, cur, solve)
    assert r[0] == (mr.RESULT_INVALID, None), "USER does not fall back"
    r = mr.solve_ik_request([("", pose(0.5))], [], mr.SEED_USER, cur, solve)
    assert r[0][0] == mr.RESULT_INVALID, "USER without a seed is invalid"
    r = mr.solve_ik_request([("base", pose(0.5))], [user], mr.SEED_CURRENT, cur, solve)
    assert r[0][0] == mr.SEED_CURRENT and np.allclose(r[0][1], cur)
    r = mr.solve_ik_request([("base", pose(0.5))], [user], spec.SEED_NS_MAP, cur, solve)
    assert r[0][0] == mr.RESULT_INVALID
    r = mr.solve_ik_request([("world", pose(0.5)), ("base", pose(2.0)), ("/base", pose(0.2))],
                            [user, user, user], mr.SEED_AUTO, cur, solve)
    assert [x[0] for x in r] == [mr.RESULT_INVALID, mr.RESULT_INVALID, mr.SEED_USER]
    r = mr.solve_ik_request([("base", pose(0.5))], [user], mr.SEED_AUTO, cur, solve, must_fail=lambda T: True)
    assert r[0][0] == mr.RESULT_INVALID


def test_twist_from_poses():
    T0 = np.eye(4)
    T1 = np.eye(4)
    T1[:3, :3] = Rotation.from_rotvec([0, 0, 0.02]).as_matrix()
    T1[:3, 3] = [0.001, -0.002, 0.0]
    v, w = mr.twist_from_poses(T0, T1, 0.01)
    np.testing.assert_allclose(v, [0.1, -0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(w, [0.0, 0.0, 2.0], atol=1e-9)
    with pytest.raises(ValueError):
        mr.twist_from_poses(T0, T1, 0.0)


# ------------------------------------------------------------------------------------- waiting
def test_wait_for_returns_value_times_out_and_stops_on_shutdown():
    calls = []
    assert wait_for(lambda: calls.append(1) or len(calls) >= 3 and "done", 1.0, rate=1000) == "done"
    with pytest.raises(WaitTimeout, match=r"0.05 s waiting for the answer \(42\)") as err:
        wait_for(lambda: False, 0.05, rate=200, description=lambda: "the answer (42)")
    assert isinstance(err.value, TimeoutError) and isinstance(err.value, DualgraspError)
    with pytest.raises(Shutdown, match="shutdown while waiting for x"):
        wait_for(lambda: False, 5.0, description="x", is_shutdown=lambda: True)
    republished = []
    with pytest.raises(WaitTimeout):
        wait_for(lambda: False, 0.05, rate=200, on_wait=lambda: republished.append(1))
    assert republished
    with pytest.raises(ValueError):
        wait_for(lambda: True, 0.0)


# ------------------------------------------------------------- client helpers without a master
def test_departure_time_finds_first_sample_beyond_threshold():
    from dualgrasp.robot.client import departure_time

    t = np.arange(10) * 0.01
    q = np.zeros((10, 7))
    q[6:, 2] = 0.02  # joint 2 leaves at sample 6
    assert departure_time(t, q, threshold=0.01) == pytest.approx(0.06)
    assert departure_time(t, np.zeros((10, 7))) is None
    assert departure_time([], np.zeros((0, 7))) is None
    with pytest.raises(ValueError):
        departure_time(t, q[:5])


def test_mock_builds_from_the_package_urdf_limits():
    from dualgrasp.robot.kinematics import load_urdf

    model = load_urdf()
    robot = mr.MockBaxter({s: mr.ArmSpec(*model.joint_limits(s)) for s in mr.SIDES})
    for side in mr.SIDES:
        np.testing.assert_allclose(robot.arms[side].lower, LOWER)
        np.testing.assert_allclose(robot.arms[side].velocity_limit, VEL)
        assert robot.arms[side].names == model.arm_joint_names(side)


# ------------------------------------------------------------------ config/mock_baxter.yaml
def _no_default_fields(cls):
    import dataclasses

    return {f.name for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}


def test_every_shipped_mock_key_is_accepted_and_has_no_default_in_code():
    from dualgrasp.config import load_yaml, shipped_config_path

    shipped = load_yaml(shipped_config_path(mr.MOCK_CONFIG))
    assert set(mr.MockSettings.keys()) == set(shipped)
    settings = mr.MockSettings.from_dict(shipped, "config/mock_baxter.yaml")
    assert repr(settings) == repr(mr.MockSettings.from_dict({}))  # numpy fields: compare the text
    assert settings.rate_hz == shipped["rate_hz"] and settings.ik_max_restarts == shipped["ik_max_restarts"]
    np.testing.assert_array_equal(settings.robot.initial_positions["left"], shipped["initial_positions"]["left"])
    assert settings.robot.gripper_ids == {"left": shipped["left_gripper_id"], "right": shipped["right_gripper_id"]}
    assert settings.faults.joint_states_stop_after_s is None and settings.faults.estop_at_s is None  # -1: never
    assert settings.faults.ik_fail_poses == () and settings.faults.gripper_miss == frozenset()
    # The yaml is the one home of these values: the dataclasses have no defaults.
    assert _no_default_fields(mr.MockConfig) == set(mr.MockConfig.keys())
    assert _no_default_fields(mr.FaultConfig) == set(mr.FaultConfig.keys())


def test_mock_params_laid_over_the_shipped_file():
    settings = mr.MockSettings.from_dict({"rate_hz": 50.0, "gripper_miss": "right", "start_calibrated": True,
                                          "initial_positions": {"left": [0.1] * 7}})
    assert settings.rate_hz == 50.0 and settings.robot_state_rate_hz == 10.0
    assert settings.faults.gripper_miss == frozenset({"right"}) and settings.robot.start_calibrated
    np.testing.assert_array_equal(settings.robot.initial_positions["left"], [0.1] * 7)
    np.testing.assert_array_equal(settings.robot.initial_positions["right"], NEUTRAL)  # the yaml's


@pytest.mark.parametrize("params, key", [
    ({"rate_hzz": 10.0}, "rate_hzz"),
    ({"initial_positions": {"middle": [0.0] * 7}}, "initial_positions.middle"),
    ({"ik_fail_poses": [{"min": [0, 0, 0], "max": [1, 1, 1], "sid": "left"}]}, "ik_fail_poses[0].sid"),
])
def test_mock_params_typo_refused_naming_key_and_source(params, key):
    from dualgrasp.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        mr.MockSettings.from_dict(params, "/mock_baxter private parameters (~)")
    assert err.value.key == key and "/mock_baxter" in str(err.value)


def test_mock_param_values_checked():
    from dualgrasp.errors import ConfigError

    with pytest.raises(ConfigError, match="rate_hz"):
        mr.MockSettings.from_dict({"rate_hz": 0.0})
    with pytest.raises(ConfigError, match="initial_positions.left"):
        mr.MockSettings.from_dict({"initial_positions": {"left": [0.0] * 6}})
    with pytest.raises(ConfigError, match="joint_state_delay_s"):
        mr.MockSettings.from_dict({"joint_state_delay_s": -0.1})


def test_mock_object_widths_and_calibration_from_the_config():
    config = mr.MockConfig.from_dict({"left_gripper_object_width": 0.02, "start_calibrated": True})
    robot = mr.MockBaxter(arm_specs(), config)
    assert robot.grippers["left"].object_width == 0.02 and robot.grippers["right"].object_width is None
    assert robot.grippers["left"].calibrated and robot.grippers["right"].hardware_id == config.right_gripper_id


# ------------------------------------------------------------------ the true robot (issue 15)
from dualgrasp.sim import errors as se  # noqa: E402


@pytest.fixture(scope="module")
def urdf_model():
    from dualgrasp.robot.kinematics import load_urdf

    return load_urdf()


def dyn_arm(tau=0.0, acc=None, speed_ratio=1.0, velocity=VEL, q0=NEUTRAL):
    return mr.ArmSim("left", LOWER, UPPER, velocity, q0=q0, speed_ratio=speed_ratio, command_timeout=100.0,
                     dynamics=se.JointDynamics(tau, acc))


def test_lag_step_response_is_first_order():
    """A fast reference (1000 rad/s) and tau = 0.1 s: q(t) = target (1 - exp(-t / tau))."""
    tau = 0.1
    arm = dyn_arm(tau=tau, velocity=np.full(7, 1000.0), q0=np.zeros(7))
    arm.step(0.0)
    target = np.zeros(7)
    target[1] = -0.5
    arm.command(arm.names, target, mr.POSITION_MODE, 0.0)
    for t in (0.05, 0.1, 0.2, 0.5):
        arm.step(t)
        expected = -0.5 * (1.0 - math.exp(-t / tau))
        # the reference needs 0.5 ms to get there: q lags the ideal response by at most 0.5 x 0.5 ms / tau
        assert arm.q[1] == pytest.approx(expected, abs=0.5 * 5e-4 / tau)
    np.testing.assert_allclose(arm.reference, target, atol=1e-12)


def test_acceleration_limited_step_is_a_trapezoid():
    """1 rad on s0 at v_max 1.5 rad/s and a = 4 rad/s^2: accelerate 0.375 s, cruise, brake; no
    overshoot; the reference's acceleration and speed never exceed the limits."""
    a, v = 4.0, 1.5
    arm = dyn_arm(acc=a, q0=np.zeros(7))
    arm.step(0.0)
    target = np.zeros(7)
    target[0] = 1.0
    arm.command(arm.names, target, mr.POSITION_MODE, 0.0)
    t, refs = 0.0, [0.0]
    while t < 1.5:
        t = round(t + DT, 9)
        arm.step(t)
        refs.append(arm.reference[0])
    refs = np.array(refs)
    vel = np.diff(refs) / DT
    assert np.max(vel) <= v + 1e-9 and np.max(refs) <= 1.0 + 1e-12
    assert np.max(np.abs(np.diff(vel))) / DT <= a + 1e-6  # braking is exact in discrete time
    t_move = 1.0 / v + v / a  # trapezoid: d/v + v/a = 1.042 s
    reached = np.flatnonzero(np.abs(refs - 1.0) < 1e-9)[0] * DT
    assert reached == pytest.approx(t_move, abs=0.03)
    assert arm.q[0] == pytest.approx(1.0, abs=1e-12)  # no lag: q is the reference


def test_hold_brakes_at_the_acceleration_limit():
    arm = dyn_arm(acc=4.0, q0=np.zeros(7))
    arm.step(0.0)
    target = np.zeros(7)
    target[0] = 1.0
    arm.command(arm.names, target, mr.POSITION_MODE, 0.0)
    arm.step(0.5)                     # at 1.5 rad/s
    arm.hold()
    q_hold = arm.q[0]
    run(arm, 0.5, 1.5)
    # braking from 1.5 rad/s at 4 rad/s^2 takes 0.375 s and 1.5^2 / 8 = 0.28 rad
    assert arm.q[0] - q_hold == pytest.approx(1.5 ** 2 / 8.0, abs=0.01)
    np.testing.assert_allclose(arm.velocity, 0.0, atol=1e-9)


def test_steady_state_error_is_where_the_joint_settles():
    arm = dyn_arm(tau=0.05, acc=4.0)
    arm.step(0.0)
    e = np.array([0.0, 0.004, 0.0, 0.002, 0.0, 0.001, 0.0])
    arm.set_steady_state_error(e)
    arm.command(arm.names, NEUTRAL, mr.POSITION_MODE, 0.0)
    arm.step(2.0)
    np.testing.assert_allclose(arm.q, NEUTRAL + e, atol=1e-9)
    np.testing.assert_allclose(arm.reference, NEUTRAL, atol=1e-12)
    # the ideal arm has none
    ideal = make_arm()
    ideal.set_steady_state_error(e)
    ideal.step(0.0)
    ideal.step(1.0)
    np.testing.assert_array_equal(ideal.q, NEUTRAL)


def scripted_trial(robot, t_end=3.0):
    """Move both arms, close both grippers on 2 cm, open: the joint states and true poses at 10 Hz."""
    names = {s: robot.arms[s].names for s in mr.SIDES}
    goal = {s: NEUTRAL + np.array([0.3, -0.2, 0.1, 0.3, 0.0, -0.2, 0.4]) for s in mr.SIDES}
    for s in mr.SIDES:
        robot.grippers[s].set_object_width(0.02)
        robot.gripper_command(s, "grip", "", 0.0)
    trace, t = [], 0.0
    while t < t_end - 1e-9:
        t = round(t + DT, 9)
        for s in mr.SIDES:
            robot.joint_command(s, names[s], goal[s], mr.POSITION_MODE, t)
            if abs(t - 2.0) < 1e-9:
                robot.gripper_command(s, "release", "", t)
        robot.step(t)
        if round(t * 100) % 10 == 0:
            _, pos, _ = robot.joint_state()
            poses = robot.true_poses() if robot.truth is not None else {}
            trace.append((pos.copy(), {k: v.copy() for k, v in poses.items()},
                          {s: robot.grippers[s].position for s in mr.SIDES}))
    return trace


def make_robot(urdf_model, profile, start_calibrated=True):
    config = mr.MockConfig.from_dict({"start_calibrated": start_calibrated})
    arms = {s: mr.ArmSpec(*urdf_model.joint_limits(s)) for s in mr.SIDES}
    truth = None if profile is None else se.TrueRobot(urdf_model, profile)
    return mr.MockBaxter(arms, config, truth=truth)


def test_ideal_profile_is_exactly_the_mock_without_errors(urdf_model):
    plain = scripted_trial(make_robot(urdf_model, None))
    ideal = scripted_trial(make_robot(urdf_model, se.load_profile("ideal")))
    assert len(plain) == len(ideal)
    for (p0, _, g0), (p1, poses, g1) in zip(plain, ideal):
        np.testing.assert_array_equal(p0, p1)
        assert g0 == g1
    robot = make_robot(urdf_model, se.load_profile("ideal"))
    for frame in mr.TRUTH_FRAMES:
        np.testing.assert_allclose(robot.true_pose(frame), robot.nominal_pose(frame), atol=1e-12)


def test_same_seed_same_trial_other_seed_other(urdf_model):
    baxter = se.load_profile("baxter")
    a = scripted_trial(make_robot(urdf_model, baxter))
    b = scripted_trial(make_robot(urdf_model, baxter))
    c = scripted_trial(make_robot(urdf_model, baxter.with_seed(1)))
    for (pa, ta, ga), (pb, tb, gb) in zip(a, b):
        np.testing.assert_array_equal(pa, pb)
        assert ga == gb
        for f in ta:
            np.testing.assert_array_equal(ta[f], tb[f])
    assert any(not np.array_equal(ta["left_gripper"], tc["left_gripper"]) for (_, ta, _), (_, tc, _) in zip(a, c))


def test_baxter_truth_differs_from_what_tf_says(urdf_model):
    """The reported joint angles put the nominal gripper within 0 of tf, the true one by the
    sampled kinematic errors (baxter: the residual of the robot's own URDF, about a mm to a cm)."""
    robot = make_robot(urdf_model, se.load_profile("baxter"))
    robot.step(0.0)
    for side in mr.SIDES:
        q = robot.arms[side].q
        np.testing.assert_allclose(robot.nominal_pose(f"{side}_gripper"), urdf_model.fk(side, q), atol=1e-12)
        shift = np.linalg.norm(robot.true_pose(f"{side}_gripper")[:3, 3] - urdf_model.fk(side, q)[:3, 3])
        assert 0.0005 < shift < 0.02
        np.testing.assert_allclose(robot.true_pose(f"{side}_gripper"), robot.truth.pose(side, q), atol=1e-12)
    with pytest.raises(ValueError, match="neither arm"):
        robot.true_pose("torso")
    with pytest.raises(ValueError, match="no true kinematics"):
        make_robot(urdf_model, None).true_pose("left_gripper")


def test_baxter_joints_settle_with_the_gravity_sag(urdf_model):
    baxter = se.load_profile("baxter")
    robot = make_robot(urdf_model, baxter)
    names = robot.arms["left"].names
    target = np.array([0.0, -0.2, 0.0, 0.2, 0.0, 0.0, 0.0])  # nearly stretched out: a large shoulder torque
    t = 0.0
    while t < 4.0:
        t = round(t + DT, 9)
        robot.joint_command("left", names, target, mr.POSITION_MODE, t)
        robot.step(t)
    err = robot.arms["left"].q - target
    expected = robot.truth.steady_state_error("left", robot.arms["left"].q)
    np.testing.assert_allclose(err, expected, atol=2e-4)   # the sag is re-evaluated every 0.01 rad of motion
    assert abs(err[1]) > 0.001                           # the shoulder sags visibly (tenths of a degree) ...
    assert np.max(np.abs(err)) <= baxter.joints.max_steady_state_error_rad + 1e-12  # ... within the bound
    _, pos, _ = robot.joint_state()                       # joint_states report what the joints do
    np.testing.assert_array_equal(pos[1:8], robot.arms["left"].q)


def test_pad_compression_and_noise_on_the_gripper(urdf_model):
    baxter = se.load_profile("baxter")
    robot = make_robot(urdf_model, baxter)
    g = robot.grippers["left"]
    g.set_object_width(0.02)
    robot.gripper_command("left", "grip", "", 0.0)
    for i in range(1, 150):
        robot.step(i * DT)
    contact = g.position_for_gap(0.02)
    squeeze = contact - g.position
    pad = se.PadErrors(baxter.gripper, baxter.seed, "left")   # the same stream: the same first draw
    assert g.gripping and squeeze == pytest.approx(100 * 2 * pad.compression_m() / g.max_gap_m, abs=1e-9)
    assert 0.5 < squeeze < 10.0                                # ~1 mm per pad is ~5 % of the 41.7 mm stroke
    g.set_object_width(None)
    robot.gripper_command("left", "go", '{"position": 50}', 1.5)
    for i in range(1, 150):
        robot.step(1.5 + i * DT)
    assert g.position != 50.0 and abs(g.position - 50.0) <= spec.GRIPPER_DEAD_ZONE_PCT


# --------------------------------------------------------------------------- slip and run-time faults (issue 17)
def gripping_robot(faults=None, t0=0.0):
    """A calibrated mock whose grippers closed on a 2 cm object (at 48 %, 0.52 s after the grip
    command at 100 %/s), stepped to ``t0`` + 0.6 s."""
    config = mr.MockConfig.from_dict({"start_calibrated": True, "left_gripper_object_width": 0.02,
                                      "right_gripper_object_width": 0.02})
    robot = mr.MockBaxter(arm_specs(), config, faults, start_time=t0)
    for side in mr.SIDES:
        assert robot.gripper_command(side, "grip", "", t0)
    t = t0
    while t < t0 + 0.6 - 1e-9:
        t = round(t + DT, 9)
        robot.step(t)
    assert all(robot.grippers[s].gripping for s in mr.SIDES)
    return robot, t


def test_gripper_slip_closes_further_and_drops_gripping():
    g = calibrated_gripper()
    g.set_object_width(0.02)
    g.command("grip", "", 0.0)
    step_gripper(g, 0.0, 1.2)
    p0 = g.position
    assert g.gripping and p0 == pytest.approx(48.0, abs=0.01)  # 2 cm of a 41.7 mm stroke
    assert g.slip(10.0)
    assert g.position == pytest.approx(p0 - 10.0) and not g.gripping and not g.missed
    assert not g.slip(10.0)  # not gripping any more: nothing happens


def test_timed_slip_after_gripping_for_a_while():
    faults = mr.FaultConfig.from_dict({"gripper_slip": "right", "gripper_slip_after_s": 0.5})
    robot, t = gripping_robot(faults)
    # the grip started at 0.52 s: slipped 0.5 s later, once
    events = []
    while t < 2.0:
        t = round(t + DT, 9)
        events += robot.step(t)
    assert events == ["fault injection: the right gripper's object slipped"]
    assert not robot.grippers["right"].gripping and robot.grippers["left"].gripping
    assert robot.grippers["right"].position == pytest.approx(48.0 - faults.gripper_slip_pct, abs=0.01)


def test_injected_slip_and_estop():
    robot, t = gripping_robot()
    assert robot.inject_slip("left", t + 0.01)
    assert not robot.grippers["left"].gripping and robot.grippers["right"].gripping
    out = robot.inject_slip("left", t + 0.02)
    assert not out and "does not grip" in out.reason
    assert robot.press_estop(t + 0.03) == "fault injection: e-stop pressed"
    assert robot.state.stopped and robot.state.estop_button == mr.ESTOP_BUTTON_PRESSED
    assert robot.state.estop_source == mr.ESTOP_SOURCE_USER
    assert robot.grippers["right"].gripping  # an e-stop does not open a gripper


def test_slip_config_defaults_and_validation():
    faults = mr.FaultConfig.from_dict({})
    assert faults.gripper_slip == frozenset() and faults.gripper_slip_after_s == 1.0
    assert faults.gripper_slip_pct == 10.0
    with pytest.raises(ValueError, match="gripper_slip"):
        mr.FaultConfig.from_dict({"gripper_slip": "middle"})
    with pytest.raises(ValueError, match="gripper_slip_pct"):
        mr.FaultConfig.from_dict({"gripper_slip_pct": 0.0})


def test_a_gripper_whose_calibration_fails_ends_in_error_not_calibrated():
    g = make_gripper()
    g.calibration_fails = True
    g.step(0.0)
    assert g.command("calibrate", "", 0.0)
    step_gripper(g, 0.0, 1.6)  # calibration takes 1.5 s
    assert g.error and not g.calibrated and not g.moving


def test_fault_settings_replaced_at_run_time():
    robot = mr.MockBaxter(arm_specs(), faults=mr.FaultConfig.from_dict({}), start_time=0.0)
    assert not any(robot.grippers[s].calibration_fails for s in spec.SIDES)
    faults = mr.FaultConfig.from_dict({"gripper_calibration_fails": "left", "camera_open_ignored": True,
                                       "camera_close_ignored": True, "clock_offset_s": 0.02})
    robot.set_faults(faults)
    assert robot.grippers["left"].calibration_fails and not robot.grippers["right"].calibration_fails
    assert faults.camera_open_ignored and faults.camera_close_ignored and faults.clock_offset_s == 0.02
    with pytest.raises(ValueError, match="camera_open_ignored must be true or false"):
        mr.FaultConfig.from_dict({"camera_open_ignored": "yes"})


def test_run_time_joint_state_gap_and_ignoring_arm():
    """The fault campaign's run-time faults: joint states stop for a given time, then resume by
    themselves (or at once with 0); an arm ignores commands until cleared."""
    robot, t = gripping_robot()
    faults = robot.faults
    assert not faults.joint_states_stopped(t)
    faults.stop_joint_states(t, 0.5)
    assert faults.joint_states_stopped(t + 0.49) and not faults.joint_states_stopped(t + 0.5)
    faults.stop_joint_states(t, 5.0)
    faults.stop_joint_states(t + 0.1, 0.0)
    assert not faults.joint_states_stopped(t + 0.1)
    names = robot.arms["right"].names
    faults.ignore_commands({"right"})
    out = robot.joint_command("right", names, np.ones(7) * 0.2, mr.POSITION_MODE, t + 0.2)
    assert not out and "right arm ignores commands" in out.reason
    assert robot.joint_command("left", robot.arms["left"].names, np.ones(7) * 0.2, mr.POSITION_MODE, t + 0.2)
    faults.ignore_commands(())
    assert robot.joint_command("right", names, np.ones(7) * 0.2, mr.POSITION_MODE, t + 0.3)
    with pytest.raises(ValueError):
        faults.ignore_commands({"middle"})


def test_clock_jumping_back_drops_the_commands_and_the_arms_hold():
    """A simulation restarting its clock (use_sim_time): the arms hold where they are (a command
    timed on the other clock is dropped) and follow new commands on the new clock at once."""
    robot, t = gripping_robot(t0=100.0)
    names = robot.arms["left"].names
    assert robot.joint_command("left", names, np.ones(7) * 0.3, mr.POSITION_MODE, t)
    robot.step(t + 0.05)
    q = robot.arms["left"].q.copy()
    events = robot.step(40.0)
    assert events == [f"time jumped back {t + 0.05 - 40.0:.2f} s: arm commands dropped, the arms hold"]
    robot.step(40.05)
    assert np.allclose(robot.arms["left"].q, q)
    assert robot.joint_command("left", names, np.ones(7) * 0.3, mr.POSITION_MODE, 40.05)
    robot.step(40.1)
    assert not np.allclose(robot.arms["left"].q, q)
    assert all(robot.grippers[s].gripping for s in mr.SIDES)


def test_steps_a_moment_out_of_order_are_no_time_jump():
    """Threads of the node step with times read a few ms apart: not a jump, the command stays."""
    robot, t = gripping_robot()
    names = robot.arms["left"].names
    assert robot.joint_command("left", names, np.ones(7) * 0.3, mr.POSITION_MODE, t)
    robot.step(t + 0.02)
    assert robot.step(t + 0.015) == []
    q = robot.arms["left"].q.copy()
    robot.step(t + 0.05)
    assert not np.allclose(robot.arms["left"].q, q)


def test_a_timed_out_command_holds_the_measured_angles_and_a_loaded_arm_sags_once_more():
    """The robot on a command timeout holds the current angles (Arm_Control_Modes wiki), not the
    command: a joint resting its steady-state error below its command rests it below the measured
    angles, twice off the command."""
    arm = dyn_arm(tau=0.02, acc=4.0, q0=np.zeros(7))
    arm.set_command_timeout(0.2)
    sag = np.full(7, -0.002)
    arm.set_steady_state_error(sag)
    arm.step(0.0)
    target = np.zeros(7)
    for k in range(100):  # a trajectory's last point, streamed for 1 s at 100 Hz
        arm.command(arm.names, target, mr.POSITION_MODE, k * 0.01)
        arm.step(k * 0.01 + 0.01)
    np.testing.assert_allclose(arm.q, target + sag, atol=1e-6)   # at rest under the command
    run(arm, 1.0, 1.15)
    np.testing.assert_allclose(arm.q, target + sag, atol=1e-6)   # the command is still valid
    run(arm, 1.15, 2.0)
    assert arm.target is None
    np.testing.assert_allclose(arm.q, target + 2 * sag, atol=1e-6)  # timed out: held where measured


def test_a_stop_holds_the_measured_angles():
    arm = dyn_arm(tau=0.02, acc=4.0, q0=np.zeros(7))
    sag = np.full(7, -0.002)
    arm.set_steady_state_error(sag)
    arm.step(0.0)
    arm.command(arm.names, np.zeros(7), mr.POSITION_MODE, 0.0)
    run(arm, 0.0, 1.0, command=np.zeros(7))
    arm.hold()
    run(arm, 1.0, 2.0)
    np.testing.assert_allclose(arm.q, 2 * sag, atol=1e-6)
