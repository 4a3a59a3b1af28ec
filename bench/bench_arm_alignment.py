#!/usr/bin/python3
"""Arm alignment in the simulated workcell, judged by the grasp (dualgrasp.sim.arm_alignment_experiment):
the right tip error and the grasp strain of the Table 1 grasp geometries before (URDF) and after
the arm alignment, against the number of views, for several robots (seeds) of the ``baxter`` and
``ideal`` error profiles; the floor (the best rigid correction for those grasps); Z against the
floor's Z; the fit's RMS and sd; the shipped gates' verdict. Writes bench/results/arm_alignment.md
(and .json beside it).

Per robot: the hand camera calibration first (15 views, shipped settings), then one alignment
session of max(--views) presentations; the n-view set is the presentations of rank < n. Each set
is fitted twice: on the corners found in the image undistorted by the calibrated camera (the
shipped procedure, config/arm_alignment.yaml estimation.undistorted_detection: true) and on the
corners detect_tag_view finds in the raw image (undistorted_detection: false). For ``baxter`` at 15 views also
the view pose moved from the start pose to the middle geometry's left pre-grasp pose; and for seed
0 the shares of the error sources (perfect camera calibration).

    /usr/bin/python3 bench/bench_arm_alignment.py [--seeds 0 1 2 3 4] [--ideal-seeds 0 1] [--views 5 10 15 25]
"""
import argparse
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

from dualgrasp.config import shipped_config_path  # noqa: E402
from dualgrasp.perception.hand_eye import pose_error  # noqa: E402
from dualgrasp.robot.kinematics import load_urdf  # noqa: E402
from dualgrasp.sim.arm_alignment_experiment import (  # noqa: E402
    ALIGNMENT_SCENE, GraspBench, calibrate_hand_camera_for, floor_run, grasp_geometries, perfect_hand_camera,
    pre_grasp_view_pose, robot_with_errors, run_alignment, simulate_alignment_session)
from dualgrasp.sim.errors import TrueRobot, load_profile  # noqa: E402
from dualgrasp.sim.scene import load_scene  # noqa: E402

TARGET_VIEWS, TARGET_MED_MM, TARGET_MAX_MM = 15, 1.5, 4.0
#: the moved view pose: the left pre-grasp of this geometry; the tags this far below the camera [m]
VIEW_POSE_GEOMETRY, VIEW_POSE_HEIGHTS = "table1_NL_d3 x 0.62", [0.15, 0.26]
#: the left arm joints whose zeros the joint-zero rows estimate (s0, w2: not identifiable from a board)
JOINT_ZEROS = ("left_s1", "left_e0", "left_e1", "left_w0", "left_w1")
ABLATIONS = (("all errors", {}), ("mounts only", dict(joint_zeros=(), camera=False, sag=False)),
             ("mounts + left joint zeros", dict(joint_zeros=("left",), camera=False, sag=False)),
             ("mounts + right joint zeros", dict(joint_zeros=("right",), camera=False, sag=False)),
             ("mounts + sag", dict(joint_zeros=(), camera=False)),
             ("joint zeros only", dict(mounts=False, camera=False, sag=False)))


def _fit_row(run):
    a = run.alignment
    u = a.uncertainty
    return {"n_detected": run.n_detected, "gates": run.gates, "after": run.figures.summary(),
            "strain_mm": run.figures.strain_mm.tolist(), "right_mm": run.figures.right_mm.tolist(),
            "z_error": run.z_error, "rms_px": a.residuals.rms_px, "max_px": a.residuals.max_px,
            "sd_mm": float(np.linalg.norm(u.correction_position_sd_mm)) if u else float("nan"),
            "sd_deg": float(np.linalg.norm(u.correction_angle_sd_deg)) if u else float("nan"),
            "correction_mm": a.correction_mm, "correction_deg": a.correction_deg,
            "rotation_spread_deg": [float(v) for v in a.rotation_spread_deg]}


def _grasp_rows(bench, nominal):
    before = bench.evaluate(nominal)
    floor = floor_run(bench)
    return before, floor


