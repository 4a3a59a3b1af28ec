"""The auxiliary controller's parameters (dualgrasp.ros.aux_controller, no master)."""
import pytest

from dualgrasp.config import shipped_config
from dualgrasp.errors import ConfigError
from dualgrasp.ros import aux_controller as ac

SOURCE = "/aux_controller private parameters (~)"


def test_the_shipped_file_as_launch_loads_it():
    params = ac.AuxControllerParams.from_params(shipped_config("grasp.yaml"), SOURCE)
    assert params.side == "right" and params.settings.sync_mode == "stamp"
    assert not params.wait_for_preflight
    assert ac.AuxControllerParams.from_params({"wait_for_preflight": True}, SOURCE).wait_for_preflight


@pytest.mark.parametrize("params, key", [({"sied": "left"}, "sied"), ({"side": "middle"}, "side"),
                                         ({"plan": {"aproach_height": 0.1}}, "plan.aproach_height"),
                                         ({"controller": {"dealy": 0.1}}, "controller.dealy"),
                                         ({"wait_for_preflight": 1}, "wait_for_preflight")])
def test_bad_parameters_are_refused(params, key):
    with pytest.raises(ConfigError) as err:
        ac.AuxControllerParams.from_params(params, SOURCE)
    assert err.value.key == key and err.value.source == SOURCE


def test_a_bad_gripper_key_names_the_gripper_section():
    with pytest.raises(ConfigError, match="tool_ofset") as err:
        ac.AuxControllerParams.from_params({"gripper": {"tool": {"tool_ofset": {}}}}, SOURCE)
    assert err.value.key == "tool.tool_ofset" and err.value.source == f"{SOURCE} (gripper)"


def test_main_exits_2_on_bad_parameters():
    assert ac.main(params={"controller": {"dealy": 0.1}}, source=SOURCE, init_node=lambda name: None) == 2


def test_perception_parameters_as_the_mains(tmp_path):
    """~perception as the main controller's (the hold watch plans both arms on one model); a typo
    is refused, and an unreadable camera calibration in the improved mode stops the node (exit 2)."""
    p = ac.AuxControllerParams.from_params({"perception": {"mode": "paper", "camera_calibration_file": "x"}}, SOURCE)
    assert p.perception.mode == "paper" and p.perception.camera_calibration_file == "x"
    with pytest.raises(ConfigError, match="moed") as err:
        ac.AuxControllerParams.from_params({"perception": {"moed": "paper"}}, SOURCE)
    assert err.value.source == f"{SOURCE} (perception)"
    missing = {"perception": {"mode": "improved", "camera_calibration_file": str(tmp_path / "missing.yaml")}}
    assert ac.main(params=missing, source=SOURCE, init_node=lambda name: None) == 2
