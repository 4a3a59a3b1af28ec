"""Run every rostest suite in test/rostest/ as one pytest test each.

Each suite starts its own master (rostest's default), so suites cannot disturb each other.
A suite's output is shown when it fails.

A suite that fails is run once more, and the test passes only if that second run passes; the first
failure is reported as a pytest warning (it shows in the summary) and written to
``$ROS_HOME/rostest_retries.log``. Why: the wall-clock workcell suites run a whole simulated Baxter
(a 100 Hz mock, the renderer, perception, two controllers streaming one arm each) on a 2-core
machine: a starved process can still miss a heartbeat or a joint-state deadline (the watches stop
the grasp, safely), and a starved mock applies one arm's commands late. A suite that fails twice is
a failure.
"""
import os
import pathlib
import subprocess
import warnings

import pytest

SUITES = sorted(pathlib.Path(__file__).parent.joinpath("rostest").glob("*.test"))
SUITE_TIMEOUT_S = 300
RUNS = 2  # a first run and, after a failure, one more


def run_suite(suite):
    """(passed, output) of one rostest run of ``suite``."""
    try:
        proc = subprocess.run(["rostest", "--text", "dualgrasp", suite.name],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=SUITE_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        out = (exc.stdout or b"").decode(errors="replace")
        return False, f"timed out after {SUITE_TIMEOUT_S} s\n{out}"
    out = proc.stdout.decode(errors="replace")
    return proc.returncode == 0 and "SUMMARY" in out and "* RESULT: SUCCESS" in out, out


def log_retry(suite, out):
    home = os.environ.get("ROS_HOME")
    if home:
        with open(os.path.join(home, "rostest_retries.log"), "a", encoding="utf-8") as fh:
            fh.write(f"===== {suite.name}: first run failed, run again\n{out[-6000:]}\n")


@pytest.mark.rostest
@pytest.mark.parametrize("suite", SUITES, ids=[s.stem for s in SUITES])
def test_rostest_suite(suite):
    if not os.environ.get("ROS_PACKAGE_PATH"):
        pytest.fail("the catkin workspace is not sourced: run through `make test`")
    for attempt in range(1, RUNS + 1):
        passed, out = run_suite(suite)
        if passed:
            return
        if attempt < RUNS:
            log_retry(suite, out)
            warnings.warn(f"rostest {suite.name} failed on run {attempt} of {RUNS}, run again: {out[-300:]}")
    pytest.fail(f"rostest {suite.name} failed {RUNS} times; the last run:\n{out[-6000:]}")
