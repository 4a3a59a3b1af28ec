#!/bin/bash
# Make the project venv (.venv, or $DUALGRASP_VENV) for the optional hand detector backends and
# install tools/requirements-hands.txt into it. The venv sees Debian's packages
# (--system-site-packages): rospy, cv2 and numpy 1.24 stay Debian's; only the pinned packages
# are added, without their declared dependencies (see the comments in the requirements file).
# Idempotent: a stamp inside the venv holds the hash of the requirements; nothing is done
# while it matches and the import check passes.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${DUALGRASP_VENV:-$ROOT/.venv}"
REQ="$ROOT/tools/requirements-hands.txt"
STAMP="$VENV/.dualgrasp-hands.sha256"
PY=/usr/bin/python3   # ROS runs only on Debian's python; the venv must be built on it

want="$( (cat "$REQ"; "$PY" -VV) | sha256sum | cut -d' ' -f1)"

check_imports() {  # the hands solution loads, and numpy is still Debian's (no second numpy)
  "$VENV/bin/python" - <<'PY'
import sys
import numpy
import mediapipe
from mediapipe.python.solutions import hands  # noqa: F401  (the legacy solutions API)
import onnx  # noqa: F401
if not numpy.__file__.startswith("/usr/lib/python3/"):
    sys.exit("a second numpy was installed in the venv: %s" % numpy.__file__)
print("[setup-venv] mediapipe %s, onnx %s, numpy %s (Debian)" % (
    mediapipe.__version__, onnx.__version__, numpy.__version__))
PY
}

if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] && check_imports >/dev/null 2>&1; then
  echo "[setup-venv] $VENV up to date"
  exit 0
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup-venv] creating $VENV"
  "$PY" -m venv --system-site-packages "$VENV"
fi
echo "[setup-venv] installing $(grep -cE '^[A-Za-z]' "$REQ") pinned packages (no dependencies)"
PIP_DISABLE_PIP_VERSION_CHECK=1 "$VENV/bin/python" -m pip install -q --no-deps -r "$REQ"
check_imports
echo "$want" >"$STAMP"
echo "[setup-venv] ready: $VENV"
