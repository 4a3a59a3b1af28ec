"""sim.launch and dualgrasp.launch give the perception nodes and both controllers one camera
calibration file and one mode: perception places the hand camera with that file's joint offsets
and the controllers plan the left arm with them (dualgrasp.ros.bringup.hand_camera_joint_offsets),
so the two can never disagree. The trial runner starts sim.launch with --mode and
--camera-calibration as its ``mode`` and ``camera_calibration`` args (dualgrasp.sim.experiment.workcell_args)."""
import os
import pathlib

import pytest

LAUNCH = pathlib.Path(__file__).resolve().parents[3] / "launch"
CONTROLLERS = ("/main_controller", "/aux_controller")


def launch_params(name, *args):
    return loaded_params(str(LAUNCH / name), *args)


def loaded_params(path, *args):
    """{param: value} of the launch file at ``path`` with ``args`` (name:=value), as roslaunch sets them."""
    if not os.environ.get("ROS_PACKAGE_PATH"):
        pytest.skip("workspace not sourced: run through `make test`")
    import roslaunch.config

    config = roslaunch.config.load_config_default([(path, list(args))], None, verbose=False)
    return {k: p.value for k, p in config.params.items()}


def seen(params):
    """{node: (mode, camera_calibration_file)} of the perception nodes and the controllers."""
    where = {"/target_localizer": "/target_localizer/", "/marker_detector": "/marker_detector/perception/"}
    where.update({node: f"{node}/perception/" for node in CONTROLLERS})
    return {node: (params[prefix + "mode"], params[prefix + "camera_calibration_file"])
            for node, prefix in where.items()}


@pytest.mark.parametrize("launch", ["sim.launch", "dualgrasp.launch"])
def test_perception_and_the_controllers_get_one_camera_calibration_and_mode(launch):
    default = seen(launch_params(launch))
    assert set(default.values()) == {("improved", "")}  # the shipped perception.yaml's
    given = seen(launch_params(launch, "mode:=paper", "camera_calibration:=/data/cal.yaml"))
    assert set(given.values()) == {("paper", "/data/cal.yaml")}


def test_dualgrasp_launch_gives_the_controllers_its_perception_config(tmp_path):
    config = tmp_path / "perception.yaml"
    config.write_text("mode: improved\ncamera_calibration_file: /data/site_cal.yaml\n")
    assert set(seen(launch_params("dualgrasp.launch", f"config:={config}")).values()) == {
        ("improved", "/data/site_cal.yaml")}


def test_the_trial_runners_workcell_gives_them_its_camera_calibration(tmp_path):
    """run_trials --camera-calibration FILE: the workcell launch file it writes (workcell_args over
    sim.launch) gives FILE and the mode to the perception nodes and to both controllers."""
    from argparse import Namespace

    from dualgrasp.sim.experiment import workcell_args
    from dualgrasp.sim.workcell import write_launch

    options = Namespace(table="1", camera_rate=5.0, supersample=2, mode="improved", sync_mode="stamp",
                        camera_calibration=pathlib.Path("/data/cal.yaml"))
    launch = write_launch(tmp_path / "workcell_improved.launch", workcell_args(options, "/data/depth_model.yaml"))
    assert set(seen(loaded_params(str(launch))).values()) == {("improved", "/data/cal.yaml")}
