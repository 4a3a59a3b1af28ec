#!/usr/bin/python3
"""Which error of the ``baxter`` profile costs how much: each error source of
config/sim_errors/baxter.yaml alone (laid over ideal.yaml, the rest ideal), in the simulated
workcell, paper and improved mode, on a reduced protocol. Writes
bench/results/trials_baxter_ablation.md (one row per source and mode; it ends with the summary line
of all its trials) and keeps every run's own results file in WORK/<mode>_<source>.md.

The sources are the profile's sections, with ``kinematics`` split into the arm's kinematics (the
torso mounts and the joint zeros) and the hand camera's pose on the hand, because they act
differently: the camera's error moves every estimate, the arms' errors move each gripper.

    /usr/bin/python3 bench/bench_error_ablation.py [--modes paper improved] [--sources ...]
        [--rows NL_d1 NL_d5] [--trials 1] [--work out/ablation] [--resume]

Each run is ``run_trials --table 1 --rows ROWS --trials N --errors WORK/profiles/<source>.yaml``
(--resume: runs whose CSV holds every trial are not rerun). Depth models are calibrated once in
WORK and copied into each run's work folder (the run's cache).
"""
import argparse
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import yaml  # noqa: E402

from dualgrasp.config import load_yaml  # noqa: E402
from dualgrasp.sim import trials as tr  # noqa: E402
from dualgrasp.sim.errors import profile_path  # noqa: E402
from dualgrasp.sim.report import read_records, summary_line  # noqa: E402

#: source name -> {section: keys of baxter.yaml taken (None: the whole section)}
SOURCES = {
    "arm_kinematics": {"kinematics": ["mount_xyz_mean_m", "mount_xyz_sd_m", "mount_rpy_mean_rad",
                                      "mount_rpy_sd_rad", "joint_zero_offset_sd_rad"]},
    "camera_extrinsic": {"kinematics": ["camera_xyz_sd_m", "camera_rpy_sd_rad"]},
    "joints": {"joints": None},
    "compliance": {"compliance": None},
    "gripper": {"gripper": None},
    "clock": {"clock": None},
    "camera_image": {"camera": None},
}
RESULTS = ROOT / "bench" / "results" / "trials_baxter_ablation.md"


def source_profile(full: dict, source: str) -> dict:
    """The partial profile of one source: those keys of ``full`` (baxter.yaml), and its seed."""
    partial = {"seed": full["seed"]}
    for section, keys in SOURCES[source].items():
        values = full[section]
        partial[section] = dict(values) if keys is None else {k: values[k] for k in keys}
    return partial


def run_command(mode, profile, rows, trials, work, out, resume):
    cmd = ["rosrun", "dualgrasp", "run_trials", "--table", "1", "--rows", *rows, "--trials", str(trials),
           "--mode", mode, "--errors", str(profile), "--work-dir", str(work), "--out", str(out)]
    return cmd + (["--resume"] if resume else [])


def _short(reason: str, width: int = 90) -> str:
    """A trial's reason, shortened for a table cell (no '|')."""
    text = reason.replace("|", "/").strip() or "-"
    return text if len(text) <= width else text[:width - 3] + "..."


def row_text(source, mode, records):
    es = tr.error_summary(records)
    summary = summary_line(records).replace("summary: ", "")

    def mm(key):
        return f"{1000 * es[key]:.1f}" if key in es else "-"
    failures = sorted({_short(r.reason) for r in records if not (r.sg and r.rs)})
    return (f"| {source} | {mode} | {summary} | {mm('left_error_median')} / {mm('right_error_median')} | "
            f"{mm('true_grip_left_median')} / {mm('true_grip_right_median')} | {'; '.join(failures) or '-'} |")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--modes", nargs="+", default=["paper", "improved"], choices=["paper", "improved"])
    p.add_argument("--sources", nargs="+", default=list(SOURCES), choices=list(SOURCES))
    p.add_argument("--rows", nargs="+", default=["NL_d1", "NL_d5"])
    p.add_argument("--trials", type=int, default=1, help="trials per set of ten (2 sets per row)")
    p.add_argument("--work", type=Path, default=ROOT / "out" / "ablation")
    p.add_argument("--depth-models", type=Path, help="a folder holding depth_model.yaml (and _lighting) to reuse")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--out", type=Path, default=RESULTS)
    a = p.parse_args(argv)
    full = load_yaml(profile_path("baxter"))
    (a.work / "profiles").mkdir(parents=True, exist_ok=True)
    lines = []
    every = []
    for source in a.sources:
        profile = a.work / "profiles" / f"baxter_only_{source}.yaml"
        profile.write_text(yaml.safe_dump(source_profile(full, source), sort_keys=False))
        for mode in a.modes:
            work = a.work / f"{mode}_{source}"
            work.mkdir(parents=True, exist_ok=True)
            if a.depth_models:
                for model in a.depth_models.glob("depth_model*.yaml"):
                    if not (work / model.name).exists():
                        shutil.copy(model, work / model.name)
            out = a.work / f"{mode}_{source}.md"
            cmd = run_command(mode, profile, a.rows, a.trials, work, out, a.resume)
            print("bench_error_ablation:", " ".join(cmd), flush=True)
            if subprocess.run(cmd).returncode != 0:
                print(f"bench_error_ablation: run_trials failed for {mode}/{source}", file=sys.stderr)
            records = read_records(out.with_suffix(".csv")) if out.with_suffix(".csv").exists() else []
            every += records
            lines.append(row_text(source, mode, records))
            write(a, lines, every)
    return 0


def write(a, lines, every):
    text = ["# Error ablation: each source of the `baxter` profile alone", "",
            "Written by `bench/bench_error_ablation.py " + " ".join(sys.argv[1:]) + "` after every run.", "",
            f"- protocol: Table 1 rows {' '.join(a.rows)}, {a.trials} trial(s) per set of ten, both sets "
            f"(no deflection / deflection): {2 * len(a.rows) * a.trials} trials per source and mode; seed of "
            "the profile (one robot), simulated time (lockstep)",
            "- each source = those keys of config/sim_errors/baxter.yaml laid over ideal.yaml "
            f"(profiles in {a.work}/profiles/); arm_kinematics = mounts + joint zeros, camera_extrinsic = "
            "the hand camera's pose on the hand, camera_image = latency, auto-exposure, motion blur",
            "- errors: grasp point vs true marker centre (the estimate, left / right), and the true gripper tip "
            "vs its rib's grasp point at the clamp (the world's truth, left / right), medians [mm]", "",
            "| source | mode | SG / RS / MP / TS | estimate error L / R [mm] | true tip error L / R [mm] | "
            "failures |", "|---|---|---|---|---|---|"] + lines + ["", summary_line(every), ""]
    a.out.write_text("\n".join(text))


if __name__ == "__main__":
    sys.exit(main())
