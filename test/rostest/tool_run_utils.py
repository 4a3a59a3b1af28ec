"""Running a user-facing tool from a rostest judge (the calibration checks: hand_camera_calibration_check.py,
arm_alignment_check.py): the tool is started as a user would (``roslaunch dualgrasp X.launch ...``), its
output printed into the test's log, and its one-line summary picked out for the test's figures."""
import subprocess


def run_tool(test, command, timeout_s):
    """Run ``command`` to its end within ``timeout_s`` wall seconds; returns (exit code, output), the
    output printed. A tool that does not finish fails ``test`` (a unittest.TestCase) with its output."""
    try:
        proc = subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=timeout_s)
    except subprocess.TimeoutExpired as exc:
        test.fail(f"{' '.join(command)} did not finish in {timeout_s:.0f} s:\n"
                  f"{(exc.stdout or b'').decode(errors='replace')}")
    log = proc.stdout.decode(errors="replace")
    print(log, flush=True)
    return proc.returncode, log


def tool_summary(log, marker):
    """The text after ``marker`` (up to "; wrote") on the last line of ``log`` holding it, or "(none)"."""
    found = [line for line in log.splitlines() if marker in line]
    return found[-1].split(marker, 1)[1].split("; wrote")[0].strip() if found else "(none)"
