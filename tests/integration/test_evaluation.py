"""Evaluation harness: metrics, determinism of trials, failure isolation, and a short end-to-end run."""

import json
import math

import numpy as np
import pytest

from spot_vapor.control.outcome import normalized_path_length, path_length
from spot_vapor.evaluation import report
from spot_vapor.evaluation.runner import ResultsFile, decimate, run_trials
from spot_vapor.evaluation.trials import make_specs, vary_world
from spot_vapor.sim.world import load_world, resolve_world


def test_path_metrics_match_hand_computation():
    # An L-shaped path: 3 m east then 4 m north; straight start-goal distance 5 m.
    xy = np.array([[0, 0], [1, 0], [3, 0], [3, 4]], dtype=float)
    assert path_length(xy) == pytest.approx(7.0)
    assert normalized_path_length(xy, (0, 0), (3, 4)) == pytest.approx(7.0 / 5.0)
    assert path_length(np.zeros((1, 2))) == 0.0


def test_wilson_interval_known_values():
    lo, hi = report.wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    lo, hi = report.wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-3)


def test_summary_counts_success_and_averages():
    records = [
        {"method": "dwa", "world": "w", "trial": 0, "outcome": "reached", "mean_current_a": 6.0,
         "normalized_path_length": 1.1},
        {"method": "dwa", "world": "w", "trial": 1, "outcome": "collision", "mean_current_a": 8.0,
         "normalized_path_length": 0.5},
    ]
    s = report.summarize(records)[("dwa", "w")]
    assert s["n"] == 2 and s["successes"] == 1 and s["success_rate"] == 0.5
    assert s["mean_current_a"] == pytest.approx(7.0) and s["normalized_path_length"] == pytest.approx(0.8)
    md = report.table_markdown(report.summarize(records))
    assert "| dwa | 50 [" in md and "(n=2)" in md


def test_trials_vary_deterministically_and_identically_across_methods():
    path = resolve_world("few-trees")
    world = load_world(path)
    a, b = vary_world(world, 3, 1), vary_world(world, 3, 1)
    assert a == b                                    # same seed, same trial
    assert vary_world(world, 3, 2) != a              # another trial differs
    assert vary_world(world, 4, 1) != a              # another evaluation seed differs
    assert vary_world(world, 3, 0) == world          # trial 0 is the world as written
    assert math.hypot(a.start.x - world.start.x, a.start.y - world.start.y) <= 0.3 * math.sqrt(2) + 1e-9
    specs = make_specs(["dwa", "goal"], [path], trials=2, seed=3)
    assert [(s.method, s.trial) for s in specs] == [("dwa", 0), ("goal", 0), ("dwa", 1), ("goal", 1)]


def test_decimate_keeps_ends_and_spacing():
    xy = np.stack([np.linspace(0, 1, 101), np.zeros(101)], axis=1)
    d = decimate(xy, 0.1)
    assert np.allclose(d[0], xy[0]) and np.allclose(d[-1], xy[-1])
    assert len(d) == 11


def test_results_file_ignores_torn_tail_and_rejects_foreign_header(tmp_path):
    path = tmp_path / "trials.jsonl"
    results = ResultsFile(path, {"seed": 0})
    results.add({"method": "dwa", "world": "w", "trial": 0, "outcome": "reached"})
    with open(path, "a") as f:
        f.write('{"method": "dwa", "wor')  # an interrupted write
    assert [r["trial"] for r in ResultsFile.read(path)] == [0]
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps({"format": "something-else"}) + "\n")
    from spot_vapor.config import ConfigError

    with pytest.raises(ConfigError, match="format"):
        ResultsFile.read(bad)


