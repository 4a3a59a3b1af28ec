"""run_trials' command line and plan (what it runs, in which workcell, what its results file says)."""
import datetime
import sys
from pathlib import Path

import pytest

from dualgrasp.resources import package_root
from dualgrasp.sim import trials as tr
from dualgrasp.sim.experiment import (clock_text, errors_text, ik_trial_command, merge_records, parse_options,
                                      plan_trials, report_meta, run_dates, shard_command, shard_trials,
                                      workcell_args)

DOC = "run_trials: the paper's experiments.\n\nMore text."


def test_defaults_and_resolved_paths(tmp_path):
    o = parse_options([], DOC)
    assert (o.table, o.mode, o.sync_mode, o.trials, o.seed, o.camera_rate, o.supersample, o.window) == \
        ("1", "improved", "stamp", 10, 0, 10.0, 2, 20)
    assert o.out == (package_root() / "bench" / "results" / "trials_improved.md").resolve()
    assert o.work_dir == (package_root() / "out" / "trials").resolve()
    assert parse_options(["--mode", "paper"], DOC).out.name == "trials_paper.md"
    o = parse_options(["--out", "x.md", "--demo", "d", "--depth-model", "m.yaml"], DOC)
    assert o.out.is_absolute() and o.demo.is_absolute() and o.depth_model.is_absolute()
    assert o.argv == ["--out", "x.md", "--demo", "d", "--depth-model", "m.yaml"]
    # an error profile file is resolved (the nodes run in ROS_HOME); a shipped name stays a name
    assert Path(parse_options(["--errors", "profiles/x.yaml"], DOC).errors).is_absolute()
    assert parse_options(["--errors", "baxter"], DOC).errors == "baxter"


@pytest.mark.parametrize("argv", [["--trials", "0"], ["--trials", "11"], ["--table2-trials", "12"], ["--table", "3"],
                                  ["--workers", "0"], ["--sim-rate", "-1"], ["--wall-clock", "--sim-rate", "1"]])
def test_bad_usage_exits_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        parse_options(argv, DOC)
    assert exc.value.code == 2


def test_plans():
    full = plan_trials(parse_options(["--table", "all"], DOC))
    assert len(full.trials) == 230 and full.per_set_label == "10"
    quick = plan_trials(parse_options(["--table", "all", "--quick", "--table2-trials", "9"], DOC))
    assert {t.row for t in quick.trials} == {"NL_d3", "NL3"} and quick.per_set == quick.per_set2 == 2
    assert {t.row for t in plan_trials(parse_options(["--quick"], DOC)).trials} == {"NL_d3"}
    mixed = plan_trials(parse_options(["--table", "all", "--trials", "5", "--table2-trials", "10"], DOC))
    assert len(mixed.trials) == 100 + 30 and mixed.per_set_label == "5 (Table 2: 10)"
    only = plan_trials(parse_options(["--only-robustness", "--rows", "NL_d1"], DOC))
    assert only.trials == [] and len(only.requested("1", 0)) == 20
    with pytest.raises(ValueError, match="unknown rows"):
        plan_trials(parse_options(["--rows", "NL_d9"], DOC))


def test_workcell_args():
    o = parse_options(["--table", "2", "--mode", "paper", "--camera-rate", "5"], DOC)
    args = workcell_args(o, Path("/m.yaml"))
    assert args == {"hands": "true", "camera_rate": 5.0, "supersample": 2, "mode": "paper", "sync_mode": "stamp",
                    "depth_model": Path("/m.yaml"), "ik": "local", "table_below_camera": "0.50", "sim_time": "true"}
    assert workcell_args(o, "m", ik="service", hands=False)["hands"] == "false"
    assert workcell_args(parse_options([], DOC), "m")["hands"] == "false"


def test_meta_dates_and_the_ik_trial_command(tmp_path):
    o = parse_options(["--quick", "--seed", "3"], DOC)
    plan = plan_trials(o)
    root = package_root()
    meta = report_meta(o, plan, {"lighting": root / "out" / "l.yaml", "natural": root / "out" / "n.yaml"}, "now")
    assert meta.depth_model == "lighting: out/l.yaml, natural: out/n.yaml"
    assert meta.command == "run_trials --quick --seed 3" and meta.per_set == "2" and meta.seed == 3
    now = datetime.datetime(2026, 12, 13, 5, 34, tzinfo=datetime.timezone.utc)
    assert run_dates(now) == "2026-12-13 05:34 UTC"
    assert run_dates(now, "2026-12-12 10:00 UTC") == "2026-12-12 10:00 UTC, 2026-12-13 05:34 UTC (--resume)"
    cmd = ik_trial_command("/x/run_trials", o, Path("/m.yaml"), tmp_path / "ik.json")
    assert cmd[:2] == [sys.executable, "/x/run_trials"]
    assert cmd[cmd.index("--ik-trial") + 1] == str(tmp_path / "ik.json")
    assert cmd[cmd.index("--depth-model") + 1] == "/m.yaml" and cmd[cmd.index("--work-dir") + 1] == str(o.work_dir)
    again = parse_options(cmd[2:], DOC)  # the subprocess parses its own command line
    assert again.ik_trial == tmp_path / "ik.json" and again.mode == o.mode and again.camera_rate == o.camera_rate