def run_robot(profile, seed, views, nominal, moved_view_pose):
    t0 = time.time()
    robot = TrueRobot(nominal, load_profile(profile, seed=seed))
    camera = calibrate_hand_camera_for(profile, seed, TARGET_VIEWS)
    t_cal = time.time() - t0
    session = simulate_alignment_session(profile, seed, max(views), camera=camera, robot=robot, nominal=nominal)
    bench = GraspBench(robot, camera)
    before, floor = _grasp_rows(bench, nominal)
    row = {"profile": profile, "seed": seed, "hand_camera": {"errors": camera.errors, "gates": camera.gates},
           "geometries": [g.name for g in bench.geometries], "unreachable": bench.unreachable,
           "before": before.summary(), "before_strain_mm": before.strain_mm.tolist(),
           "floor": floor["figures"].summary(), "floor_strain_mm": floor["figures"].strain_mm.tolist(),
           "floor_Z_mm_deg": [1e3 * float(np.linalg.norm(floor["Z"][:3, 3])),
                              math.degrees(pose_error(np.eye(4), floor["Z"])[1])],
           "fits": {}, "seconds": {"hand_camera": round(t_cal, 1)}}
    for n in views:
        for detection in ("raw", "undistorted"):
            run = run_alignment(session, n, bench, floor["Z"], undistorted=detection == "undistorted")
            row["fits"][f"{detection} {n}"] = _fit_row(run)
    if moved_view_pose:
        g = next(g for g in bench.geometries if g.name == VIEW_POSE_GEOMETRY)
        q_view = pre_grasp_view_pose(g, nominal=nominal)
        moved = simulate_alignment_session(profile, seed, TARGET_VIEWS, camera=camera, robot=robot, nominal=nominal,
                                           start_left=q_view,
                                           presentation_overrides={"height_range_m": VIEW_POSE_HEIGHTS})
        for detection in ("raw", "undistorted"):
            run = run_alignment(moved, TARGET_VIEWS, bench, floor["Z"], undistorted=detection == "undistorted")
            row["fits"][f"pre-grasp view, {detection} {TARGET_VIEWS}"] = _fit_row(run)
    if moved_view_pose:   # baxter at the target views: the same with the left arm's joint zeros calibrated
        jz_camera = calibrate_hand_camera_for(profile, seed, TARGET_VIEWS, joint_offsets=JOINT_ZEROS)
        jz_session = simulate_alignment_session(profile, seed, TARGET_VIEWS, camera=jz_camera, robot=robot,
                                                nominal=nominal)
        jz_bench = GraspBench(robot, jz_camera)
        jz_before, jz_floor = _grasp_rows(jz_bench, nominal)
        d_true = -np.degrees(robot.sample.joint_zero_offsets_rad["left"])
        row["joint_zeros"] = {"hand_camera": jz_camera.errors, "gates": jz_camera.gates,
                              "estimated_deg": np.degrees(jz_camera.joint_offsets).tolist(),
                              "true_deg": d_true.tolist(), "before": jz_before.summary(),
                              "floor": jz_floor["figures"].summary(),
                              "fit": _fit_row(run_alignment(jz_session, TARGET_VIEWS, jz_bench, jz_floor["Z"],
                                                            undistorted=True))}
    row["seconds"]["total"] = round(time.time() - t0, 1)
    r15 = row["fits"].get(f"raw {TARGET_VIEWS}", {}).get("after", {})
    print(f"{profile} seed {seed}: strain |.| before {row['before']['strain_abs_med']:.2f} "
          f"(max {row['before']['strain_abs_max']:.2f}) -> {TARGET_VIEWS} views "
          f"{r15.get('strain_abs_med', math.nan):.2f} "
          f"(max {r15.get('strain_abs_max', math.nan):.2f}) mm, floor {row['floor']['strain_abs_med']:.2f}; "
          f"{row['seconds']['total']:.0f} s", flush=True)
    return row


def run_ablation(seed, nominal):
    """The error sources' shares (perfect camera calibration, 15 views, both detections)."""
    out = []
    camera_model = load_scene(shipped_config_path(ALIGNMENT_SCENE)).camera.true_model
    for name, kw in ABLATIONS:
        robot = robot_with_errors("baxter", seed, nominal=nominal, **kw)
        camera = perfect_hand_camera(robot, camera_model)
        session = simulate_alignment_session("baxter", seed, TARGET_VIEWS, camera=camera, robot=robot, nominal=nominal,
                                             supersample=2)
        bench = GraspBench(robot, camera)
        before, floor = _grasp_rows(bench, nominal)
        row = {"errors": name, "before": before.summary(), "floor": floor["figures"].summary()}
        for detection in ("raw", "undistorted"):
            row[detection] = _fit_row(run_alignment(session, TARGET_VIEWS, bench, floor["Z"],
                                                    undistorted=detection == "undistorted"))
        out.append(row)
        print(f"ablation {name}: strain before {row['before']['strain_abs_med']:.2f}, after "
              f"{row['raw']['after']['strain_abs_med']:.2f} / undistorted "
              f"{row['undistorted']['after']['strain_abs_med']:.2f}, floor {row['floor']['strain_abs_med']:.2f} mm",
              flush=True)
    return out