def test_a_resume_after_a_torn_last_line_keeps_every_trial(tmp_path):
    """A crash mid-write cut the last record: the next append starts on a line of its own (it was glued onto the
    torn line, that trial lost and every later read an error), and the torn trial counts as not done."""
    from spot_vapor.config import ConfigError

    path = tmp_path / "trials.jsonl"
    results = ResultsFile(path, {"seed": 0})
    for trial in range(3):
        results.add({"method": "dwa", "world": "w", "trial": trial, "outcome": "reached"})
    whole = path.read_bytes()
    for cut in (20, 1):                  # mid-record, and only its newline
        path.write_bytes(whole[:-cut])
        assert [r["trial"] for r in ResultsFile.read(path)] == [0, 1]
        resumed = ResultsFile(path, {"seed": 0})
        resumed.add({"method": "dwa", "world": "w", "trial": 2, "outcome": "reached"})
        resumed.add({"method": "dwa", "world": "w", "trial": 3, "outcome": "reached"})
        assert [r["trial"] for r in ResultsFile.read(path)] == [0, 1, 2, 3]
        assert ResultsFile.read_header(path)["seed"] == 0
    path.write_bytes(whole[:15])         # only a torn header: a fresh file
    assert ResultsFile.read_header(path) is None and ResultsFile.read(path) == []
    ResultsFile(path, {"seed": 7})
    assert ResultsFile.read_header(path)["seed"] == 7
    path.write_bytes(whole.replace(b'"trial": 1', b'"trial": 1,,'))
    with pytest.raises(ConfigError, match="line 3: not valid JSON"):
        ResultsFile.read(path)
    path.write_bytes(b"\xff\xfe" + whole)
    with pytest.raises(ConfigError, match="cannot read results file: not UTF-8"):
        ResultsFile.read(path)


