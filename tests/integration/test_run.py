"""`spot-vapor run`: --json output, exit codes, telemetry files, and a clean stop on SIGINT (real SimBackend)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from spot_vapor.control.telemetry import read_run_log

KEYS = {"outcome", "time_s", "path_length_m", "normalized_path_length", "mean_current_a", "mode_switches"}


def spot_vapor(*args, **kw):
    env = {**os.environ, "SPOT_VAPOR_HEADLESS": "1", "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "spot_vapor", *args], capture_output=True, text=True, env=env,
                          timeout=180, **kw)


def test_run_json_prints_the_outcome_keys_and_writes_log_and_plot(tmp_path):
    proc = spot_vapor("run", "--backend", "sim", "--world", "open", "--planner", "goal", "--goal", "3", "0",
                      "--seed", "1", "--log", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert KEYS <= set(result)
    assert result["outcome"] == "reached" and result["world"] == "open" and result["seed"] == 1
    assert result["goal_xy"] == pytest.approx([3.0, 0.0])
    header, ticks, final = read_run_log(result["log_path"])
    assert header["seed"] == 1 and header["world"]["name"] == "open" and header["config"]["control"]
    assert ticks and final["outcome"] == "reached"
    assert Path(result["plot_path"]).stat().st_size > 5000


def test_the_readme_s_main_job_crosses_the_demo_world():
    """`spot-vapor run --backend sim`: the bundled demo world with the default planner reaches its goal."""
    proc = spot_vapor("run", "--backend", "sim", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["outcome"] == "reached" and result["world"] == "demo", result["message"]


def test_run_text_output_and_exit_code_for_a_failed_trial():
    proc = spot_vapor("run", "--world", "open", "--planner", "goal", "--time-limit", "1.0")
    assert proc.returncode == 1
    assert proc.stdout.startswith("TIMEOUT on open with goal")


def test_run_rejects_unknown_planner_and_bad_world(tmp_path):
    proc = spot_vapor("run", "--planner", "teleport")
    assert proc.returncode == 2 and "unknown planner" in proc.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: spot-vapor-world/1\nname: bad\n")
    proc = spot_vapor("run", "--world", str(bad))
    assert proc.returncode == 2 and "bad.yaml" in proc.stderr


def test_sigint_stops_the_robot_and_reports_stopped(tmp_path):
    env = {**os.environ, "SPOT_VAPOR_HEADLESS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "spot_vapor", "run", "--world", "open", "--planner", "goal",
                             "--log", str(tmp_path), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    try:
        deadline = time.time() + 120
        while time.time() < deadline:   # wait until the loop is ticking (signal handlers installed)
            logs = list(tmp_path.glob("*.jsonl"))
            if logs and logs[0].read_text().count('"type":"tick"') >= 5:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    result = json.loads(out)
    assert result["outcome"] == "stopped" and "SIGINT" in result["message"]
    _, ticks, final = read_run_log(result["log_path"])
    assert final["outcome"] == "stopped"


def test_backend_factory_builds_sim_and_requires_a_hostname_for_real():
    import argparse

    from spot_vapor.config import load_config
    from spot_vapor.driver.factory import add_backend_arguments, make_backend
    from spot_vapor.core.types import BackendError

    parser = argparse.ArgumentParser()
    add_backend_arguments(parser)
    config = load_config()
    sim = make_backend(parser.parse_args(["--world", "open", "--seed", "4"]), config)
    assert sim.name == "sim" and sim.world.name == "open" and sim.seed == 4
    with pytest.raises(BackendError, match="--hostname"):
        make_backend(parser.parse_args(["--backend", "real"]), config)


@pytest.mark.parametrize("argv, message", [
    (["--goal", "nan", "0"], "error: --goal: expected finite numbers, got [nan, 0.0]"),
    (["--goal", "inf", "0"], "error: --goal: expected finite numbers, got [inf, 0.0]"),
    (["--goal", "1e9", "0"], "error: --goal: 1e+09 0 from the start is (1e+09, 0) in world test-bare, outside its "
                             "bounds x [-3, 9], y [-4, 4]"),
    (["--goal", "1000", "1000"], "error: --goal: 1000 1000 from the start is (1000, 1000) in world test-bare"),
    (["--seed", "-1"], "error: --seed: must be within [0, 4294967295], got -1"),
    (["--time-limit", "-3"], "error: --time-limit: must be > 0, got -3.0"),
    (["--time-limit", "nan"], "error: --time-limit: expected a finite number, got nan"),
    (["--port", "0"], "error: --port: must be within [1, 65535], got 0"),
    (["--model", "some.pt"], "error: some.pt: the dwa planner takes no model file"),
])
def test_run_refuses_bad_flags_before_the_trial(argv, message, capsys):
    from spot_vapor.cli import main as cli_main

    assert cli_main(["run", "--world", "test-bare", *argv]) == 2
    assert capsys.readouterr().err.startswith(message)
