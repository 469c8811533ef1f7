"""Run trials in parallel worker processes, isolating failures and surviving interrupts.

Each trial runs in a child process of its own (forked: no re-import cost), so a trial that raises — or crashes
the interpreter outright — is recorded as that trial's ``error`` and the others go on. Every finished trial is
appended to ``trials.jsonl`` at once (one line, flushed and fsynced), so an interrupt loses only the trials in
flight, and ``--resume`` runs just the missing ones.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from collections import Counter
from dataclasses import asdict
from pathlib import Path

import numpy as np

from spot_vapor.atomic import open_append
from spot_vapor.config import read_text
from spot_vapor.evaluation.trials import TrialSpec, vary_world

RESULTS_FORMAT = "spot-vapor-eval/1"
TRAJECTORY_STEP_M = 0.1   # trajectories are stored decimated to this spacing


def run_one(spec: TrialSpec, config) -> dict:
    """Run one trial in this process; return its JSON-safe record (raises on failure)."""
    import torch

    torch.set_num_threads(1)  # one trial per core: intra-op threads would only fight each other
    from spot_vapor.control.loop import run_trial
    from spot_vapor.control.scorers import make_scorer
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.sim.world import load_world

    world = vary_world(load_world(spec.world_path), spec.seed, spec.trial)
    scorer = make_scorer(spec.method, config, spec.model_path)
    with SimBackend(world, config.sim, seed=world.seed) as backend:
        result = run_trial(backend, None, scorer, config, world=world, handle_signals=False, plot=False,
                           seed=world.seed, setting=spec.setting)
    scorer_ms = np.asarray(result.scorer_ms, dtype=float)
    return {
        "method": spec.method, "world": spec.world_name, "trial": spec.trial, "setting": spec.setting,
        "outcome": result.outcome, "time_s": result.time_s, "path_length_m": result.path_length_m,
        "normalized_path_length": result.normalized_path_length, "mean_current_a": result.mean_current_a,
        "mode_switches": result.mode_switches, "message": result.message,
        "freezing_fraction": result.freezing_fraction,
        "scorer_ms_median": float(np.median(scorer_ms)) if scorer_ms.size else None,
        "scorer_ms_mean": float(np.mean(scorer_ms)) if scorer_ms.size else None,
        "ticks": result.ticks, "recoveries": result.recoveries,
        "start": [world.start.x, world.start.y, world.start.yaw], "goal": [world.goal.x, world.goal.y],
        "vegetation_seed": world.seed,
        "trajectory": decimate(np.asarray(result.trajectory, dtype=float)).round(3).tolist(),
    }


def check_scorers(specs: list[TrialSpec], config) -> None:
    """Build each method's scorer once, here, before any trial: a model file that cannot load (missing, corrupt,
    of another ablation) stops the evaluation with a ConfigError naming the file, where each of that method's
    trials would fail inside its worker and the tables report 0 % success."""
    from spot_vapor.control.scorers import BUILTIN, make_scorer

    for method, model_path in dict.fromkeys((s.method, s.model_path) for s in specs):
        if method not in BUILTIN:
            import torch

            torch.set_num_threads(1)  # as in the workers; and no thread pool in the parent they are forked from
        make_scorer(method, config, model_path)


def decimate(xy: np.ndarray, step: float = TRAJECTORY_STEP_M) -> np.ndarray:
    """Keep points at least ``step`` apart (and the last one): small files, same picture."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) < 3:
        return xy
    keep = [0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - xy[keep[-1]])) >= step:
            keep.append(i)
    if keep[-1] != len(xy) - 1:
        keep.append(len(xy) - 1)
    return xy[keep]


def error_record(spec: TrialSpec, message: str) -> dict:
    return {"method": spec.method, "world": spec.world_name, "trial": spec.trial, "outcome": "error",
            "time_s": math.nan, "path_length_m": math.nan, "normalized_path_length": math.nan,
            "mean_current_a": math.nan, "mode_switches": 0, "message": message, "trajectory": []}