def test_a_model_that_cannot_load_stops_the_evaluation_before_any_trial(tmp_path, capsys):
    from spot_vapor.cli import main

    corrupt = tmp_path / "vapor.pt"
    corrupt.write_bytes(b"PK\x03\x04 not a torch file")
    for model, named in ((f"vapor={corrupt}", str(corrupt)), (f"dwa={corrupt}", "the dwa planner takes no model")):
        out = tmp_path / "eval"
        assert main(["eval", "--methods", "vapor,dwa", "--worlds", "open", "--trials", "1", "--workers", "1",
                     "--model", model, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and named in err
        assert not out.exists()


def test_a_failing_trial_is_recorded_and_the_others_still_run(tmp_path):
    from spot_vapor.config import load_config

    config = load_config()
    path = resolve_world("open")
    # The vapor scorer with a model file that does not exist fails inside its worker; the goal trial must go on.
    specs = make_specs(["vapor", "goal"], [path], trials=1, seed=0,
                       model_paths={"vapor": str(tmp_path / "missing-model.pt")})
    results = ResultsFile(tmp_path / "trials.jsonl", {"seed": 0})
    records = {r["method"]: r for r in run_trials(specs, config, results, workers=2)}
    assert records["vapor"]["outcome"] == "error" and "missing-model.pt" in records["vapor"]["message"]
    assert records["goal"]["outcome"] == "reached"
    assert len(ResultsFile.read(tmp_path / "trials.jsonl")) == 2


def test_short_evaluation_end_to_end_is_reproducible(tmp_path):
    from spot_vapor.cli import main

    outs = [tmp_path / "a", tmp_path / "b"]
    assert main(["eval", "--methods", "dwa,goal", "--worlds", "open", "--trials", "2", "--seed", "5",
                 "--workers", "2", "--out", str(outs[0])]) == 0
    # b: one method first, the other added later with --resume: the same paired trials, the same results
    assert main(["eval", "--methods", "goal", "--worlds", "open", "--trials", "2", "--seed", "5",
                 "--workers", "2", "--out", str(outs[1])]) == 0
    assert main(["eval", "--methods", "dwa,goal", "--worlds", "open", "--trials", "2", "--seed", "5",
                 "--workers", "2", "--out", str(outs[1]), "--resume"]) == 0
    for out in outs:
        for name in ("trials.json", "table.md", "table.csv", "inference.md", "trajectories-open.png"):
            assert (out / name).exists(), name
    key = lambda r: (r["method"], r["trial"])  # noqa: E731
    a = sorted(json.loads((outs[0] / "trials.json").read_text()), key=key)
    b = sorted(json.loads((outs[1] / "trials.json").read_text()), key=key)
    assert len(a) == 4 and all(r["setting"] == "system" for r in a)
    table = (outs[0] / "table.md").read_text()
    assert "Setting: **system**" in table and "goal (planner without critic)" in table
    for ra, rb in zip(a, b):
        for field in ("method", "world", "trial", "outcome", "time_s", "path_length_m", "normalized_path_length",
                      "mean_current_a"):
            assert ra[field] == rb[field], field
    # --resume on a complete evaluation runs nothing new and keeps the table
    assert main(["eval", "--methods", "dwa,goal", "--worlds", "open", "--trials", "2", "--seed", "5",
                 "--workers", "2", "--out", str(outs[0]), "--resume"]) == 0
    assert len(json.loads((outs[0] / "trials.json").read_text())) == 4


def test_resume_with_other_trials_or_seed_is_refused(tmp_path, capsys):
    from spot_vapor.cli import main
    from spot_vapor.evaluation.runner import ResultsFile

    out = tmp_path / "e"
    out.mkdir()
    ResultsFile(out / "trials.jsonl", {"methods": ["goal"], "worlds": ["x"], "trials": 2, "seed": 5})
    assert main(["eval", "--methods", "goal", "--worlds", "open", "--trials", "2", "--seed", "5",
                 "--out", str(out), "--resume"]) == 2
    assert "worlds" in capsys.readouterr().err
    worlds = [str(resolve_world("open"))]
    ResultsFile(out / "trials.jsonl", {"methods": ["goal"], "worlds": worlds, "trials": 2, "seed": 5}).path.unlink()
    ResultsFile(out / "trials.jsonl", {"methods": ["goal"], "worlds": worlds, "trials": 2, "seed": 5,
                                       "setting": "system"})
    assert main(["eval", "--methods", "goal", "--worlds", "open", "--trials", "2", "--seed", "5",
                 "--out", str(out), "--resume", "--setting", "local"]) == 2
    assert "setting" in capsys.readouterr().err


def record(method, trial, outcome, current, length, world="w"):
    return {"method": method, "world": world, "trial": trial, "outcome": outcome, "mean_current_a": current,
            "normalized_path_length": length}


def test_the_critic_s_contribution_is_vapor_minus_goal_paired_by_trial():
    records = [record("vapor", k, "reached", 7.0 + 0.1 * k, 1.2) for k in range(10)] + \
        [record("goal", k, "reached" if k < 5 else "timeout", 7.5 + 0.1 * k, 1.0 + 0.05 * k) for k in range(10)]
    diff = report.contribution(records)["w"]
    d, lo, hi = diff["success"]
    assert d == pytest.approx(0.5) and 0.0 < lo < 0.5 < hi < 1.0
    d, lo, hi, pairs = diff["mean_current_a"]
    assert pairs == 10 and d == pytest.approx(-0.5) and lo == pytest.approx(-0.5) and hi == pytest.approx(-0.5)
    d, lo, hi, _ = diff["normalized_path_length"]
    assert d == pytest.approx(0.2 - 0.225) and lo < d < hi
    table = report.contribution_markdown(records)
    assert "vapor minus goal (planner without critic)" in table and "| w | +50 [" in table
    assert report.contribution_markdown([r for r in records if r["method"] == "vapor"]) == ""
    # An equal rate has an interval around 0; a world only one method ran is left out
    even = [record("vapor", 0, "reached", 7, 1), record("goal", 0, "reached", 7, 1), record("goal", 1, "timeout", 7, 1,
                                                                                              world="other")]
    d, lo, hi = report.contribution(even)["w"]["success"]
    assert d == 0 and lo < 0 < hi and "other" not in report.contribution(even)


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_a_signal_ends_an_evaluation_like_ctrl_c_keeping_finished_trials(tmp_path, signame):
    """`kill` (SIGTERM) or an inherited-ignored SIGINT must still stop `spot-vapor eval` cleanly: finished trials
    kept, tables written, exit status 130, and nothing recorded for the trial that was cut short."""
    import json
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "eval"
    args = [sys.executable, "-m", "spot_vapor", "eval", "--methods", "goal", "--worlds", "open", "--trials", "20",
            "--workers", "1", "--out", str(out)]
    # Start with SIGINT ignored, as a background job of a non-interactive shell does: a small launcher ignores it
    # and execs (the disposition survives exec). Not preexec_fn: that forks this pytest process, and after the
    # emulator tests its gRPC threads' fork handlers can abort the child before the exec.
    launcher = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                "os.execv(sys.argv[1], sys.argv[1:])")
    proc = subprocess.Popen([sys.executable, "-c", launcher, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    results = out / "trials.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        if results.exists() and len(results.read_text().splitlines()) >= 2:   # header + one finished trial
            break
        time.sleep(0.5)
    proc.send_signal(getattr(signal, signame))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted" in err
    records = [json.loads(line) for line in results.read_text().splitlines()[1:]]
    assert 1 <= len(records) < 20 and all(r["outcome"] != "error" for r in records)
    assert (out / "table.md").is_file() and (out / "trials.json").is_file()
