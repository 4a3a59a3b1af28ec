"""Every file the package ships in config/ has one strict loader, loads with it, and refuses a
typo naming the key and the file (issue 13: one home for every default, no silently ignored key).

A new YAML file in config/ without an entry in LOADERS fails `test_every_shipped_file_has_a_loader`:
register its loader here when you add one. The README's parameter section is checked too: every
``file.yaml: key.path`` it documents exists in that file.
"""
import fnmatch
import pathlib
import re

import pytest
import yaml

from dualgrasp.config import load_yaml
from dualgrasp.errors import ConfigError

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIG = ROOT / "config"
TYPO = "no_such_key_typo"


def _grasp(path):
    from dualgrasp.control.settings import load_grasp_file
    return load_grasp_file(path)


def _gripper(path):
    from dualgrasp.robot.end_effector import load_gripper_config
    return load_gripper_config(load_yaml(path), str(path))


def _preflight(path):
    from dualgrasp.robot.preflight import load_preflight_settings
    return load_preflight_settings(load_yaml(path), str(path))


def _hands(path):
    from dualgrasp.perception.hands.settings import HandsConfig
    return HandsConfig.from_mapping(load_yaml(path), str(path))


def _mock(path):
    from dualgrasp.sim.mock_robot import MockSettings
    return MockSettings.from_dict(load_yaml(path), str(path))


def _board(path):
    from dualgrasp.perception.hand_eye import load_board
    return load_board(path)


def _hand_camera(path):
    from dualgrasp.perception.hand_eye import load_hand_eye_settings
    from dualgrasp.robot.view_poses import load_view_settings
    return load_view_settings(path), load_hand_eye_settings(path)


def _arm_alignment(path):
    from dualgrasp.perception.arm_alignment import load_arm_alignment_settings
    from dualgrasp.robot.presentation_poses import load_presentation_settings
    load_presentation_settings(path)
    return load_arm_alignment_settings(path)


def _perception(path):
    from dualgrasp.perception.selection import SelectionSettings
    from dualgrasp.perception.settings import PerceptionSettings
    data = load_yaml(path)
    selection = SelectionSettings.from_mapping(data.get("selection"), str(path))
    return PerceptionSettings.from_mapping(data, str(path)), selection


def _markers(path):
    from dualgrasp.perception.detection import marker_setup_from_dict
    return marker_setup_from_dict(load_yaml(path), str(path))


def _depth_model(path):
    from dualgrasp.perception.depth import check_depth_model_file
    return check_depth_model_file(load_yaml(path), str(path))


def _error_profile(path):
    from dualgrasp.sim.errors import load_profile
    return load_profile(path)


def _scene(path):
    from dualgrasp.sim.scene import load_scene
    return load_scene(path)


#: config/ glob -> the loader the package uses for it (the same function the nodes call).
LOADERS = {
    "grasp.yaml": _grasp,
    "gripper.yaml": _gripper,
    "preflight.yaml": _preflight,
    "hands.yaml": _hands,
    "mock_baxter.yaml": _mock,
    "mock_profiles/*.yaml": _mock,  # a profile is laid over mock_baxter.yaml, as the launch file loads both
    "calibration_board.yaml": _board,
    "hand_camera_calibration.yaml": _hand_camera,
    "arm_alignment.yaml": _arm_alignment,
    "perception.yaml": _perception,
    "markers.yaml": _markers,
    "depth_model.yaml": _depth_model,
    "sim_errors/*.yaml": _error_profile,
    "scenes/*.yaml": _scene,
}

SHIPPED = sorted(str(p.relative_to(CONFIG)) for p in CONFIG.rglob("*.yaml"))


def loader_for(relative: str):
    matches = [fn for pattern, fn in LOADERS.items() if fnmatch.fnmatch(relative, pattern)]
    assert len(matches) == 1, f"config/{relative}: {len(matches)} loaders registered in {__file__}"
    return matches[0]


def test_every_shipped_file_has_a_loader():
    assert SHIPPED, "no config files found"
    for relative in SHIPPED:
        loader_for(relative)


@pytest.mark.parametrize("relative", SHIPPED)
def test_shipped_file_loads(relative):
    loader_for(relative)(CONFIG / relative)


def _first_section(data: dict):
    """The first top-level key holding a non-empty mapping (a typo there is nested), else None
    (an empty one, like depth_model.yaml's cv_rms, is free-form data)."""
    return next((k for k, v in data.items() if isinstance(v, dict) and v), None)


TYPO_CASES = [r for r in SHIPPED if not r.startswith("scenes/")] + ["scenes/table1_base.yaml"]


@pytest.mark.parametrize("nested", [False, True], ids=["top", "nested"])
@pytest.mark.parametrize("relative", TYPO_CASES)
def test_a_typo_is_refused_naming_key_and_file(relative, nested, tmp_path):
    data = load_yaml(CONFIG / relative)
    target, where = data, TYPO
    if nested:
        name = _first_section(data)
        if name is None:
            pytest.skip(f"config/{relative} has no nested section")
        target, where = data[name], f"{name}.{TYPO}"
    target[TYPO] = 1
    bad = tmp_path / pathlib.Path(relative).name
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as info:
        loader_for(relative)(bad)
    message = str(info.value)
    assert TYPO in message, message
    assert where in message or TYPO in message
    assert bad.name in message, f"the error does not name the file: {message}"


DOCUMENTED = re.compile(r"`(?P<file>[a-z_/]+\.yaml)`\s*:\s*`(?P<key>[a-z_0-9.]+)`")


def documented_keys():
    text = (ROOT / "README.md").read_text()
    return sorted({(m["file"], m["key"]) for m in DOCUMENTED.finditer(text)})


def test_readme_documents_parameters():
    assert len(documented_keys()) >= 10, "README's parameter section lists too few `file.yaml`: `key` entries"


@pytest.mark.parametrize("file,key", documented_keys())
def test_documented_key_exists(file, key):
    node = load_yaml(CONFIG / file)
    for part in key.split("."):
        assert isinstance(node, dict) and part in node, f"README documents {file}: {key}, which the file lacks"
        node = node[part]
