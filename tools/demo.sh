#!/bin/bash
# `make demo`: the simulated Baxter workcell, headless, closed loop (after `make setup`):
# calibrates the depth model (Eq. 2) on calibration table heights, then grasps the marked bar at
# three table heights (0.30, 0.50, 0.70 m below the hand camera), printing for each the measured
# depth, the grasp-point errors, the arms' start skew, SG and RS; writes out/demo/camera_d*.png
# (the camera view with detections, /dualgrasp/debug_image) and out/demo/arm_paths.png.
# Extra arguments go to run_trials (e.g. --mode paper, --sync-mode delay).
# The perception-only demo (no ROS master) is `make demo-perception` (scripts/perception_demo).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DUALGRASP_ROOT"
exec rosrun dualgrasp run_trials --demo out/demo "$@"
