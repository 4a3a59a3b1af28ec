"""The trials' result files: Table 1 / Table 2 markdown, per-trial CSV, robustness JSON (pure).

``run_trials --out OUT.md`` writes, after every trial (so a partial run leaves valid files):

- ``OUT.md``: what was run (:class:`ReportMeta`), the paper's tables with its numbers beside ours
  (dualgrasp.sim.trials.markdown_table1/2), the error medians and maxima, the trials that were
  not SG + RS, the robustness trials, and the hand-written ``OUT.notes.md`` if present;
- ``OUT.csv``: one row per trial (dualgrasp.sim.trials.records_to_csv);
- ``OUT.robustness.json``: the robustness rows (when there are any).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence

from dualgrasp.sim import trials as tr
from dualgrasp.sim.robustness import RobustnessResult

__all__ = ["ReportMeta", "results_markdown", "summary_line", "write_results", "read_records", "read_robustness",
           "earlier_run_dates", "robustness_path", "notes_path"]

_RUNS_PREFIX = "- runs: "


@dataclass
class ReportMeta:
    """What a results file says about its run. ``per_set``: trials per set of ten (text, e.g.
    '5 (Table 2: 10)'); ``depth_model``: the models used (text); ``dates``: the runs' start
    times (text); ``status``: how far the run got."""

    mode: str
    sync_mode: str
    seed: int
    per_set: str
    camera_rate: float
    supersample: int
    depth_model: str
    command: str
    dates: str
    status: str = "running"
    errors: str = "ideal"          # the true robot's error profile and seed (dualgrasp.sim.errors)
    clock: str = "wall clock"      # what the workcell ran on (simulated time, its rate cap, workers)


def robustness_path(out: Path) -> Path:
    return Path(out).with_suffix(".robustness.json")


def notes_path(out: Path) -> Path:
    """The hand-written observations kept across regenerations."""
    return Path(out).with_suffix(".notes.md")


def _mm(summary: dict, key: str) -> str:
    return f"{1000 * summary[key]:.1f} mm" if key in summary else "-"


def _errors_section(records: Sequence[tr.TrialRecord]) -> List[str]:
    es = tr.error_summary(records)
    nan = float("nan")
    lines = ["## Errors (median / max over the trials)", "",
             f"- grasp point vs true marker centre: left {_mm(es, 'left_error_median')} / "
             f"{_mm(es, 'left_error_max')}, right {_mm(es, 'right_error_median')} / {_mm(es, 'right_error_max')}",
             f"- object yaw: {math.degrees(es.get('yaw_error_median', nan)):.2f} / "
             f"{math.degrees(es.get('yaw_error_max', nan)):.2f} deg",
             f"- placed pose vs intended: {_mm(es, 'place_error_median')} / {_mm(es, 'place_error_max')}",
             f"- start skew of the arms: {1000 * es.get('max_skew_median', nan):.1f} / "
             f"{1000 * es.get('max_skew_max', nan):.1f} ms"]
    if "true_grip_left_median" in es or "true_grip_right_median" in es:  # records of the truth-based errors
        lines.append(f"- true gripper tip vs its rib's grasp point at the clamp (the world's truth): left "
                     f"{_mm(es, 'true_grip_left_median')} / {_mm(es, 'true_grip_left_max')}, right "
                     f"{_mm(es, 'true_grip_right_median')} / {_mm(es, 'true_grip_right_max')}; tip depth below the "
                     f"rib's top left {_mm(es, 'true_tip_depth_left_median')}, right "
                     f"{_mm(es, 'true_tip_depth_right_median')}; pad strain {_mm(es, 'strain_median')} / "
                     f"{_mm(es, 'strain_max')}")
    wall = f"- wall time per trial: {es.get('wall_time_median', nan):.1f} / {es.get('wall_time_max', nan):.1f} s"
    if "sim_time_median" in es:
        wall += f" (simulated time {es['sim_time_median']:.1f} / {es['sim_time_max']:.1f} s)"
    return lines + [wall, ""]


def _robustness_section(robust: Sequence[RobustnessResult]) -> List[str]:
    lines = ["## Robustness trials", "", "| trial | expected | outcome | pass |", "|---|---|---|---|"]
    lines += [f"| {r.name} | {r.expected} | {r.outcome} | {'yes' if r.passed else 'NO'} |" for r in robust]
    return lines + [""]


def summary_line(records: Sequence[tr.TrialRecord]) -> str:
    """The results file's last line: ``summary: SG a/b RS c/d MP e/f TS g/h``. SG and RS count
    over every trial of the file (b = d = all); MP over the trials whose pairing was judged (``mp``
    >= 0: every trial that acquired targets), TS over those that judge the hand's selection (NL4,
    EL4: ``ts`` >= 0)."""
    n = len(records)
    sg = sum(1 for r in records if r.sg)
    rs = sum(1 for r in records if r.rs)
    mp = [r.mp for r in records if r.mp >= 0]
    ts = [r.ts for r in records if r.ts >= 0]
    return (f"summary: SG {sg}/{n} RS {rs}/{n} MP {sum(1 for m in mp if m)}/{len(mp)} "
            f"TS {sum(1 for t in ts if t)}/{len(ts)}")


def results_markdown(records: Sequence[tr.TrialRecord], robust: Sequence[RobustnessResult], meta: ReportMeta,
                     csv_name: str, notes: Optional[str] = None) -> str:
    """The results markdown (see the module docstring); ``csv_name`` is the CSV beside it,
    ``notes`` the text of the notes file (None: there is none)."""
    t1 = [r for r in records if r.table == 1]
    t2 = [r for r in records if r.table == 2]
    wall = sum(r.wall_time for r in records if math.isfinite(r.wall_time))
    lines = [f"# Trials in the simulated workcell: mode {meta.mode}, sync_mode {meta.sync_mode}", "",
             "Written by `scripts/run_trials` after every trial (a partial run is still a valid file).", "",
             f"- command: `{meta.command}`",
             f"- trials in this file: {len(t1)} Table 1 + {len(t2)} Table 2 (protocol: 200 Table 1 = 10 rows "
             f"x 2 sets x 10, 30 Table 2); robustness trials: {len(robust)}",
             f"- seed {meta.seed}, {meta.per_set} trials per set, camera {meta.camera_rate} Hz, "
             f"supersample {meta.supersample}, depth model `{meta.depth_model}`",
             f"- true robot: error profile {meta.errors}; time: {meta.clock}",
             f"{_RUNS_PREFIX}{meta.dates}; wall time of the trials in this file: {wall / 60:.1f} min",
             f"- status: {meta.status}", "",
             "Cells: ours (paper). ASR as the paper: mean of the SG_n and SG_y rates (SG), of the two RS "
             "rates (RS). Depth acquired once per set of ten (first trial of the set) and reused.", ""]
    if t1:
        lines += ["## Table 1", "", tr.markdown_table1(t1)]
    if t2:
        lines += ["## Table 2", "", tr.markdown_table2(t2),
                  "TS: the operator's hand (the photo cut-out) is rendered over the selected object; MP: every "
                  "object paired from its own two markers, the interference marker in none.", ""]
    if records:
        lines += _errors_section(records)
        failed = [r for r in records if not r.rs]
        if failed:
            lines += ["## Trials that were not SG + RS", ""]
            lines += [f"- {r.trial_id}: SG {int(r.sg)} RS {int(r.rs)}: {r.reason}" for r in failed]
            lines.append("")
    if robust:
        lines += _robustness_section(robust)
    if notes is not None:
        lines += ["## Notes", "", notes.strip(), ""]
    lines += [f"Per-trial data: `{csv_name}` (columns: {', '.join(tr.CSV_FIELDS)}; errors in m and rad, "
              "times in s).", "", summary_line(records), ""]
    return "\n".join(lines)


def write_results(out: Path, records: Sequence[tr.TrialRecord], robust: Sequence[RobustnessResult],
                  meta: ReportMeta) -> None:
    """Write OUT.md, OUT.csv and (with robustness rows) OUT.robustness.json."""
    out = Path(out)
    csv_path = out.with_suffix(".csv")
    csv_path.write_text(tr.records_to_csv(records))
    notes = notes_path(out).read_text() if notes_path(out).exists() else None
    out.write_text(results_markdown(records, robust, meta, csv_path.name, notes))
    if robust:
        robustness_path(out).write_text(json.dumps([r.to_dict() for r in robust], indent=1))


def read_records(csv_path: Path) -> List[tr.TrialRecord]:
    """The records of a results CSV ([] when there is none). Raises ValueError on a bad file."""
    csv_path = Path(csv_path)
    return tr.records_from_csv(csv_path.read_text()) if csv_path.exists() else []


def read_robustness(path: Path) -> List[RobustnessResult]:
    """The rows of a robustness JSON ([] when there is none). Raises ValueError on a bad file."""
    path = Path(path)
    if not path.exists():
        return []
    try:
        rows = json.loads(path.read_text())
    except ValueError as exc:
        raise ValueError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(rows, list):
        raise ValueError(f"{path}: expected a list of robustness results")
    return [RobustnessResult.from_dict(d) for d in rows]


def earlier_run_dates(markdown: str) -> Optional[str]:
    """The ``runs`` dates of an earlier results markdown (None when it has none), so a resumed
    run keeps them."""
    earlier = [ln[len(_RUNS_PREFIX):].split(";")[0] for ln in markdown.splitlines() if ln.startswith(_RUNS_PREFIX)]
    return earlier[0] if earlier else None
