"""`--engine ray` on one local Ray of 2 CPUs bound to 127.0.0.1: the trials and collection runs of the local
engine, appended to the same results file, `--resume` across engines, a dead worker retried once; and the default
engine needs no Ray."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from spot_vapor.cli import main
from spot_vapor.config import load_config
from spot_vapor.collection.collect import collect, run_path
from spot_vapor.datasets.rawlog import read_rawlog
from spot_vapor.core.ray_engine import LOCAL_RAY_ENVIRONMENT, run_tasks

# A goal 1.5 m from where the robot counts as arrived: a trial of a few sim seconds.
SHORT_WORLD = """format: spot-vapor-world/1
name: ray-short
description: Bare ground, the goal 2.5 m ahead.
bounds: {xmin: -3, ymin: -3, xmax: 6, ymax: 3}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 2.5, y: 0.0, tolerance: 1.0}
time_limit_s: 20
seed: 5
"""
TIMINGS = ("scorer_ms_median", "scorer_ms_mean")       # wall-clock figures: the only fields that differ by run


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray for the module: 2 CPUs, every process on 127.0.0.1, no dashboard, no usage statistics. The
    engine finds it connected and uses it."""
    saved = {name: os.environ.get(name) for name in LOCAL_RAY_ENVIRONMENT}
    os.environ.update(LOCAL_RAY_ENVIRONMENT)      # read when Ray is imported
    import ray
    from ray._private import ray_constants

    assert not ray_constants.ENABLE_RAY_CLUSTER, "Ray was imported before the loopback setting"
    for attempt in range(2):
        try:
            ray.init(address="local", num_cpus=2, num_gpus=0, include_dashboard=False, _node_ip_address="127.0.0.1",
                     log_to_driver=False)
            break
        except Exception:   # the raylet gives its agents 15 s to start: on a loaded machine a second try may do
            ray.shutdown()
            if attempt:
                raise
    assert ray.util.get_node_ip_address() == "127.0.0.1"
    # the test's own job functions reach the workers by value (this module is not importable there)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield ray
    ray.shutdown()
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


def test_the_default_engine_imports_no_ray():
    code = ("import sys; from spot_vapor.cli import build_parser; build_parser(); "
            "import spot_vapor.evaluation.runner, spot_vapor.collection.collect; print('ray' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_the_ray_engine_without_ray_installed_is_an_error_naming_the_extra_before_any_work(monkeypatch, tmp_path,
                                                                                          capsys):
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else find_spec(name, *a))
    out = tmp_path / "eval"
    assert main(["eval", "--methods", "goal", "--worlds", "open", "--engine", "ray", "--out", str(out)]) == 2
    assert "error: --engine: ray: Ray is not installed: pip install 'spot-vapor[cluster]'" in capsys.readouterr().err
    assert not out.exists()


def test_eval_on_ray_gives_the_local_engines_trials_in_the_same_file_and_resumes_across_engines(local_ray,
                                                                                              tmp_path):
    from spot_vapor.evaluation.runner import ResultsFile, run_trials
    from spot_vapor.evaluation.trials import make_specs

    world = tmp_path / "ray-short.yaml"
    world.write_text(SHORT_WORLD)
    # Both trials on the local engine, into a results file as `eval` starts it ...
    header = {"methods": ["goal"], "worlds": [str(world)], "trials": 2, "seed": 3, "setting": "system"}
    local = ResultsFile(tmp_path / "local.jsonl", header)
    run_trials(make_specs(["goal"], [world], 2, 3), load_config(), local, workers=2, progress=open(os.devnull, "w"))
    lines = local.path.read_text().splitlines()
    assert len(lines) == 3
    # ... and an evaluation the local engine left after its first trial, finished on Ray with --resume.
    out = tmp_path / "eval"
    out.mkdir()
    first = next(line for line in lines[1:] if json.loads(line)["trial"] == 0)
    (out / "trials.jsonl").write_text(lines[0] + "\n" + first + "\n")
    assert main(["eval", "--methods", "goal", "--worlds", str(world), "--trials", "2", "--seed", "3",
                 "--engine", "ray", "--resume", "--out", str(out)]) == 0
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert records[0] == json.loads(lines[0]) and [r["trial"] for r in records[1:]] == [0, 1]

    def trials(rows):
        return {r["trial"]: {k: v for k, v in r.items() if k not in TIMINGS} for r in rows}

    expected = trials(json.loads(line) for line in lines[1:])
    assert trials(records[1:]) == expected
    assert expected[1]["outcome"] == "reached" and expected[1]["trajectory"]


def test_collect_on_ray_writes_the_local_engines_logs(local_ray, tmp_path):
    config = load_config()
    collect(tmp_path / "local", 1, 0.01, 4, config, progress=None)
    summaries = collect(tmp_path / "ray", 1, 0.01, 4, config, progress=None, engine="ray")
    assert summaries[0].error is None and summaries[0].path == str(run_path(tmp_path / "ray", 0))
    a, b = read_rawlog(run_path(tmp_path / "local", 0)), read_rawlog(run_path(tmp_path / "ray", 0))
    assert b.complete and len(b) == 6
    np.testing.assert_array_equal(a.ticks, b.ticks)
    assert a.header["info"] == b.header["info"]
    again = collect(tmp_path / "ray", 1, 0.01, 4, config, progress=None, engine="ray")
    assert again[0].skipped


def _die_then_answer(attempts_dir, deaths):
    """Kill the worker the first ``deaths`` times it is run (counted in files), then answer."""
    from pathlib import Path

    attempts = Path(attempts_dir)
    attempts.mkdir(exist_ok=True)
    tried = len(list(attempts.iterdir()))
    if tried < deaths:
        (attempts / str(tried)).touch()
        os._exit(1)
    return tried


def test_a_job_whose_worker_dies_runs_once_more_and_fails_if_it_dies_again(local_ray, tmp_path):
    said = []
    outcomes = {o.index: o for o in run_tasks(_die_then_answer, [(str(tmp_path / "once"), 1),
                                                                  (str(tmp_path / "twice"), 2)],
                                               describe=lambda i: f"job {i}", progress=said.append)}
    assert outcomes[0].error is None and outcomes[0].result == 1
    assert outcomes[1].result is None and "its Ray worker died twice (WorkerCrashedError" in outcomes[1].error
    assert sorted(said) == ["job 0: its Ray worker died (WorkerCrashedError); running it once more",
                            "job 1: its Ray worker died (WorkerCrashedError); running it once more"]