def test_errors_and_time_options_reach_the_workcell_and_the_results_file():
    o = parse_options(["--errors", "baxter", "--errors-seed", "4", "--sim-rate", "1.0"], DOC)
    args = workcell_args(o, "m")
    assert (args["errors"], args["errors_seed"], args["sim_time"], args["sim_rate"]) == ("baxter", 4, "true", 1.0)
    assert errors_text(o) == "baxter seed 4" and clock_text(o) == "simulated (lockstep), capped at 1x"
    o = parse_options(["--wall-clock", "--workers", "2"], DOC)
    args = workcell_args(o, "m")
    assert args["sim_time"] == "false" and "errors" not in args and "sim_rate" not in args
    assert clock_text(o) == "wall clock, 2 workcells side by side"
    assert errors_text(parse_options([], DOC)) == "ideal (the mock's config)"
    assert clock_text(parse_options([], DOC)) == "simulated (lockstep), as fast as the CPU allows"
    meta = report_meta(parse_options(["--errors", "harsh"], DOC), plan_trials(parse_options([], DOC)), {}, "d")
    assert (meta.errors, meta.clock) == ("harsh", "simulated (lockstep), as fast as the CPU allows")
    ik = ik_trial_command("rt", parse_options(["--errors", "baxter", "--errors-seed", "2", "--sim-rate", "1"], DOC),
                          Path("m"), Path("o"))
    assert ik[ik.index("--errors") + 1] == "baxter" and ik[ik.index("--errors-seed") + 1] == "2"
    assert ik[ik.index("--sim-rate") + 1] == "1.0"


def test_shards_keep_sets_whole_and_balance_the_trials():
    trials = tr.protocol_trials("all", 0, 3, ["NL_d1", "NL_d2", "EL_d1", "NL3"], 2)
    parts = shard_trials(trials, 2)
    assert sorted(t.trial_id for p in parts for t in p) == sorted(t.trial_id for t in trials)
    for p in parts:
        order = [trials.index(t) for t in p]
        assert order == sorted(order)                       # plan order within a worker
    owner = {t.set_id: i for i, p in enumerate(parts) for t in p}
    assert all(t in parts[owner[t.set_id]] for t in trials)  # a set (one depth acquisition) stays in one worker
    assert abs(len(parts[0]) - len(parts[1])) <= 3
    assert [len(p) for p in shard_trials(trials[:3], 4)] == [3, 0, 0, 0]
    with pytest.raises(ValueError):
        shard_trials(trials, 0)


def test_merge_records_in_trial_order_last_record_wins():
    trials = tr.protocol_trials("1", 0, 2, ["NL_d1"])
    rec = lambda t, note="": tr.TrialRecord(t.trial_id, 1, t.row, t.set_id, t.index, t.deflected, "improved",  # noqa
                                            "stamp", 0, note=note)
    extra = tr.TrialRecord("T9/old", 1, "x", "x", 0, False, "improved", "stamp", 0)
    merged = merge_records(trials, [rec(trials[3]), extra, rec(trials[0], "first"), rec(trials[1]),
                                    rec(trials[0], "rerun")])
    assert [r.trial_id for r in merged] == [trials[0].trial_id, trials[1].trial_id, trials[3].trial_id, "T9/old"]
    assert merged[0].note == "rerun"


def test_a_worker_gets_the_parents_options_but_its_own_trials_port_and_files(tmp_path):
    o = parse_options(["--rows", "NL_d3", "--workers", "2", "--out", str(tmp_path / "r.md"), "--port", "11311",
                       "--robustness", "--resume", "--errors", "baxter", "--work-dir", str(tmp_path)], DOC)
    cmd = shard_command("/x/run_trials", o, tmp_path / "w0" / "trials.json", 12345, tmp_path / "w0" / "trials.md")
    assert cmd[:2] == [sys.executable, "/x/run_trials"]
    rest = cmd[2:]
    for parent_only in ("--workers", "--robustness", "--resume", "11311", str(tmp_path / "r.md")):
        assert parent_only not in rest
    assert rest[rest.index("--rows") + 1] == "NL_d3" and rest[rest.index("--errors") + 1] == "baxter"
    assert rest[rest.index("--shard-trials") + 1] == str(tmp_path / "w0" / "trials.json")
    assert rest[rest.index("--port") + 1] == "12345"
    assert rest[rest.index("--out") + 1] == str(tmp_path / "w0" / "trials.md")
    assert rest.count("--work-dir") == 1 and rest[rest.index("--work-dir") + 1] == str(o.work_dir)
    assert parse_options(rest, DOC).shard_trials == (tmp_path / "w0" / "trials.json").resolve()


def test_verify_and_camera_calibration_options(tmp_path):
    o = parse_options(["--verify", "--camera-calibration", str(tmp_path / "c.yaml")], DOC)
    args = workcell_args(o, "m")
    assert args["verify"] == "true" and args["camera_calibration"] == tmp_path / "c.yaml"
    assert "verify" not in workcell_args(parse_options([], DOC), "m")
    cmd = ik_trial_command("/x/run_trials", o, Path("/m.yaml"), tmp_path / "ik.json")
    again = parse_options(cmd[2:], DOC)
    assert again.verify and again.camera_calibration == tmp_path / "c.yaml"
    for paper in (["--mode", "paper", "--verify"], ["--mode", "paper", "--camera-calibration", "c.yaml"]):
        with pytest.raises(SystemExit):
            parse_options(paper, DOC)
