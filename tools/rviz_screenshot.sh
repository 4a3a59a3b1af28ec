#!/bin/bash
# rviz screenshot of the simulated workcell during a grasp (issue 15 item 7, "See the error"):
# starts Xvfb (software OpenGL, mesa llvmpipe), `roslaunch dualgrasp sim.launch gui:=true` (rviz
# with config/sim.rviz: the robot model, the TRUE table and bars of sim_world beside the ESTIMATED
# grasp targets, the hand camera's detections), sends one grasp goal (`rosrun dualgrasp grasp`),
# waits until the grasp reaches PHASE (default descend: both arms at their pre-grasp poses over the
# bar, the camera still seeing both markers), grabs the screen (Xvfb's framebuffer file, converted by
# tools/xwd_to_png.py), prints how far each estimated grasp point is from its TRUE marker centre
# (the error the picture shows; sim_world's truth) and shuts everything down.
#
#   bash tools/rviz_screenshot.sh [OUT.png]      # default docs/images/rviz_grasp.png
#
# Environment: ERRORS (error profile, default baxter), SCENE (config/scenes/*.yaml, default
# table1_NL_d3.yaml), VARIANT (default p1_deflected), PHASE (a phase name of
# dualgrasp.control.plan.PHASE_NAMES, default descend), SETTLE_S (wall seconds after PHASE starts
# before the grab, for rviz's next frames: default 3), TIMEOUT_S (longest wait for the workcell, for
# its targets and for PHASE, each, in wall seconds: default 600).
# Optional dependencies (not installed by `make setup`): rviz and Xvfb,
#   apt-get install -y --no-install-recommends rviz xvfb
# Takes a few minutes on 2 shared cores (the workcell's simulated clock runs slower than the wall
# while rviz renders in software). Exit 0: OUT written; 1: a step failed or timed out (the message
# says which; the workcell's log is kept); 3: rviz or Xvfb missing.
set -euo pipefail
set -m   # every background job in its own process group (signals reach it, cleanup kills the group)
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DUALGRASP_ROOT"

OUT="${1:-docs/images/rviz_grasp.png}"
ERRORS="${ERRORS:-baxter}"
SCENE="${SCENE:-table1_NL_d3.yaml}"
VARIANT="${VARIANT:-p1_deflected}"
PHASE="${PHASE:-descend}"
SETTLE_S="${SETTLE_S:-3}"
TIMEOUT_S="${TIMEOUT_S:-600}"
SCREEN=1280x800x24

say() { echo "[rviz_screenshot] $*" >&2; }
fail() { say "FAILED: $*"; exit 1; }

