"""Run trials in parallel, isolating failures and surviving interrupts.

Two engines run the same trial function (``trial_record``) on the same specs, so they give the same records:
- ``processes`` (the default): each trial in a child process of its own (forked: no re-import cost), so a trial
  that raises — or crashes the interpreter outright — is recorded as that trial's ``error`` and the others go on;
- ``ray``: each trial a Ray task (spot_vapor/core/ray_engine.py) on a cluster or a local Ray; its world travels with the
  task, parsed here; a trial whose worker dies runs once more, and is recorded as an error if it dies again.
Every finished trial is appended to ``trials.jsonl`` at once (one line, flushed and fsynced), by this process, so
an interrupt loses only the trials in flight, and ``--resume`` runs just the missing ones, with either engine.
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
from contextlib import closing
from pathlib import Path

import numpy as np

from spot_vapor.core.atomic import open_append
from spot_vapor.config import read_text
from spot_vapor.evaluation.trials import TrialSpec, vary_world

RESULTS_FORMAT = "spot-vapor-eval/1"
TRAJECTORY_STEP_M = 0.1   # trajectories are stored decimated to this spacing


def run_one(spec: TrialSpec, config, world=None) -> dict:
    """Run one trial in this process; return its JSON-safe record (raises on failure). ``world``: the spec's world
    file as loaded (None: load it here)."""
    import torch

    torch.set_num_threads(1)  # one trial per core: intra-op threads would only fight each other
    from spot_vapor.control.loop import run_trial
    from spot_vapor.control.scorers import make_scorer
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.sim.world import load_world

    world = vary_world(world if world is not None else load_world(spec.world_path), spec.seed, spec.trial)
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


def trial_record(spec: TrialSpec, config, world=None) -> dict:
    """``run_one``'s record, or the error record of what it raised: what either engine records for a trial."""
    try:
        return run_one(spec, config, world)
    except BaseException as exc:  # noqa: BLE001 — everything a trial can raise becomes its recorded failure ...
        if isinstance(exc, KeyboardInterrupt):      # ... but an interrupt: Ray cancels a task with one
            raise
        return error_record(spec, f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=8)}")


def _child(spec: TrialSpec, config, conn) -> None:
    # Interrupts are the parent's business: it stops the evaluation and kills the children. A child that caught a
    # terminal's Ctrl-C itself would record its trial as an error, and a resume would then skip that trial.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    conn.send(trial_record(spec, config))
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


class _Finished:
    """Appends each finished trial's record to the results file, keeps it, and prints a progress line."""

    def __init__(self, specs: list[TrialSpec], results: ResultsFile, progress):
        self.results, self.progress, self.total = results, progress, len(specs)
        self.records: list[dict] = []
        self.per_method = Counter()
        self.totals = Counter(s.method for s in specs)
        self.started_at = time.monotonic()

    def add(self, spec: TrialSpec, record: dict) -> None:
        self.results.add(record)
        self.records.append(record)
        self.per_method[spec.method] += 1
        elapsed = time.monotonic() - self.started_at
        status = ", ".join(f"{m} {self.per_method[m]}/{self.totals[m]}" for m in self.totals)
        print(f"[{len(self.records)}/{self.total} trials, {elapsed:.0f} s] {spec.method} on "
              f"{spec.world_name} #{spec.trial}: {record['outcome']}  ({status})", file=self.progress, flush=True)


def run_trials(specs: list[TrialSpec], config, results: ResultsFile, workers: int | None, progress=None,
               trial_timeout_s: float = 1800.0, engine: str = "processes", ray_address: str | None = None
               ) -> list[dict]:
    """Run ``specs`` with the engine, at most ``workers`` at a time (None: the cores there are; for Ray the
    cluster's CPUs); append each record to ``results`` as it finishes; return the new records in finish order.
    Progress lines go to ``progress`` (None: sys.stderr as it is at the call, not as it was at import)."""
    progress = sys.stderr if progress is None else progress
    finished = _Finished(specs, results, progress)
    if engine == "ray":
        _run_on_ray(specs, config, finished, workers, trial_timeout_s, ray_address, progress)
    else:
        _run_in_processes(specs, config, finished, workers or os.cpu_count() or 1, trial_timeout_s)
    return finished.records


def _run_on_ray(specs, config, finished: _Finished, workers, trial_timeout_s, ray_address, progress) -> None:
    from spot_vapor.core.ray_engine import run_tasks
    from spot_vapor.sim.world import load_world

    worlds = {path: load_world(path) for path in dict.fromkeys(s.world_path for s in specs)}
    jobs = [(spec, config, worlds[spec.world_path]) for spec in specs]
    # closing: an interrupt cancels the tasks in flight (and stops a local Ray) at once
    with closing(run_tasks(trial_record, jobs, address=ray_address, max_in_flight=workers, timeout_s=trial_timeout_s,
                           describe=lambda i: _trial_name(specs[i]),
                           progress=lambda message: print(message, file=progress, flush=True))) as outcomes:
        for outcome in outcomes:
            spec = specs[outcome.index]
            finished.add(spec, outcome.result if outcome.error is None else error_record(spec, outcome.error))


def _trial_name(spec: TrialSpec) -> str:
    return f"{spec.method} on {spec.world_name} #{spec.trial}"


def _run_in_processes(specs, config, finished: _Finished, workers: int, trial_timeout_s: float) -> None:
    ctx = mp.get_context("fork")
    pending = list(specs)
    running: dict = {}  # conn -> (process, spec, started)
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
                finished.add(spec, record)
    finally:
        for conn, (proc, _, _) in running.items():
            if proc.is_alive():
                proc.kill()
            proc.join(5)

