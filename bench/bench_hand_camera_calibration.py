#!/usr/bin/python3
"""Hand camera calibration in the simulated workcell (dualgrasp.sim.hand_eye_experiment): the
camera-to-hand error and the intrinsics error before (URDF + the robot's camera_info) and after
calibration, against the number of views, for several robots (seeds) of the ``baxter`` and
``ideal`` error profiles; the floor the arm's own errors set; the hand-eye methods; the joint
refinement. Writes bench/results/hand_camera_calibration.md (and .json beside it).

Each (profile, seed) renders one session of max(--views) views; the n-view set is the first n of
the view selection (robot.view_poses: farthest-point order), calibrated on its own. The figures
are of the estimation with the quality gates off (so that 5 views give numbers too); the
"shipped gates" column says what the shipped gates (config/hand_camera_calibration.yaml) decide.

    /usr/bin/python3 bench/bench_hand_camera_calibration.py [--seeds 0 1 2 3 4] [--views 5 10 15 25]
"""
import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

from dualgrasp.perception.hand_eye import (CalibrationRefused, check_joint_offsets, check_quality,  # noqa: E402
                                           load_hand_eye_settings)
from dualgrasp.sim.errors import load_profile  # noqa: E402
from dualgrasp.sim.hand_eye_experiment import (calibrate_session, default_calibration_error,  # noqa: E402
                                               simulate_session)

TARGETS = {"baxter": {"xyz_mm": 2.0, "rot_deg": 0.2, "floor_ratio": 1.5},
           "ideal": {"xyz_mm": 0.3, "rot_deg": 0.05}}
PP_TARGET_PX, FOCAL_TARGET_PCT, TARGET_VIEWS = 0.5, 0.1, 15
#: the left arm joints whose zeros the joint-offset runs estimate (s0, w2: not identifiable from a board)
JOINT_OFFSETS = ("left_s1", "left_e0", "left_e1", "left_w0", "left_w1")


def gate_verdict(result, shipped):
    """What the shipped gates say about a run (computed from its figures)."""
    cal = result.calibration
    if cal is None:
        return result.refusal.split(":")[0]
    try:
        check_quality(len(cal.views), shipped, spread_deg=cal.rotation_spread_deg,
                      reprojection_rms_px=cal.intrinsics.rms_px, board_spread_mm=cal.residual.point_rms_mm)
    except CalibrationRefused as exc:
        return exc.reason.value
    return "pass"


def joint_offset_verdict(result, shipped):
    """The shipped gates (with the joint-offset ones) on a run that estimated the joint zeros."""
    verdict = gate_verdict(result, shipped)
    if verdict != "pass" or result.calibration is None or result.calibration.joint_fit is None:
        return verdict
    try:
        check_joint_offsets(result.calibration.joint_fit, shipped)
    except CalibrationRefused as exc:
        return exc.reason.value
    return "pass"