def med(v):
    return float(np.median(v)) if len(v) else float("nan")


def mx(v):
    return float(np.max(v)) if len(v) else float("nan")


def _profile_sizes(profile):
    p = load_profile(profile)
    k, j = p.kinematics, p.joints
    return (f"mounts sd {1e3 * np.asarray(k.mount_xyz_sd_m)} mm / "
            f"{np.degrees(np.asarray(k.mount_rpy_sd_rad)).round(2)} deg per arm, joint zeros sd "
            f"{math.degrees(float(np.max(k.joint_zero_offset_sd_rad))):.2f} deg per joint, "
            f"hand camera on the hand sd {1e3 * np.asarray(k.camera_xyz_sd_m)} mm / "
            f"{np.degrees(np.asarray(k.camera_rpy_sd_rad)).round(2)} deg, sag: gravity_model_error "
            f"{j.gravity_model_error:g} over servo stiffness {list(j.servo_stiffness_nm_per_rad)} N m/rad, clipped at "
            f"{math.degrees(j.max_steady_state_error_rad):.2f} deg")


def _cell(rows, key, part, stat, fn, fmt="{:.2f}"):
    vals = [r["fits"][key][part][stat] if part else r["fits"][key][stat] for r in rows if key in r["fits"]]
    return fmt.format(fn(vals)) if vals else "-"


def _table(rows, views, detection, label):
    lines = [f"### {label}", "",
             "| views | right tip mm: before -> after (median, worst) | &#124;strain&#124; mm: before -> after "
             "(median, worst) | signed strain median mm: before -> after | floor &#124;strain&#124; (median, worst) "
             "| Z vs floor Z: mm / deg (median, worst) | RMS px | sd mm / deg | shipped gates |",
             "|---|---|---|---|---|---|---|---|---|"]
    for n in views:
        key = f"{detection} {n}"
        sel = [r for r in rows if key in r["fits"]]
        if not sel:
            continue
        b = lambda s, fn: fn([r["before"][s] for r in sel])  # noqa: E731
        f = lambda s, fn: fn([r["floor"][s] for r in sel])  # noqa: E731
        gates = {}
        for r in sel:
            g = r["fits"][key]["gates"]
            gates[g] = gates.get(g, 0) + 1
        lines.append(
            f"| {n} | {b('right_med', med):.2f} ({b('right_max', mx):.2f}) -> "
            f"{_cell(sel, key, 'after', 'right_med', med)} ({_cell(sel, key, 'after', 'right_max', mx)}) "
            f"| {b('strain_abs_med', med):.2f} ({b('strain_abs_max', mx):.2f}) -> "
            f"{_cell(sel, key, 'after', 'strain_abs_med', med)} ({_cell(sel, key, 'after', 'strain_abs_max', mx)}) "
            f"| {b('strain_med', med):+.2f} -> {_cell(sel, key, 'after', 'strain_med', med, '{:+.2f}')} "
            f"| {f('strain_abs_med', med):.2f} ({f('strain_abs_max', mx):.2f}) "
            f"| {_cell(sel, key, 'z_error', 'mm', med)} ({_cell(sel, key, 'z_error', 'mm', mx)}) / "
            f"{_cell(sel, key, 'z_error', 'deg', med, '{:.3f}')} ({_cell(sel, key, 'z_error', 'deg', mx, '{:.3f}')}) "
            f"| {_cell(sel, key, None, 'rms_px', med, '{:.3f}')} "
            f"| {_cell(sel, key, None, 'sd_mm', med, '{:.3f}')} / {_cell(sel, key, None, 'sd_deg', med, '{:.4f}')} "
            f"| {', '.join(f'{k} {v}' for k, v in sorted(gates.items()))} |")
    return lines + [""]


