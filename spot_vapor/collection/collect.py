"""`spot-vapor collect`: drive the simulated Spot through procedurally generated worlds like a teleoperator, logging
every control tick to a raw log (datasets/rawlog.py).

Run i of a collection uses world seed ``seed * 1000 + i``: ``generate_world(world_seed)`` -> ``SimBackend(world,
sim_config, world_seed)`` -> a Wanderer seeded from the same number, so one seed determines every byte of driving.
Run i is written to ``OUT/run-<i:04d>.vlog``. A run is complete when its log has a footer; rerunning the command
skips complete runs and redoes incomplete ones from the start (deterministic, so the redo reproduces what was lost).

Per tick (``command_rate_hz``, default 10 Hz): read state and the latest scan, ask the driver (wanderer or
operator) for a command, send it with ``command_duration_s`` (0.5 s, Spot's expiring command), append (state,
command, perception maps of the scan) to the log, let ``1 / command_rate_hz`` of sim time pass. The maps are
computed by perception's scan_cost_maps, once per new scan.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from spot_vapor.config import Config, to_dict
from spot_vapor.datasets.rawlog import LogTick, RawLogWriter, is_complete, read_rawlog

RUN_PATTERN = "run-{index:04d}.vlog"


def run_path(out_dir: str | Path, index: int) -> Path:
    return Path(out_dir) / RUN_PATTERN.format(index=index)


def world_seed(seed: int, index: int) -> int:
    return int(seed) * 1000 + int(index)


@dataclass
class RunSummary:
    index: int
    path: str
    world: str
    world_seed: int
    skipped: bool          # already complete: not driven again
    ticks: int
    sim_s: float
    wall_s: float
    bytes: int
    collisions: int = 0
    recoveries: int = 0
    error: str | None = None   # the run failed (its log has no footer; the next collect retries it)

    @property
    def sim_per_wall(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("nan")


def _numeric_extras(state) -> dict[str, tuple[str, tuple[int, ...]]]:
    """Float-valued state extras (e.g. the simulator's foot_force) become optional log fields."""
    out = {}
    for name, value in sorted(state.extras.items()):
        arr = np.asarray(value)
        if arr.dtype.kind in "fiu" and arr.size <= 64:
            out[name] = ("<f4", tuple(arr.shape))
    return out


def collect_run(index: int, seed: int, minutes: float, config: Config, out_dir: str | Path,
                progress: Callable[[str], None] | None = None) -> RunSummary:
    """Drive run ``index`` for ``minutes`` of sim time into OUT/run-<index>.vlog (replacing an incomplete file)."""
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.collection.wander import Wanderer
    from spot_vapor.perception.costmaps import scan_cost_maps
    from spot_vapor.sim.worldgen import generate_world, world_to_yaml

    path = run_path(out_dir, index)
    ws = world_seed(seed, index)
    cc = config.learning.collect
    world = generate_world(ws)
    wall0 = time.monotonic()
    rng = np.random.default_rng([ws, 0x3A7D])     # the driver's own stream, derived from the world seed
    dt = 1.0 / cc.command_rate_hz
    n_ticks = int(round(minutes * 60.0 * cc.command_rate_hz))
    writer = None
    with SimBackend(world, config.sim, seed=ws) as backend:
        backend.stand()
        b = world.bounds
        if cc.driver == "operator":
            from spot_vapor.collection.operator import Operator
            from spot_vapor.sim.world import expand_world

            driver = Operator(cc.operator, config.control.limits, world, expand_world(world), rng, dt)
        else:
            driver = Wanderer(cc.wander, config.control.limits, (b.xmin, b.ymin, b.xmax, b.ymax), rng, dt,
                                route=((world.start.x, world.start.y), (world.goal.x, world.goal.y)))
        maps, maps_scan_time = None, math.nan
        collisions, last_contact = 0, None
        next_report = 30.0
        try:
            t0 = backend.now()
            for tick_index in range(n_ticks):
                state = backend.read_state()
                scan = backend.read_scan()
                if writer is None:
                    writer = RawLogWriter(
                        path, source="sim", config=to_dict(config), perception=to_dict(config.perception),
                        world=world.name, extras=_numeric_extras(state), solid_contact_reported=True,
                        flush_interval_s=cc.flush_interval_s,
                        info={"run_index": index, "seed": seed, "world_seed": ws, "minutes": minutes,
                              "driver": cc.driver,
                              "world_yaml": world_to_yaml(world), "command_rate_hz": cc.command_rate_hz,
                              "command_duration_s": cc.command_duration_s})
                if scan is not None and scan.time_s != maps_scan_time:
                    maps, maps_scan_time = scan_cost_maps(scan, config.perception), scan.time_s
                command = driver.command(state)
                backend.send_velocity(*command, cc.command_duration_s)
                if state.solid_contact is not None and last_contact is None:
                    collisions += 1
                last_contact = state.solid_contact
                writer.append(LogTick(
                    state=state, command=command,
                    intensity_map=None if maps is None else maps.intensity,
                    height_map=None if maps is None else maps.height,
                    intensity_valid=True if maps is None else maps.intensity_valid,
                    scan_time_s=maps_scan_time, extras=state.extras))
                backend.sleep(dt)
                sim_s = backend.now() - t0
                if progress is not None and sim_s >= next_report:
                    next_report += 30.0
                    wall = time.monotonic() - wall0
                    progress(f"  run {index:04d}: {sim_s / 60:.1f}/{minutes:g} sim min, "
                             f"{sim_s / max(wall, 1e-9):.2f}x real time, {writer.bytes_written / 1e6:.1f} MB")
            sim_s = backend.now() - t0
        except BaseException:
            if writer is not None:
                writer.abandon()       # no footer: the next collect redoes this run
            raise
    wall_s = time.monotonic() - wall0
    writer.close({"reason": "complete", "sim_s": sim_s, "wall_s": wall_s, "collisions": collisions,
                  "recoveries": driver.recoveries, "mode_time_s": driver.mode_time_s,
                  "near_misses": driver.near_misses})
    return RunSummary(index=index, path=str(path), world=world.name, world_seed=ws, skipped=False,
                      ticks=writer.ticks, sim_s=sim_s, wall_s=wall_s, bytes=writer.bytes_written,
                      collisions=collisions, recoveries=driver.recoveries)


def _skipped_summary(index: int, seed: int, path: Path) -> RunSummary:
    log = read_rawlog(path, decode_ticks=False)
    footer = log.footer or {}
    return RunSummary(index=index, path=str(path), world=str(log.header.get("world")), world_seed=world_seed(seed, index),
                      skipped=True, ticks=int(footer.get("ticks", 0)), sim_s=float(footer.get("sim_s", 0.0)),
                      wall_s=float(footer.get("wall_s", 0.0)), bytes=path.stat().st_size,
                      collisions=int(footer.get("collisions", 0)), recoveries=int(footer.get("recoveries", 0)))


def _worker(args):
    index, seed, minutes, config, out_dir = args
    import torch  # noqa: F401  (keep BLAS/torch threads at 1 in workers; nothing here needs more)

    torch.set_num_threads(1)
    return collect_run(index, seed, minutes, config, out_dir, progress=_stderr)


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def collect_run_in_memory(index: int, seed: int, minutes: float, config: Config) -> tuple[RunSummary, bytes]:
    """``collect_run`` into a temp folder of the machine it runs on: its summary and the log's bytes. For a Ray
    worker, whose files would stay on its node: the process that submitted the run writes the log."""
    import tempfile

    import torch

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="spot-vapor-collect-") as tmp:
        summary = collect_run(index, seed, minutes, config, tmp, progress=_stderr)
        return summary, Path(summary.path).read_bytes()