def run(profiles, seeds, views, refine_views, joint_offset_views=()):
    shipped = load_hand_eye_settings()
    open_gates = shipped.with_gates_off()
    refined = dataclasses.replace(open_gates, refine_jointly=True)
    with_zeros = dataclasses.replace(shipped, joint_offsets=JOINT_OFFSETS)
    rows = []
    for profile in profiles:
        for seed in seeds:
            t0 = time.time()
            session = simulate_session(profile, seed, max(views))
            t_render = time.time() - t0
            for n in views:
                t1 = time.time()
                r = calibrate_session(session, n, open_gates)
                row = {"profile": profile, "seed": seed, "views": n, "before": r.before, "after": r.after,
                       "floor": r.floor, "refusal": r.refusal, "gates": gate_verdict(r, shipped),
                       "seconds": round(time.time() - t1, 1), "render_s": round(t_render, 1)}
                if r.calibration is not None:
                    cal = r.calibration
                    row.update(method=cal.method, reprojection_rms_px=cal.intrinsics.rms_px,
                               board_spread_mm=cal.residual.point_rms_mm,
                               rotation_spread_deg=[float(v) for v in cal.rotation_spread_deg],
                               per_method=r.extras["per_method"], tags=int(sum(r.extras["tags_per_view"])),
                               plane_error_mm=r.extras["board_plane_error_mm"])
                if n in refine_views:
                    rr = calibrate_session(session, n, refined)
                    row["refined"] = rr.after
                if n in joint_offset_views:
                    rj = calibrate_session(session, n, with_zeros.with_gates_off())
                    row["joint_offsets"] = {"after": rj.after, "recovery": rj.extras.get("joint_offsets"),
                                            "gates": joint_offset_verdict(rj, with_zeros),
                                            "rms_px": rj.calibration.joint_fit.rms_after_px}
                    print(f"  with the joint zeros: camera spread {r.after['spread_mm']:.3f} mm "
                          f"{r.after['spread_deg']:.3f} deg -> {rj.after['spread_mm']:.3f} mm "
                          f"{rj.after['spread_deg']:.3f} deg; zeros error "
                          f"{np.round(rj.extras['joint_offsets']['error_deg'], 4).tolist()} deg", flush=True)
                rows.append(row)
                print(f"{profile} seed {seed} views {n}: after {r.after.get('xyz_mm', float('nan')):.3f} mm "
                      f"{r.after.get('rot_deg', float('nan')):.3f} deg, floor {r.floor['xyz_mm']:.3f} mm "
                      f"{r.floor['rot_deg']:.3f} deg, pp {r.after.get('pp_px', float('nan')):.3f} px, "
                      f"f {r.after.get('focal_pct', float('nan')):.4f} %, gates {row['gates']}", flush=True)
    return rows


def _stat(rows, part, key, fn):
    vals = [r[part][key] for r in rows if key in r.get(part, {})]
    return fn(vals) if vals else float("nan")


def med(v):
    return float(np.median(v))


def mx(v):
    return float(np.max(v))


def floor_from_profile(profile):
    """The profile's arm errors that reach tf's hand pose (what the floor comes from)."""
    p = load_profile(profile)
    k = p.kinematics
    return (f"joint-zero offsets sd {math.degrees(float(np.max(k.joint_zero_offset_sd_rad))):.2f} deg per joint, "
            f"mount offsets sd {1e3 * np.asarray(k.mount_xyz_sd_m)} mm / "
            f"{np.degrees(np.asarray(k.mount_rpy_sd_rad)).round(2)} deg "
            f"(mean {1e3 * np.asarray(k.mount_xyz_mean_m)} mm), "
            f"camera on the hand sd {1e3 * np.asarray(k.camera_xyz_sd_m)} mm / "
            f"{np.degrees(np.asarray(k.camera_rpy_sd_rad)).round(2)} deg")


