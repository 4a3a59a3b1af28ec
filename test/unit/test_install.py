"""`catkin_make install` puts every executable, launch file, config and the library where
rosrun / roslaunch find them. Builds a throw-away workspace in a temporary folder."""
import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def install_space(tmp_path_factory):
    if shutil.which("catkin_make") is None:
        pytest.skip("catkin_make not installed: run through `make test`")
    ws = tmp_path_factory.mktemp("install_ws")
    (ws / "src").mkdir()
    (ws / "src" / "dualgrasp").symlink_to(REPO)
    (ws / "src" / "baxter_core_msgs").symlink_to(REPO / "baxter_core_msgs")
    env = dict(os.environ, PATH="/usr/bin:/bin:" + os.environ.get("PATH", ""))
    # A clean environment: not the development workspace of `make test`.
    for var in ("ROS_PACKAGE_PATH", "CMAKE_PREFIX_PATH", "PYTHONPATH"):
        env.pop(var, None)
    proc = subprocess.run(
        ["catkin_make", "-C", str(ws), "install", "-DPYTHON_EXECUTABLE=/usr/bin/python3", "-DCATKIN_ENABLE_TESTING=OFF"],
        cwd=ws, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=600,
    )
    assert proc.returncode == 0, proc.stdout.decode(errors="replace")[-4000:]
    return ws / "install"


@pytest.mark.slow
def test_every_script_is_installed_executable(install_space):
    scripts = sorted(p.name for p in (REPO / "scripts").iterdir() if p.is_file())
    assert scripts, "scripts/ is empty"
    for name in scripts:
        installed = install_space / "lib" / "dualgrasp" / name
        assert installed.is_file(), f"{name} not installed"
        assert os.access(installed, os.X_OK), f"{name} not executable"
        assert installed.read_text().startswith("#!"), f"{name} has no shebang"


@pytest.mark.slow
def test_launch_config_urdf_installed(install_space):
    share = install_space / "share" / "dualgrasp"
    for folder in ("launch", "config", "urdf", "data"):
        for src in (REPO / folder).rglob("*"):
            if src.is_file():
                rel = src.relative_to(REPO)
                assert (share / rel).is_file(), f"{rel} not installed"


@pytest.mark.slow
def test_library_and_messages_import_from_install_space(install_space):
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp")}
    cmd = (
        f"source {install_space}/setup.bash && cd / && /usr/bin/python3 -c "
        "'import dualgrasp, dualgrasp.camera, dualgrasp.msg, dualgrasp.srv, baxter_core_msgs.msg;"
        " print(dualgrasp.__file__)' && rospack find dualgrasp"
    )
    proc = subprocess.run(["bash", "-c", cmd], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=60)
    out = proc.stdout.decode(errors="replace")
    assert proc.returncode == 0, out
    assert str(install_space) in out