def collect(out_dir: str | Path, worlds: int, minutes: float, seed: int, config: Config, workers: int | None = 1,
            progress: Callable[[str], None] | None = _stderr, engine: str = "processes",
            ray_address: str | None = None) -> list[RunSummary]:
    """Collect ``worlds`` runs of ``minutes`` each into ``out_dir``; complete runs are skipped. Returns summaries in
    run order. ``engine`` "processes": ``workers`` simulator processes here (None: 1); "ray": each run a Ray task
    (spot_vapor/core/ray_engine.py), at most ``workers`` at a time (None: the cluster's CPUs), its log written here
    atomically when the run is done."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda message: None)
    summaries: dict[int, RunSummary] = {}
    todo = []
    for i in range(worlds):
        path = run_path(out_dir, i)
        if path.exists() and is_complete(path):
            summaries[i] = _skipped_summary(i, seed, path)
        else:
            todo.append(i)
    if summaries:
        say(f"collect: {len(summaries)} of {worlds} runs already complete in {out_dir}, skipping them")
    wall0 = time.monotonic()
    sim_done = 0.0

    def report(s: RunSummary) -> None:
        nonlocal sim_done
        sim_done += s.sim_s
        wall = time.monotonic() - wall0
        done = len(summaries)
        say(f"[{done}/{worlds} worlds] run {s.index:04d} {s.world}: {s.sim_s / 60:.1f} sim min, {s.ticks} ticks, "
            f"{s.bytes / 1e6:.1f} MB, {s.collisions} collisions, {s.recoveries} recoveries | this run "
            f"{sim_done / 60:.1f} sim min in {wall / 60:.1f} wall min ({sim_done / max(wall, 1e-9):.2f}x)")

    def failed(i: int, error: str) -> RunSummary:
        # One bad world must not end an unattended collection: report it, go on, retry it next time.
        say(f"run {i:04d} FAILED: {error}")
        return RunSummary(index=i, path=str(run_path(out_dir, i)), world="", world_seed=world_seed(seed, i),
                          skipped=False, ticks=0, sim_s=0.0, wall_s=0.0, bytes=0, error=error)

    if engine == "ray":
        from spot_vapor.core.atomic import atomic_file
        from spot_vapor.core.ray_engine import run_tasks

        # closing: an interrupt cancels the runs in flight (and stops a local Ray) at once
        with closing(run_tasks(collect_run_in_memory, [(i, seed, minutes, config) for i in todo],
                               address=ray_address, max_in_flight=workers, describe=lambda k: f"run {todo[k]:04d}",
                               progress=say)) as outcomes:
            for outcome in outcomes:
                i = todo[outcome.index]
                if outcome.error is not None:
                    summaries[i] = failed(i, outcome.error)
                    continue
                summary, data = outcome.result
                with atomic_file(run_path(out_dir, i), "wb", fsync=True) as fh:
                    fh.write(data)
                summaries[i] = dataclasses.replace(summary, path=str(run_path(out_dir, i)))
                report(summaries[i])
    elif (workers or 1) <= 1:
        for i in todo:
            try:
                summaries[i] = collect_run(i, seed, minutes, config, out_dir, progress=progress)
            except Exception as exc:
                summaries[i] = failed(i, f"{type(exc).__name__}: {exc}")
                continue
            report(summaries[i])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_worker, (i, seed, minutes, config, str(out_dir))): i for i in todo}
            for future in as_completed(futures):
                i = futures[future]
                try:
                    summaries[i] = future.result()
                except Exception as exc:
                    summaries[i] = failed(i, f"{type(exc).__name__}: {exc}")
                    continue
                report(summaries[i])
    return [summaries[i] for i in range(worlds)]


def summarise(summaries: list[RunSummary]) -> dict:
    failed = [s for s in summaries if s.error]
    summaries = [s for s in summaries if not s.error]
    driven = [s for s in summaries if not s.skipped]
    sim_s = sum(s.sim_s for s in summaries)
    total_bytes = sum(s.bytes for s in summaries)
    driven_sim = sum(s.sim_s for s in driven)
    driven_wall = sum(s.wall_s for s in driven)
    return {
        "runs": len(summaries), "skipped": len(summaries) - len(driven), "driven": len(driven),
        "sim_minutes": sim_s / 60.0, "ticks": sum(s.ticks for s in summaries), "bytes": total_bytes,
        "bytes_per_sim_minute": total_bytes / (sim_s / 60.0) if sim_s > 0 else None,
        "sim_minutes_per_wall_minute": driven_sim / driven_wall if driven_wall > 0 else None,
        "collisions": sum(s.collisions for s in summaries), "recoveries": sum(s.recoveries for s in summaries),
        "failed": [{"run": s.index, "error": s.error} for s in failed],
    }