def write_markdown(rows, path, seeds, views, wall_s):
    lines = ["# Hand camera calibration in the simulated workcell", "",
             "`bench/bench_hand_camera_calibration.py` (dualgrasp.sim.hand_eye_experiment). Per robot (error "
             f"profile + seed; seeds {', '.join(map(str, seeds))}): the left arm moves the hand camera through the "
             "generated views (config/hand_camera_calibration.yaml `views`: 0.40 m +- 15 % from the board, tilt up "
             "to 30 deg about the camera's x and y, roll up to 45 deg, aim within 8 cm of the board centre; IK on "
             "the nominal URDF) over the shipped board (config/calibration_board.yaml: 8 x 6 tag36h11, 50 mm, "
             "spacing 0.3) lying on the table; each view is rendered at the TRUE camera pose (true FK: mount and "
             "joint-zero offsets, the true camera on the hand) through the TRUE intrinsics (1280x800, sensor "
             "noise 2 DN, blur 0.6 px); the hand pose recorded is tf's (nominal FK of the encoder angles, which "
             "include the arm's sag). The robot's camera_info is off by "
             f"{default_calibration_error()} (config/scenes/table1_base.yaml's defaults).", "",
             "Errors: camera-to-hand (`left_hand` -> `left_hand_camera`) against the true one, translation [mm] / "
             "rotation [deg]; principal point distance [px]; focal length, the larger of fx, fy [%]. *before* = "
             "URDF + camera_info; *after* = calibrated (quality gates off, so that 5 views give figures too). "
             "Medians over the seeds, worst in brackets.", "",
             "**The floor**: tf's hand pose differs from the true one by the arm's own errors; the hand-eye "
             "fit absorbs their part that is constant over the views (the mount offset goes into the board's pose "
             "in base, a w2 zero offset into the camera rotation) but not the configuration-dependent rest. The "
             "floor is the camera-to-hand error the same estimator reaches when fed the TRUE board poses (no "
             "image, no noise) with the recorded hand poses, per seed and view set. `baxter` profile: "
             + floor_from_profile("baxter") + "; the sag (gravity_model_error 5 %) is in the encoder angles, so "
             "it moves the arm but does not make tf wrong in this model; `ideal`: no arm error, floor 0.", ""]
    lines += ["## Camera-to-hand and intrinsics against the number of views", "",
              "| profile | views | before mm / deg | after mm / deg | floor mm / deg | after / floor (worst) "
              "| pp before -> after px | focal before -> after % | reproj. RMS px | shipped gates |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for profile in ("baxter", "ideal"):
        for n in views:
            sel = [r for r in rows if r["profile"] == profile and r["views"] == n]
            if not sel:
                continue
            ok = [r for r in sel if r["after"]]
            ratio = [max(r["after"]["xyz_mm"] / r["floor"]["xyz_mm"], r["after"]["rot_deg"] / r["floor"]["rot_deg"])
                     for r in ok if r["floor"]["xyz_mm"] > 1e-6 and r["floor"]["rot_deg"] > 1e-6]
            gates = {}
            for r in sel:
                gates[r["gates"]] = gates.get(r["gates"], 0) + 1
            lines.append(
                f"| {profile} | {n} | {_stat(sel, 'before', 'xyz_mm', med):.2f} / "
                f"{_stat(sel, 'before', 'rot_deg', med):.3f} "
                f"| {_stat(ok, 'after', 'xyz_mm', med):.3f} ({_stat(ok, 'after', 'xyz_mm', mx):.3f}) / "
                f"{_stat(ok, 'after', 'rot_deg', med):.3f} ({_stat(ok, 'after', 'rot_deg', mx):.3f}) "
                f"| {_stat(sel, 'floor', 'xyz_mm', med):.3f} ({_stat(sel, 'floor', 'xyz_mm', mx):.3f}) / "
                f"{_stat(sel, 'floor', 'rot_deg', med):.3f} ({_stat(sel, 'floor', 'rot_deg', mx):.3f}) "
                f"| {(f'{med(ratio):.2f} ({mx(ratio):.2f})' if ratio else '-')} "
                f"| {_stat(sel, 'before', 'pp_px', med):.2f} -> {_stat(ok, 'after', 'pp_px', med):.3f} "
                f"({_stat(ok, 'after', 'pp_px', mx):.3f}) "
                f"| {_stat(sel, 'before', 'focal_pct', med):.2f} -> {_stat(ok, 'after', 'focal_pct', med):.4f} "
                f"({_stat(ok, 'after', 'focal_pct', mx):.4f}) "
                f"| {med([r['reprojection_rms_px'] for r in ok]):.3f} "
                f"| {', '.join(f'{k} {v}' for k, v in sorted(gates.items()))} |")
    lines += ["", f"## Targets at {TARGET_VIEWS} views", ""]
    for profile in ("baxter", "ideal"):
        sel = [r for r in rows if r["profile"] == profile and r["views"] == TARGET_VIEWS and r["after"]]
        if not sel:
            continue
        t = TARGETS[profile]
        checks = []
        for r in sel:
            a, f = r["after"], r["floor"]
            c = {"seed": r["seed"], "xyz": a["xyz_mm"] <= t["xyz_mm"], "rot": a["rot_deg"] <= t["rot_deg"],
                 "pp": a["pp_px"] <= PP_TARGET_PX, "focal": a["focal_pct"] <= FOCAL_TARGET_PCT}
            if "floor_ratio" in t:
                c["floor"] = (a["xyz_mm"] <= t["floor_ratio"] * f["xyz_mm"]
                              and a["rot_deg"] <= t["floor_ratio"] * f["rot_deg"])
                c["floor_rot_below_target"] = f["rot_deg"] <= t["rot_deg"]
            checks.append(c)
        lines.append(f"- **{profile}** (camera pose <= {t['xyz_mm']} mm / {t['rot_deg']} deg"
                     + (f", <= {t['floor_ratio']} x floor" if "floor_ratio" in t else "")
                     + f"; principal point <= {PP_TARGET_PX} px; focal <= {FOCAL_TARGET_PCT} %):")
        for key, label in (("xyz", "translation target"), ("rot", "rotation target"), ("floor", "within 1.5 x floor"),
                           ("pp", "principal point"), ("focal", "focal length"),
                           ("floor_rot_below_target", "floor's rotation itself below the rotation target")):
            if key in checks[0]:
                met = [c["seed"] for c in checks if c[key]]
                lines.append(f"  - {label}: {len(met)} of {len(checks)} seeds"
                             + (f" (not: seeds {', '.join(str(c['seed']) for c in checks if not c[key])})"
                                if len(met) < len(checks) else ""))
    lines += ["", f"## Per seed at {TARGET_VIEWS} views", "",
              "| profile | seed | before mm / deg | after mm / deg | floor mm / deg | pp px | focal % | method | "
              "board spread mm | camera in base (tf) before -> after mm / deg |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["views"] != TARGET_VIEWS or not r["after"]:
            continue
        b, a, f = r["before"], r["after"], r["floor"]
        lines.append(f"| {r['profile']} | {r['seed']} | {b['xyz_mm']:.2f} / {b['rot_deg']:.3f} | {a['xyz_mm']:.3f} / "
                     f"{a['rot_deg']:.3f} | {f['xyz_mm']:.3f} / {f['rot_deg']:.3f} | {a['pp_px']:.3f} | "
                     f"{a['focal_pct']:.4f} | {r['method']} | {r['board_spread_mm']:.3f} | {b['base_mm']:.2f} / "
                     f"{b['base_deg']:.3f} -> {a['base_mm']:.2f} / {a['base_deg']:.3f} |")
    lines += ["", "## Hand-eye methods", "",
              "Every method runs on the same board poses; the calibration keeps the one with the smallest residual "
              "(RMS spread of the board outline's corners in base across views). Median camera-to-hand error "
              "[mm / deg] per method over all runs, and how often the residual picked it:", "",
              "| profile | method | error mm / deg (median) | picked |", "|---|---|---|---|"]
    for profile in ("baxter", "ideal"):
        sel = [r for r in rows if r["profile"] == profile and r.get("per_method")]
        for m in ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS"):
            e = [r["per_method"][m] for r in sel if m in r["per_method"]]
            if e:
                lines.append(f"| {profile} | {m} | {med([x['xyz_mm'] for x in e]):.3f} / "
                             f"{med([x['rot_deg'] for x in e]):.4f} "
                             f"| {sum(1 for r in sel if r['method'].split('+')[0] == m)} of {len(sel)} |")
    ref = [r for r in rows if "refined" in r and r["refined"] and r["after"]]
    if ref:
        lines += ["", "## Joint refinement (`estimation.refine_jointly`)", "",
                  "The same runs refined by one least-squares fit of camera-in-hand + board-in-base + intrinsics to "
                  "every corner with tf's hand poses held (medians; worst in brackets):", "",
                  "| profile | views | off: mm / deg / pp px / focal % | on: mm / deg / pp px / focal % |",
                  "|---|---|---|---|"]
        for profile in ("baxter", "ideal"):
            for n in sorted({r["views"] for r in ref}):
                sel = [r for r in ref if r["profile"] == profile and r["views"] == n]
                if not sel:
                    continue
                lines.append(
                    f"| {profile} | {n} | {_stat(sel, 'after', 'xyz_mm', med):.3f} / "
                    f"{_stat(sel, 'after', 'rot_deg', med):.3f} / "
                    f"{_stat(sel, 'after', 'pp_px', med):.3f} / {_stat(sel, 'after', 'focal_pct', med):.4f} | "
                    f"{_stat(sel, 'refined', 'xyz_mm', med):.3f} / {_stat(sel, 'refined', 'rot_deg', med):.3f} / "
                    f"{_stat(sel, 'refined', 'pp_px', med):.3f} ({_stat(sel, 'refined', 'pp_px', mx):.3f}) / "
                    f"{_stat(sel, 'refined', 'focal_pct', med):.4f} ({_stat(sel, 'refined', 'focal_pct', mx):.4f}) |")
    lines += _joint_offset_section(rows)
    plane = [r["plane_error_mm"] for r in rows if r["profile"] == "baxter" and "plane_error_mm" in r]
    at = [r for r in rows if r["profile"] == "baxter" and r["views"] == TARGET_VIEWS and r["after"]]
    above = [r for r in at if r["floor"]["rot_deg"] > TARGETS["baxter"]["rot_deg"]]
    worse = [r for r in at if r["after"]["xyz_mm"] > r["before"]["xyz_mm"]]
    lines += ["", "## Notes", ""]
    if above:
        lines.append("- The rotation target (0.2 deg) is below the floor for seed(s) "
                     + ", ".join(f"{r['seed']} (floor {r['floor']['rot_deg']:.3f} deg, after "
                                 f"{r['after']['rot_deg']:.3f} deg)" for r in above)
                     + ": fed perfect board poses with these views, the estimator reaches no better, so that "
                     "robot's joint-zero offsets (through tf's hand poses) keep it from the target; meeting it would "
                     "take more or other views, or a kinematic calibration of the arm itself.")
    if worse:
        lines.append("- The camera-to-hand translation ends worse than the URDF's for seed(s) "
                     + ", ".join(f"{r['seed']} ({r['before']['xyz_mm']:.2f} -> {r['after']['xyz_mm']:.2f} mm, "
                                 f"floor {r['floor']['xyz_mm']:.2f} mm)" for r in worse)
                     + ": its camera happened to sit closer to the URDF value than the floor the arm's errors "
                     "allow; the rotation still improves.")
    lines += [
              "- The camera pose in base that tf gives (tf hand pose x camera-to-hand) keeps the arm's own errors "
              "(mostly the mount offset, mean dz -10.5 mm in the `baxter` profile): the calibration fixes the camera "
              "on the hand, not the arm. The board plane it reports is in tf's base, so it carries them too "
              f"(board height vs truth, baxter: median {med(plane) if plane else float('nan'):.2f} mm); it is "
              "consistent with what perception computes through the same tf.",
              "- Corners are found again in the images undistorted by the first calibration "
              "(`estimation.undistorted_redetections`: the detectors fit straight edges); without it the focal "
              "length came out ~0.07 % short even under the ideal profile.",
              f"- Wall time: {wall_s / 60:.1f} min for everything on the shared 2-core machine (renders and "
              "calibrations; the joint-refinement reruns not counted)."]
    path.write_text("\n".join(lines) + "\n")


def _joint_offset_section(rows):
    jz = [r for r in rows if r.get("joint_offsets") and r["after"]]
    if not jz:
        return []
    lines = ["", "## With the left arm's joint zeros (`estimation.joint_offsets: [left_s1, left_e0, left_e1, "
             "left_w0, left_w1]`)", "",
             "The same sessions, also estimating the zeros of five left arm joints with the camera in the hand and "
             "the board (perception.hand_eye.estimate_joint_offsets; s0 and w2 cannot be told from the board's pose "
             "and the camera's). Perception then places the camera from tf's links with the zeros moved, and the "
             "controllers plan the left arm with them. *camera spread*: the camera's error in base about its mean "
             "over the views (the part that changes with the arm's pose, which neither the left arm, planned "
             "through the same chain, nor a rigid correction of the right arm takes); *zeros error*: the largest "
             "|estimated - true| of the five per robot. Medians over the seeds, worst in brackets.", "",
             "| profile | views | camera spread mm / deg: without -> with | camera-to-hand mm / deg: without -> with "
             "| zeros error deg | zeros sd deg | joint-fit RMS px | shipped gates |",
             "|---|---|---|---|---|---|---|---|"]
    for profile in ("baxter", "ideal"):
        for n in sorted({r["views"] for r in jz}):
            sel = [r for r in jz if r["profile"] == profile and r["views"] == n]
            if not sel:
                continue
            after = [r["joint_offsets"]["after"] for r in sel]
            err = [max(abs(v) for v in r["joint_offsets"]["recovery"]["error_deg"]) for r in sel]
            sd = [max(r["joint_offsets"]["recovery"]["sd_deg"]) for r in sel]
            gates = [r["joint_offsets"]["gates"] for r in sel]
            verdict = ", ".join(f"{g} {gates.count(g)}" for g in sorted(set(gates)))
            spread = (f"{_stat(sel, 'after', 'spread_mm', med):.3f} ({_stat(sel, 'after', 'spread_mm', mx):.3f}) / "
                      f"{_stat(sel, 'after', 'spread_deg', med):.3f} -> {med([a['spread_mm'] for a in after]):.3f} "
                      f"({mx([a['spread_mm'] for a in after]):.3f}) / {med([a['spread_deg'] for a in after]):.3f}")
            mount = (f"{_stat(sel, 'after', 'xyz_mm', med):.3f} / {_stat(sel, 'after', 'rot_deg', med):.3f} -> "
                     f"{med([a['xyz_mm'] for a in after]):.3f} / {med([a['rot_deg'] for a in after]):.3f}")
            rms = med([r["joint_offsets"]["rms_px"] for r in sel])
            lines.append(f"| {profile} | {n} | {spread} | {mount} | {med(err):.4f} ({mx(err):.4f}) | {med(sd):.4f} | "
                         f"{rms:.3f} | {verdict} |")
    lines += ["", "The camera-to-hand error *with* is against the true camera on the hand: a w2 zero offset is a "
              "rotation of the hand that the camera-to-hand takes (so its rotation stays off by about that much), "
              "and an s0 offset turns the whole arm like its mount does."]
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--views", type=int, nargs="+", default=[5, 10, 15, 25])
    ap.add_argument("--profiles", nargs="+", default=["baxter", "ideal"])
    ap.add_argument("--refine-views", type=int, nargs="*", default=[15])
    ap.add_argument("--joint-offset-views", type=int, nargs="*", default=[10, 15, 25],
                    help="view counts also calibrated with the left joint zeros (estimation.joint_offsets)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "hand_camera_calibration.md"))
    ap.add_argument("--from-json", action="store_true", help="rewrite the markdown from the .json beside --out")
    args = ap.parse_args(argv)
    t0 = time.time()
    out = Path(args.out)
    if args.from_json:
        data = json.loads(out.with_suffix(".json").read_text())
        rows, wall = (data, float("nan")) if isinstance(data, list) else (data["rows"], data["wall_s"])
    else:
        rows = run(args.profiles, args.seeds, sorted(args.views), set(args.refine_views),
                   set(args.joint_offset_views))
        wall = time.time() - t0
        out.parent.mkdir(parents=True, exist_ok=True)
        out.with_suffix(".json").write_text(json.dumps({"rows": rows, "wall_s": wall}, indent=1, default=float))
    write_markdown(rows, out, sorted({r["seed"] for r in rows}), sorted({r["views"] for r in rows}), wall)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