def _targets(rows, key):
    sel = [r for r in rows if r["profile"] == "baxter" and key in r["fits"]]
    ok = [r["seed"] for r in sel if r["fits"][key]["after"]["strain_abs_med"] <= TARGET_MED_MM
          and r["fits"][key]["after"]["strain_abs_max"] < TARGET_MAX_MM]
    miss = [f"{r['seed']} ({r['fits'][key]['after']['strain_abs_med']:.2f} / "
            f"{r['fits'][key]['after']['strain_abs_max']:.2f} mm)" for r in sel if r["seed"] not in ok]
    return (f"{len(ok)} of {len(sel)} seeds" + (f"; not met: seed {', '.join(miss)}" if miss else ""))


def _joint_zero_section(baxter):
    sel = [r for r in baxter if r.get("joint_zeros")]
    if not sel:
        return []
    key = f"undistorted {TARGET_VIEWS}"
    lines = [f"## With the left arm's joint zeros (`baxter`, {TARGET_VIEWS} views, undistorted corners)", "",
             "The same robots, the hand camera calibration also estimating the zeros of "
             + ", ".join(JOINT_ZEROS) + " (hand_camera_calibration.yaml `estimation.joint_offsets`): the camera is "
             "placed and the left arm planned with them (sim HandCamera.left_model, as perception's "
             "CameraMount.camera_from_tf and the controllers' RobotModel.with_joint_offsets do), the alignment is "
             "fitted through that camera. Sag is in the chain and not compensated here (the controllers' rest "
             "compensation is not simulated by this bench: the left tip's 1.67 mm on every robot is that sag, the same "
             "gravity model in every robot). Per seed: median over the geometries (worst).", "",
             "| seed | zeros error deg (max of 5) | right tip mm: without -> with | left tip mm: without -> with "
             "| &#124;strain&#124; mm: without -> with | floor &#124;strain&#124;: without -> with |",
             "|---|---|---|---|---|---|"]
    agg = {k: [] for k in ("r0", "r1", "l0", "l1", "s0", "s1")}
    for r in sel:
        jz, plain = r["joint_zeros"], r["fits"][key]["after"]
        after = jz["fit"]["after"]
        names = list(JOINT_ZEROS)
        idx = [("s0", "s1", "e0", "e1", "w0", "w1", "w2").index(n.split("_", 1)[1]) for n in names]
        err = max(abs(jz["estimated_deg"][i] - jz["true_deg"][i]) for i in idx)
        lines.append(f"| {r['seed']} | {err:.4f} | {plain['right_med']:.2f} ({plain['right_max']:.2f}) -> "
                     f"{after['right_med']:.2f} ({after['right_max']:.2f}) | {plain['left_med']:.2f} -> "
                     f"{after['left_med']:.2f} | {plain['strain_abs_med']:.2f} ({plain['strain_abs_max']:.2f}) -> "
                     f"{after['strain_abs_med']:.2f} ({after['strain_abs_max']:.2f}) | "
                     f"{r['floor']['strain_abs_med']:.2f} -> {jz['floor']['strain_abs_med']:.2f} |")
        for k, v in (("r0", plain["right_med"]), ("r1", after["right_med"]), ("l0", plain["left_med"]),
                     ("l1", after["left_med"]), ("s0", plain["strain_abs_med"]), ("s1", after["strain_abs_med"])):
            agg[k].append(v)
    lines.append(f"| median | | {med(agg['r0']):.2f} -> {med(agg['r1']):.2f} | {med(agg['l0']):.2f} -> "
                 f"{med(agg['l1']):.2f} | {med(agg['s0']):.2f} -> {med(agg['s1']):.2f} | |")
    return lines + [""]


