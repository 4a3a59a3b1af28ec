"""Run every rostest suite in test/rostest/ as one pytest test each.

Each suite starts its own master (rostest's default), so suites cannot disturb each other.
A suite's output is shown when it fails.
"""
import os
import pathlib
import subprocess

import pytest

SUITES = sorted(pathlib.Path(__file__).parent.joinpath("rostest").glob("*.test"))
SUITE_TIMEOUT_S = 300


@pytest.mark.rostest
@pytest.mark.parametrize("suite", SUITES, ids=[s.stem for s in SUITES])
def test_rostest_suite(suite):
    if not os.environ.get("ROS_PACKAGE_PATH"):
        pytest.fail("the catkin workspace is not sourced: run through `make test`")
    proc = subprocess.run(
        ["rostest", "--text", "dualgrasp", suite.name],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=SUITE_TIMEOUT_S,
    )
    out = proc.stdout.decode(errors="replace")
    assert proc.returncode == 0, f"rostest {suite.name} failed:\n{out[-6000:]}"
    assert "SUMMARY" in out and "* RESULT: SUCCESS" in out, f"rostest {suite.name}: no success summary:\n{out[-4000:]}"
