"""config/grasp.yaml is the one home of the plan and controller settings: every key it ships is
accepted, every key it documents has no default in code, partial mappings are laid over it, and
unknown keys are refused with a ConfigError naming the dotted key and the file."""
import dataclasses

import numpy as np
import pytest
import yaml

from dualgrasp.config import load_yaml, shipped_config, shipped_config_path
from dualgrasp.control.settings import (GRASP_CONFIG, ControllerSettings, GraspPlanConfig, load_controller_settings,
                                        load_grasp_config, load_grasp_file)
from dualgrasp.errors import ConfigError

SHIPPED = shipped_config(GRASP_CONFIG)


def _fields(cls, with_default):
    out = set()
    for f in dataclasses.fields(cls):
        has_default = f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        if has_default == with_default:
            out.add(f.name)
    return out


def test_every_shipped_key_is_accepted():
    assert set(SHIPPED) == {"plan", "controller", "verify"}  # verify: tested in test_verification.py
    plan, settings = load_grasp_file(shipped_config_path(GRASP_CONFIG))
    for key, value in SHIPPED["plan"].items():
        np.testing.assert_allclose(np.asarray(getattr(plan, key), dtype=float), np.asarray(value, dtype=float),
                                   err_msg=f"plan.{key}")
    for key, value in SHIPPED["controller"].items():
        assert getattr(settings, key) == value, f"controller.{key}"


def test_documented_settings_have_their_default_only_in_the_yaml():
    # The dataclasses' defaults: only what the yaml does not hold (table_z: unset = None, since ROS
    # parameters cannot hold null).
    assert _fields(GraspPlanConfig, with_default=False) == set(SHIPPED["plan"])
    assert _fields(GraspPlanConfig, with_default=True) == {"table_z"}
    assert GraspPlanConfig.__dataclass_fields__["table_z"].default is None
    assert _fields(ControllerSettings, with_default=False) == set(SHIPPED["controller"])
    assert _fields(ControllerSettings, with_default=True) == set()


def test_values_used_are_the_yaml_values():
    plan = load_grasp_config()
    assert plan.holding_cartesian_speed == SHIPPED["plan"]["holding_cartesian_speed"] == 0.075
    np.testing.assert_array_equal(plan.place_offset, [0.0, 0.05, 0.0])
    assert load_controller_settings() == ControllerSettings.from_dict({})


def test_partial_mappings_are_laid_over_the_shipped_file():
    plan = GraspPlanConfig.from_dict({"lift_height": 0.12, "place_offset": [0.0, 0.0, 0.0]})
    assert plan.lift_height == 0.12 and plan.approach_height == SHIPPED["plan"]["approach_height"]
    np.testing.assert_array_equal(plan.start_left, SHIPPED["plan"]["start_left"])
    np.testing.assert_array_equal(plan.place_offset, [0.0, 0.0, 0.0])
    settings = ControllerSettings.from_dict({"sync_mode": "delay"})
    assert settings.sync_mode == "delay" and settings.delay == SHIPPED["controller"]["delay"]


def _write(tmp_path, doc):
    path = tmp_path / "grasp.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("doc, key", [
    ({"plan": {"aproach_height": 0.1}}, "plan.aproach_height"),
    ({"controller": {"sync_mod": "delay"}}, "controller.sync_mod"),
    ({"plna": {}}, "plna"),
])
def test_a_typo_is_refused_naming_key_and_file(tmp_path, doc, key):
    path = _write(tmp_path, doc)
    with pytest.raises(ConfigError) as err:
        load_grasp_file(path)
    assert err.value.key == key and err.value.source == str(path)
    assert f"unknown key '{key}'" in str(err.value) and str(path) in str(err.value)


def test_a_typo_gets_a_hint():
    with pytest.raises(ConfigError, match=r"did you mean 'plan\.approach_height'"):
        GraspPlanConfig.from_dict({"aproach_height": 0.1}, "~")


def test_invalid_values_name_the_file(tmp_path):
    path = _write(tmp_path, {"plan": {"speed_ratio": 1.5}})
    with pytest.raises(ConfigError, match="speed_ratio must be in") as err:
        load_grasp_file(path)
    assert err.value.source == str(path) and err.value.key == "plan"
    with pytest.raises(ConfigError, match="'plan' must be a mapping"):
        load_grasp_file(_write(tmp_path, {"plan": [1, 2]}))


def test_a_partial_file_keeps_the_shipped_rest(tmp_path):
    plan, settings = load_grasp_file(_write(tmp_path, {"plan": {"approach_height": 0.2}}))
    assert plan.approach_height == 0.2 and plan.lift_height == SHIPPED["plan"]["lift_height"]
    assert settings == load_controller_settings()
    assert load_yaml(shipped_config_path(GRASP_CONFIG)) == SHIPPED


def test_arm_alignment_file_is_none_by_default_and_a_path_is_expanded(tmp_path, monkeypatch):
    assert SHIPPED["controller"]["arm_alignment_file"] == ""
    assert load_controller_settings().arm_alignment_file == ""  # '': plan on the URDF as it is
    monkeypatch.setenv("HOME", str(tmp_path))
    settings = ControllerSettings.from_dict({"arm_alignment_file": "~/.ros/arm_alignment.yaml"})
    assert settings.arm_alignment_file == str(tmp_path / ".ros" / "arm_alignment.yaml")
    assert ControllerSettings.from_dict({"arm_alignment_file": "/data/a.yaml"}).arm_alignment_file == "/data/a.yaml"
    path = _write(tmp_path, {"controller": {"arm_alignment_file": "/data/b.yaml"}})
    assert load_grasp_file(path)[1].arm_alignment_file == "/data/b.yaml"


@pytest.mark.parametrize("bad", [None, 1, ["a.yaml"]])
def test_arm_alignment_file_must_be_a_string(tmp_path, bad):
    path = _write(tmp_path, {"controller": {"arm_alignment_file": bad}})
    with pytest.raises(ConfigError, match="arm_alignment_file must be a path") as err:
        load_grasp_file(path)
    assert err.value.source == str(path)
