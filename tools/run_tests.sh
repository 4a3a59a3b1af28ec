#!/bin/bash
# Every test: pytest unit tests and every rostest suite (test/rostest/*.test, each run by
# test/test_rostest_suites.py), in one pytest run whose last line is its summary.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DUALGRASP_ROOT"
# Results of this run only.
rm -rf "$ROS_HOME/test_results"
exec /usr/bin/python3 -m pytest -p no:cacheprovider "$@"
