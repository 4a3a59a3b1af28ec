#!/bin/bash
# The main job: the furthest stage of the pipeline that works end to end (see README).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DUALGRASP_ROOT"
exec rosrun dualgrasp perception_demo "$@"