missing=()
command -v Xvfb >/dev/null || missing+=(xvfb)
command -v rviz >/dev/null || missing+=(rviz)
if [ ${#missing[@]} -gt 0 ]; then
  say "missing: ${missing[*]} (optional dependencies of this script); install them with"
  say "  apt-get install -y --no-install-recommends rviz xvfb"
  exit 3
fi
[ -f "config/scenes/$SCENE" ] || fail "no scene config/scenes/$SCENE"

WORK="$(mktemp -d /tmp/rviz_screenshot.XXXXXX)"
xvfb_pid="" launch_pid="" grasp_pid=""

# Stops a background job's process group: SIGINT (roslaunch's and grasp's clean shutdown), then
# SIGTERM, then SIGKILL, each after a grace period [s].
stop_group() {
  local pid="$1" grace="$2" sig
  [ -n "$pid" ] || return 0
  for sig in INT TERM KILL; do
    kill -0 "$pid" 2>/dev/null || return 0
    kill -s "$sig" -- "-$pid" 2>/dev/null || true
    for _ in $(seq 1 $((grace * 10))); do
      kill -0 "$pid" 2>/dev/null || return 0
      sleep 0.1
    done
  done
}

cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  set +m   # no job notices for the groups stopped below
  stop_group "$grasp_pid" 10
  stop_group "$launch_pid" 30
  stop_group "$xvfb_pid" 5
  if [ "$rc" -ne 0 ]; then
    rm -f "$WORK/Xvfb_screen0"
    say "logs kept in $WORK (workcell.log, grasp.err, grasp.out)"
  else
    rm -rf "$WORK"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# waits until the command "$2..." succeeds, at most $1 wall seconds; fails unless roslaunch is alive
wait_until() {
  local timeout="$1" what="$2"
  shift 2
  local deadline=$((SECONDS + timeout))
  until "$@"; do
    if [ -n "$launch_pid" ] && ! kill -0 "$launch_pid" 2>/dev/null; then
      tail -n 30 "$WORK/workcell.log" >&2 || true
      fail "the workcell (roslaunch) died while waiting for $what"
    fi
    [ "$SECONDS" -lt "$deadline" ] || fail "no $what within $timeout s"
    sleep 1
  done
}

start=$SECONDS

# ---- X server: a free display (Xvfb writes its number to fd 3), the framebuffer as a file ----
Xvfb -displayfd 3 -screen 0 "$SCREEN" -fbdir "$WORK" -nocursor -nolisten tcp 3>"$WORK/display" \
  >"$WORK/xvfb.log" 2>&1 &
xvfb_pid=$!
wait_until 20 "Xvfb display" test -s "$WORK/display"
export DISPLAY=":$(tr -dc '0-9' <"$WORK/display")"
export LIBGL_ALWAYS_SOFTWARE=1 GALLIUM_DRIVER=llvmpipe
say "Xvfb on $DISPLAY ($SCREEN, software OpenGL)"

# ---- the workcell with rviz, on its own master ----
port="$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
export ROS_MASTER_URI="http://localhost:$port"
say "roslaunch dualgrasp sim.launch gui:=true errors:=$ERRORS scene:=$SCENE variant:=$VARIANT (master :$port)"
nice -n 10 roslaunch -p "$port" dualgrasp sim.launch gui:=true errors:="$ERRORS" \
  scene:="$DUALGRASP_ROOT/config/scenes/$SCENE" variant:="$VARIANT" >"$WORK/workcell.log" 2>&1 &
launch_pid=$!

has_targets() { (timeout 15 rostopic echo -n 1 /dualgrasp/targets | grep -q "marker_ids") 2>/dev/null; }
wait_until "$TIMEOUT_S" "grasp target on /dualgrasp/targets" has_targets
say "targets up after $((SECONDS - start)) s; sending the grasp goal"

# ---- one grasp; its feedback (the running phase, "[i/n] name") goes to grasp.err ----
nice -n 10 rosrun dualgrasp grasp --server-timeout 120 --timeout "$TIMEOUT_S" \
  >"$WORK/grasp.out" 2>"$WORK/grasp.err" &
grasp_pid=$!
in_phase() {
  if ! kill -0 "$grasp_pid" 2>/dev/null; then
    cat "$WORK/grasp.err" "$WORK/grasp.out" >&2 || true
    fail "the grasp ended before its phase '$PHASE'"
  fi
  grep -q "\] $PHASE\$" "$WORK/grasp.err"
}
wait_until "$TIMEOUT_S" "grasp phase '$PHASE'" in_phase
say "phase '$PHASE' after $((SECONDS - start)) s; grabbing the screen in $SETTLE_S s"
sleep "$SETTLE_S"

# ---- the screen -> PNG ----
mkdir -p "$(dirname "$OUT")"
/usr/bin/python3 tools/xwd_to_png.py "$WORK/Xvfb_screen0" "$OUT" || fail "screen grab"
say "wrote $OUT ($(du -k "$OUT" | cut -f1) KB) after $((SECONDS - start)) s"

# ---- what the picture shows: the estimated grasp points against the true marker centres ----
# (the simulated truth, sim_world's dualgrasp/sim/truth_json: this harness may read it, as the judge does)
print_error() {
  timeout 30 /usr/bin/python3 - <<'PY'
import json
import numpy as np
import rospy
from std_msgs.msg import String
from dualgrasp.msg import GraspTargetArray
rospy.init_node("rviz_screenshot_error", anonymous=True, disable_signals=True)
targets = rospy.wait_for_message("/dualgrasp/targets", GraspTargetArray, timeout=20.0)
truth = json.loads(rospy.wait_for_message("/dualgrasp/sim/truth_json", String, timeout=20.0).data)
centres = {m["id"]: np.array(m["center_base"]) for m in truth["markers"]}
for t in targets.targets:
    for side, pose, marker_id in (("left", t.left, t.left_id), ("right", t.right, t.right_id)):
        p = pose.position
        d = 1000.0 * (np.array([p.x, p.y, p.z]) - centres[marker_id])
        print(f"[rviz_screenshot] target {t.index} {side} grasp point (marker {marker_id}) - true marker centre: "
              f"dx {d[0]:+.1f} dy {d[1]:+.1f} dz {d[2]:+.1f} mm, |d| {np.linalg.norm(d):.1f} mm")
PY
}
print_error || say "(could not read the targets and the truth for the error printout)"
say "shutting down"