def _child(spec: TrialSpec, config, conn) -> None:
    # Interrupts are the parent's business: it stops the evaluation and kills the children. A child that caught a
    # terminal's Ctrl-C itself would record its trial as an error, and a resume would then skip that trial.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        record = run_one(spec, config)
    except BaseException as exc:  # noqa: BLE001 — everything a trial can raise becomes its recorded failure
        record = error_record(spec, f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=8)}")
    conn.send(record)
    conn.close()


class ResultsFile:
    """Append-safe JSON-lines results: a header line, then one line per finished trial. A torn last line (a crash
    during a write) is cut before the first append, so the trial it held runs again and the file stays readable."""

    def __init__(self, path: Path, header: dict):
        self.path = Path(path)
        open_append(self.path).close()
        if self.path.stat().st_size == 0:
            self._append({"format": RESULTS_FORMAT, **header})

    def _append(self, obj: dict) -> None:
        with open_append(self.path) as f:
            f.write(json.dumps(obj, allow_nan=True) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def add(self, record: dict) -> None:
        self._append(record)

    @staticmethod
    def read(path: Path) -> list[dict]:
        """Finished trial records; a torn last line (no newline: an interrupted write) is ignored, a bad header or
        any other line that is not JSON is an error naming the file and line."""
        return ResultsFile._parse(path)[1]

    @staticmethod
    def read_header(path: Path) -> dict | None:
        """The header line, or None while there is none (no file, an empty one, or only a torn first line)."""
        return ResultsFile._parse(path)[0]

    @staticmethod
    def _parse(path: Path) -> tuple[dict | None, list[dict]]:
        from spot_vapor.config import ConfigError

        path = Path(path)
        if not path.exists():
            return None, []
        lines = read_text(path, what="results file").split("\n")
        lines.pop()     # "" after the last newline, or a torn line (interrupted write): that trial runs again
        header, records = None, []
        for number, line in enumerate(lines):
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                raise ConfigError(str(path), f"line {number + 1}", "not valid JSON") from None
            if number == 0:
                if obj.get("format") != RESULTS_FORMAT:
                    raise ConfigError(str(path), "format", f"expected {RESULTS_FORMAT!r}, got {obj.get('format')!r}")
                header = obj
                continue
            records.append(obj)
        return header, records


def run_trials(specs: list[TrialSpec], config, results: ResultsFile, workers: int, progress=sys.stderr,
               trial_timeout_s: float = 1800.0) -> list[dict]:
    """Run ``specs`` with at most ``workers`` concurrent child processes; return the new records in finish order."""
    ctx = mp.get_context("fork")
    pending = list(specs)
    running: dict = {}  # conn -> (process, spec, started)
    done_records = []
    per_method = Counter()
    totals = Counter(s.method for s in specs)
    started_at = time.monotonic()
    try:
        while pending or running:
            while pending and len(running) < max(1, workers):
                spec = pending.pop(0)
                parent_conn, child_conn = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_child, args=(spec, config, child_conn), daemon=True)
                proc.start()
                child_conn.close()
                running[parent_conn] = (proc, spec, time.monotonic())
            ready = mp.connection.wait(list(running), timeout=1.0)
            for conn in list(running):
                proc, spec, t0 = running[conn]
                record = None
                if conn in ready:
                    try:
                        record = conn.recv()
                    except EOFError:  # the child died without answering (segfault, OOM kill)
                        proc.join(5)
                        record = error_record(spec, f"worker process died (exit code {proc.exitcode})")
                elif time.monotonic() - t0 > trial_timeout_s:
                    proc.kill()
                    record = error_record(spec, f"trial exceeded {trial_timeout_s:.0f} s of wall time")
                if record is None:
                    continue
                proc.join(5)
                conn.close()
                del running[conn]
                results.add(record)
                done_records.append(record)
                per_method[spec.method] += 1
                elapsed = time.monotonic() - started_at
                status = ", ".join(f"{m} {per_method[m]}/{totals[m]}" for m in totals)
                print(f"[{len(done_records)}/{len(specs)} trials, {elapsed:.0f} s] {spec.method} on "
                      f"{spec.world_name} #{spec.trial}: {record['outcome']}  ({status})", file=progress, flush=True)
    finally:
        for conn, (proc, _, _) in running.items():
            if proc.is_alive():
                proc.kill()
            proc.join(5)
    return done_records


def spec_dict(spec: TrialSpec) -> dict:
    return asdict(spec)