def write_markdown(rows, ablation, path, views, wall_s, argv):
    geos = rows[0]["geometries"] if rows else []
    unreachable = rows[0]["unreachable"] if rows else []
    baxter = [r for r in rows if r["profile"] == "baxter"]
    ideal = [r for r in rows if r["profile"] == "ideal"]
    lines = [
        "# Arm alignment in the simulated workcell, judged by the grasp", "",
        "`bench/bench_arm_alignment.py` (dualgrasp.sim.arm_alignment_experiment). What was simulated, per robot "
        "(error profile + seed: `baxter` seeds " + ", ".join(str(r["seed"]) for r in baxter) + "; `ideal` seeds "
        + ", ".join(str(r["seed"]) for r in ideal) + " as the control):", "",
        "- **The robot**: `TrueRobot(load_urdf(), load_profile(profile, seed))`. `baxter` (config/sim_errors/"
        "baxter.yaml): " + _profile_sizes("baxter") + ". The arm settles at q + sag(q); the encoders and tf see the "
        "settled angles, tf's poses are the URDF's FK of them. `ideal`: none of these.",
        "- **The hand camera calibration first**, as a user does: sim.hand_eye_experiment's session (15 views of the "
        "board, rendered at the true camera through the true intrinsics) and calibration with the shipped settings "
        "(gates: " + ", ".join(sorted({r['hand_camera']['gates'] for r in rows})) + "). Its camera-in-hand and "
        "intrinsics are what perception and the alignment use (the robot's camera_info, off by table1_base.yaml's "
        "calibration_error, is not used).",
        "- **The alignment session** (as ros.arm_alignment_calibration.run_live does it): the left arm at grasp.yaml "
        "`plan.start_left`, settled; the right arm through generate_presentation_poses (config/arm_alignment.yaml "
        "`views`, count = max views, planned from tf's camera pose on the nominal model), each settled; each view "
        "rendered with config/scenes/arm_alignment.yaml at the TRUE camera pose with the tag (id 100, 0.05 m, a "
        "measured print) at the TRUE gripper (true FK of the settled angles, the scene's true tag mount, 1-2 mm / "
        "~1 deg off the nominal the fit starts from); tf's poses = the URDF's FK of the settled angles (left hand "
        "through the CALIBRATED camera mount; right gripper); `detect_tag_view` with the calibrated camera; "
        "`solve_arm_alignment` (shipped estimation). The n-view set = the presentations of rank < n (farthest-point "
        "order: nested sets, the ones count = n would pick). Figures are of the fit with the gates off; the "
        "`shipped gates` column says what the shipped gates decide.",
        f"- **The grasps** ({len(geos)} geometries): the bar along base y, 0.30 m, centre y 0.12, x in "
        "{0.52, 0.62, 0.74}, on the five Table 1 tables (config/scenes/table1_NL_d1..d5.yaml: 0.30, 0.40, 0.50, "
        "0.60, 0.70 m below table1_base's camera at z = 0.30, i.e. table z 0.00 .. -0.40 m); left rib y 0.245, right "
        "rib y 0.005, grasp point 0.04 - 0.015 m above the table; gripper pointing down at yaw 0"
        + (f"; left out: {', '.join(unreachable)} (the nominal right arm does not reach it pointing down)"
           if unreachable else "") + ". The left arm at its pre-grasp pose (0.10 m above the left grasp point, "
        "nominal IK, settled) is where the camera sees the targets from: a true point p is believed at "
        "T_base_camera_believed @ inv(T_base_camera_true) @ p (believed = URDF FK of the left hand @ the calibrated "
        "mount). The left arm is commanded to its believed point on the URDF, the right arm to its believed point on "
        "the planning model (*before*: the URDF; *after*: `load_urdf().with_mount_correction(alignment.corrections())`"
        "); both settle; the tips are the TRUE FK of the settled angles. Right tip error = |t_R - p_R|; strain "
        "along the bar = (t_L - t_R) . axis - |p_L - p_R| (negative: the grippers close nearer each other than the "
        "ribs are apart).",
        "- **The floor**: the best rigid correction for these very grasps: Z fitted (Kabsch, points) to the pairs "
        "(URDF right tip, where the camera believes the true right tip is) at the uncorrected grasp configurations, "
        "applied as the alignment is. What it leaves no rigid correction of the right arm removes (joint zeros, the "
        "left camera's error changing between its pre-grasp poses, sag differences). *Z vs floor Z*: the largest "
        "|Z p - Z_floor p| over the right grasp points [mm] and the rotation between them [deg].",
        "- **NOT simulated**: the perception noise of the grasp targets (the believed points are exact images of "
        "the true ones through the camera pose error), the verification step, the gripper pads and their "
        "compliance, the judge. The figures are the kinematic chain's.", "",
        "Medians over the seeds of each robot's median over the geometries; worst = the worst geometry of the worst "
        "seed. sd = the fit's reported sd of the corrected gripper position (norm of the 3 axes) and of Z's "
        "rotation.", ""]
    for profile, sel in (("baxter", baxter), ("ideal", ideal)):
        if not sel:
            continue
        lines += [f"## `{profile}`", ""]
        lines += _table(sel, views, "undistorted", "Shipped procedure: corners found in the image undistorted by the "
                        "calibrated camera (mapped back through its distortion; as the hand camera calibration's "
                        "redetections; config/arm_alignment.yaml estimation.undistorted_detection: true)")
        lines += _table(sel, views, "raw", "Corners of detect_tag_view in the raw image (undistorted_detection: false)")
        if profile == "baxter":
            key = f"pre-grasp view, raw {TARGET_VIEWS}"
            if any(key in r["fits"] for r in sel):
                lines += _table(sel, [TARGET_VIEWS], "pre-grasp view, raw",
                                f"View pose moved to the left pre-grasp of {VIEW_POSE_GEOMETRY} (tags "
                                f"{VIEW_POSE_HEIGHTS[0]}-{VIEW_POSE_HEIGHTS[1]} m below the camera), raw corners")
                lines += _table(sel, [TARGET_VIEWS], "pre-grasp view, undistorted",
                                "Same view pose, undistorted corners")
    lines += _joint_zero_section(baxter)
    lines += ["## Targets (`baxter`, 15 views: |strain| median <= 1.5 mm and max < 4 mm, the judge's pad limit)", ""]
    for key, label in ((f"undistorted {TARGET_VIEWS}", "shipped procedure (undistorted corners)"),
                       (f"raw {TARGET_VIEWS}", "raw-image corners"),
                       (f"pre-grasp view, raw {TARGET_VIEWS}", "view pose at a pre-grasp, raw corners"),
                       (f"pre-grasp view, undistorted {TARGET_VIEWS}", "view pose at a pre-grasp, undistorted")):
        if any(key in r["fits"] for r in baxter):
            lines.append(f"- {label}: {_targets(rows, key)}")
    met = lambda d: d["strain_abs_med"] <= TARGET_MED_MM and d["strain_abs_max"] < TARGET_MAX_MM  # noqa: E731
    lines.append(f"- before (no alignment): {sum(1 for r in baxter if met(r['before']))} of {len(baxter)} seeds; "
                 f"the floor: {sum(1 for r in baxter if met(r['floor']))} of {len(baxter)}")
    lines += ["", f"## Per seed (`baxter`, {TARGET_VIEWS} views; strain median of |.| / worst, mm)", "",
              "| seed | hand camera after mm / deg | before | after (raw) | after (undistorted) "
              "| after (pre-grasp view, undistorted) | floor | Z vs floor mm / deg (raw) | RMS px (raw) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in baxter:
        f = r["fits"]
        cell = lambda k: ("-" if k not in f else  # noqa: E731
                          f"{f[k]['after']['strain_abs_med']:.2f} / {f[k]['after']['strain_abs_max']:.2f}")
        raw = f.get(f"raw {TARGET_VIEWS}", {})
        hc = r["hand_camera"]["errors"]
        lines.append(f"| {r['seed']} | {hc.get('xyz_mm', math.nan):.2f} / {hc.get('rot_deg', math.nan):.3f} "
                     f"| {r['before']['strain_abs_med']:.2f} / {r['before']['strain_abs_max']:.2f} "
                     f"| {cell(f'raw {TARGET_VIEWS}')} | {cell(f'undistorted {TARGET_VIEWS}')} "
                     f"| {cell(f'pre-grasp view, undistorted {TARGET_VIEWS}')} "
                     f"| {r['floor']['strain_abs_med']:.2f} / {r['floor']['strain_abs_max']:.2f} "
                     f"| {raw.get('z_error', {}).get('mm', math.nan):.2f} / "
                     f"{raw.get('z_error', {}).get('deg', math.nan):.3f} "
                     f"| {raw.get('rms_px', math.nan):.3f} |")
    if ablation:
        lines += ["", f"## The error sources (`baxter` seed {ablation[0].get('seed', 0)}, perfect hand camera "
                  f"calibration, {TARGET_VIEWS} views, supersample 2)", "",
                  "| errors in the robot | &#124;strain&#124; before | after raw | after undistorted | floor | "
                  "Z vs floor mm / deg (undistorted) | RMS px (undistorted) |", "|---|---|---|---|---|---|---|"]
        for a in ablation:
            s = lambda d: f"{d['strain_abs_med']:.2f} / {d['strain_abs_max']:.2f}"  # noqa: E731
            lines.append(f"| {a['errors']} | {s(a['before'])} | {s(a['raw']['after'])} "
                         f"| {s(a['undistorted']['after'])} | {s(a['floor'])} "
                         f"| {a['undistorted']['z_error']['mm']:.2f} / "
                         f"{a['undistorted']['z_error']['deg']:.3f} | {a['undistorted']['rms_px']:.3f} |")
    lines += _notes(rows, ablation)
    lines += ["", "## Command", "", "    " + " ".join(["/usr/bin/python3", "bench/bench_arm_alignment.py"] + argv),
              "", f"Wall time {wall_s / 60:.1f} min on the shared 2-core machine (nice 19)."]
    path.write_text("\n".join(lines) + "\n")


def _notes(rows, ablation):
    """What the figures say (the numbers from the rows)."""
    baxter = [r for r in rows if r["profile"] == "baxter"]
    ideal = [r for r in rows if r["profile"] == "ideal"]
    k = f"raw {TARGET_VIEWS}"
    if not baxter or not any(k in r["fits"] for r in baxter):
        return []
    abl = {a["errors"]: a for a in ablation}
    z_mm = med([r["fits"][k]["z_error"]["mm"] for r in baxter])
    z_deg = med([r["fits"][k]["z_error"]["deg"] for r in baxter])
    sd_mm = med([r["fits"][k]["sd_mm"] for r in baxter])
    sd_deg = med([r["fits"][k]["sd_deg"] for r in baxter])
    rms = med([r["fits"][k]["rms_px"] for r in baxter])
    worse = [f"{r['seed']} ({r['before']['strain_abs_max']:.2f} -> {r['fits'][k]['after']['strain_abs_max']:.2f} mm)"
             for r in baxter if r["fits"][k]["after"]["strain_abs_max"] > r["before"]["strain_abs_max"]]
    flipped = [str(r["seed"]) for r in baxter if r["before"]["strain_med"] * r["fits"][k]["after"]["strain_med"] < 0]
    passing = [n for n in sorted({int(key.split()[-1]) for r in baxter for key in r["fits"] if key.startswith("raw")})
               if all(r["fits"][f"raw {n}"]["gates"] == "pass" for r in baxter)]
    moved = f"pre-grasp view, raw {TARGET_VIEWS}"
    refused = sum(1 for r in baxter if moved in r["fits"] and r["fits"][moved]["gates"] != "pass")
    out = ["", "## Notes", "",
           "- **The alignment fits what it sees, but not what the grasps need.** Its Z is the right arm as the left "
           "camera sees it FROM THE VIEW POSE (grasp.yaml start_left: the camera ~0.44 m up, 0.18-0.58 m above the "
           "cameras of the pre-grasp poses the targets are seen from). The left chain's own error (through its "
           "joint zeros) is different at the pre-grasp poses, and Z carries the view pose's share to the grasps: "
           f"at 15 views Z is {z_mm:.2f} mm / {z_deg:.3f} deg (median) from the floor's Z"
           + (f"; the signed strain changes sign (over-corrected) for seed(s) {', '.join(flipped)}." if flipped
              else ".")]
    if abl:
        def s(name, part="undistorted"):
            a = abl.get(name)
            if a is None:
                return "-"
            return f"{a['before']['strain_abs_med']:.2f} -> {a[part]['after']['strain_abs_med']:.2f}"
        out.append(
            "- The error sources (seed " + str(ablation[0].get("seed", 0)) + ", perfect hand camera calibration): with "
            f"the mount errors alone the alignment removes the strain ({s('mounts only')} mm, the spec's rigid "
            f"model holds); the sag costs nothing beyond the floor ({s('mounts + sag')} mm, = floor); the RIGHT "
            f"arm's joint zeros little ({s('mounts + right joint zeros')} mm); the LEFT arm's joint zeros (0.1 deg "
            f"sd) spoil it: {s('mounts + left joint zeros')} mm with a fit that is rigid at the view pose (RMS "
            f"{abl.get('mounts + left joint zeros', {}).get('undistorted', {}).get('rms_px', math.nan):.3f} px); "
            f"joint zeros without mount errors: {s('joint zeros only')} mm, the alignment makes it worse.")
    out += [
        "- **Moving the view pose** to a left pre-grasp pose (the middle geometry's, table d3, x 0.62; tags 0.15-0.26 "
        "m below the camera) brings Z nearer the floor's and meets the target more often (Targets above): the "
        "calibration should look from where the targets are seen, or the left arm's joint zeros be calibrated. "
        "(A simulation check: no collision model; the right hand comes within ~0.15 m of the left camera"
        + (f"; the shipped gates refuse {refused} seed(s) there (RMS above 1.5 px: closer tags show the non-rigid "
           "errors in more pixels)" if refused else "") + ".)",
        f"- **The fit's own figures do not see it**: RMS {rms:.3f} px (gate 1.5 px) and sd {sd_mm:.3f} mm / "
        f"{sd_deg:.4f} deg (median, 15 views) against a Z error of {z_mm:.2f} mm / {z_deg:.3f} deg: the sd covers "
        "the corner noise only; the shipped gates pass every seed at "
        + (", ".join(map(str, passing)) if passing else "no") + " views.",
        "- **Raw-image corners are biased**: on the `ideal` robot the shipped procedure leaves "
        + (f"{med([r['fits']['raw 10']['after']['strain_abs_med'] for r in ideal if 'raw 10' in r['fits']]):.2f} mm "
           f"of strain at 10 views and {med([r['fits'][k]['after']['strain_abs_med'] for r in ideal]):.2f} at 15 "
           if ideal else "")
        + "(the detectors fit straight edges; the hand camera's distortion curves them: measured once on `ideal` seed "
        "0, near tags off the image centre had corners 0.15-0.4 px off their projected truth, 0.02 px at the "
        "centre); corners found in the image undistorted by the calibrated camera (as the hand camera "
        "calibration's `undistorted_redetections`) bring it to ~0.01 "
        "mm and the RMS from ~0.1 to 0.02 px. Under `baxter` the kinematic mismatch above dominates, so the change "
        "matters little there. detect_tag_view could take the camera and search the undistorted image.",
    ]
    if worse:
        out.append("- The alignment made the worst strain worse for seed(s) " + ", ".join(worse)
                   + ": the view pose's Z brings its own error to the grasps.")
    big = max(baxter, key=lambda r: r["before"]["right_max"])
    b, a = big["before"], big["fits"][k]["after"]
    out.append(f"- The right tip error before is large on some robots (seed {big['seed']}: {b['right_med']:.1f} mm "
               f"median, {b['right_max']:.1f} worst, while its |strain| is {b['strain_abs_med']:.1f} / "
               f"{b['strain_abs_max']:.1f} mm: mostly across the bar, where the grasp forgives it): the left "
               f"camera's pose error through its mount and joint zeros; the alignment brings it to "
               f"{a['right_med']:.1f} / {a['right_max']:.1f} mm.")
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2, 3, 4], help="baxter seeds")
    ap.add_argument("--ideal-seeds", type=int, nargs="*", default=[0, 1])
    ap.add_argument("--views", type=int, nargs="+", default=[5, 10, 15, 25])
    ap.add_argument("--no-ablation", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "arm_alignment.md"))
    ap.add_argument("--from-json", action="store_true", help="rewrite the markdown from the .json beside --out")
    args = ap.parse_args(argv)
    out = Path(args.out)
    views = sorted(args.views)
    t0 = time.time()
    if args.from_json:
        data = json.loads(out.with_suffix(".json").read_text())
        rows, ablation, wall, argv = data["rows"], data["ablation"], data["wall_s"], data["argv"]
    else:
        nominal = load_urdf()
        rows = [run_robot("baxter", s, views, nominal, TARGET_VIEWS in views) for s in args.seeds]
        rows += [run_robot("ideal", s, views, nominal, False) for s in args.ideal_seeds]
        ablation = [] if args.no_ablation or not args.seeds else run_ablation(args.seeds[0], nominal)
        for a in ablation:
            a["seed"] = args.seeds[0]
        wall = time.time() - t0
        out.parent.mkdir(parents=True, exist_ok=True)
        out.with_suffix(".json").write_text(json.dumps({"rows": rows, "ablation": ablation, "wall_s": wall,
                                                        "argv": argv, "geometries": [g.name for g in
                                                                                     grasp_geometries()]},
                                                       indent=1, default=float))
    write_markdown(rows, ablation, out, views, wall, argv)
    print(out.read_text())
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
