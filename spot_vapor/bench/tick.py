"""`spot-vapor bench tick`: one control tick's compute, median over repeats, one core.

A tick = Perception.observe (cost maps of a 28,800-point VLP-16-sized scan + goal map + stability) + context switch
(eq. 11) + candidate window + scorer over all candidates + argmax + safety filter — everything ``run_trial`` does
between reading the backend and sending the command. The scan is bench/perception.py's synthetic sweep (ground,
vegetation walls 1-8 m away, misses), so the DWA scorer has obstacles to measure clearance against.

Keys: ``tick_<scorer>_ms`` (median) and ``tick_<scorer>_p90_ms`` per entry of SCORERS, plus the breakdown
``<scorer>_perception_ms`` / ``_plan_ms`` / ``_score_ms`` and ``<scorer>_candidates``. To benchmark another
scorer, add an entry to SCORERS (name -> factory(config) -> Scorer); e.g. the critic adds "vapor", and
"vapor_onnx" is the same critic exported to ONNX and run by onnxruntime (``tick_vapor_onnx_ms``; None with
``vapor_onnx_skipped`` giving the reason where the [onnx] extra is not installed).

The learned scorers are measured over a dense window (DENSE_WINDOW: 15 samples per axis, 225 candidates in either
mode: a window of 200+) and the critic also over the default window (``tick_vapor_default_ms``, 81 or 99
candidates), so the figures say what the critic costs per candidate as well as per default tick.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from spot_vapor.bench.perception import _state, synthetic_scan
from spot_vapor.config import ConfigError, load_config
from spot_vapor.control.context import ContextSwitch
from spot_vapor.control.safety import Safety
from spot_vapor.control.scorers import make_scorer
from spot_vapor.control.scorers.base import best_index
from spot_vapor.control.window import Planner
from spot_vapor.core.types import Scan
from spot_vapor.perception.observation import Perception

def _vapor_bench_scorer(config, reencode: bool):
    """The critic: the shipped model if present, else untrained paper-sized networks (same speed). ``reencode``
    runs the encoder once per candidate, as the official code did, for tick_vapor_reencode_ms."""
    from spot_vapor.bench.models import bench_scorer

    return bench_scorer(config, reencode=reencode)


def _vapor_onnx_bench_scorer(config):
    """The same critic exported to ONNX (models/onnx_export.py) and run by onnxruntime on one thread; None, with
    the reason in the result, when onnx or onnxruntime is not installed."""
    import tempfile

    from spot_vapor.control.scorers.vapor_onnx import OnnxCritic, OnnxVaporScorer
    from spot_vapor.models.onnx_export import export_critic

    with tempfile.TemporaryDirectory(prefix="spot-vapor-bench-") as folder:
        path = export_critic(_vapor_bench_scorer(config, reencode=False).model, Path(folder) / "critic.onnx")
        return OnnxVaporScorer(OnnxCritic(path))        # onnxruntime holds the graph: the file may go


SCORERS = {
    "dwa": lambda config: make_scorer("dwa", config),
    "vapor": lambda config: _vapor_bench_scorer(config, reencode=False),
    "vapor_onnx": _vapor_onnx_bench_scorer,
    "vapor_default": lambda config: _vapor_bench_scorer(config, reencode=False),
    "vapor_reencode": lambda config: _vapor_bench_scorer(config, reencode=True),
}
# Scorers measured with the dense window below (the others with the configured one).
DENSE = ("vapor", "vapor_onnx", "vapor_reencode")
DENSE_WINDOW = {"control.window.samples_vx": 15, "control.window.samples_vy": 15, "control.window.samples_wz": 15}


def measure_tick(scorer, config, repeats: int, seed: int = 0) -> dict:
    """Median/p90 ms of whole ticks and of their parts, driving a fresh Perception with a fixed scan."""
    torch = sys.modules.get("torch")  # a learned scorer imported it: measure on one thread like the robot's CPU
    if torch is not None:
        torch.set_num_threads(1)
    rng = np.random.default_rng(seed)
    scan = Scan(synthetic_scan(seed), time_s=0.0)
    perception = Perception(config.perception)
    perception.reset((8.0, 3.0), (0.0, 0.0))
    planner, safety = Planner(config.control, config.perception.cell_size_m), Safety(config.control)
    context = ContextSwitch(config.control.context, config.perception.cell_size_m)
    command = np.array([0.4, 0.0, 0.1])
    parts = {"perception": [], "plan": [], "score": [], "tick": []}
    for k in range(repeats + 5):  # 5 warm-up ticks
        state = _state(k, rng)
        scan.time_s = state.time_s
        t0 = time.perf_counter()
        obs = perception.observe(state, scan)
        t1 = time.perf_counter()
        problem = safety.input_problem(state, scan, state.time_s)
        holonomic = context.update(obs).holonomic
        candidates = planner.plan(obs, command, holonomic)
        t2 = time.perf_counter()
        scores = scorer.score(obs, candidates)
        index = best_index(scores)
        t3 = time.perf_counter()
        sent, _ = safety.filter(candidates[index] if index is not None else np.zeros(3), problem)
        t4 = time.perf_counter()
        if k >= 5:
            for name, value in (("perception", t1 - t0), ("plan", t2 - t1), ("score", t3 - t2), ("tick", t4 - t0)):
                parts[name].append(value * 1e3)
    out = {name: float(np.median(values)) for name, values in parts.items()}
    out["tick_p90"] = float(np.percentile(parts["tick"], 90))
    out["candidates"] = int(len(candidates))
    return out


def run(quick: bool = False) -> dict:
    repeats = 30 if quick else 300
    config = load_config()
    dense = load_config(overrides=DENSE_WINDOW)
    result: dict = {"repeats": repeats, "scan_points": int(synthetic_scan(0).shape[0])}
    for name, factory in SCORERS.items():
        cfg = dense if name in DENSE else config
        try:
            scorer = factory(cfg)
        except ConfigError as exc:          # an optional runtime not installed (the [onnx] extra)
            result[f"tick_{name}_ms"] = None
            result[f"{name}_skipped"] = str(exc)
            continue
        m = measure_tick(scorer, cfg, repeats if name != "vapor_reencode" else max(repeats // 10, 10))
        result[f"tick_{name}_ms"] = m["tick"]
        result[f"tick_{name}_p90_ms"] = m["tick_p90"]
        result[f"{name}_perception_ms"] = m["perception"]
        result[f"{name}_plan_ms"] = m["plan"]
        result[f"{name}_score_ms"] = m["score"]
        result[f"{name}_candidates"] = m["candidates"]
    return result
