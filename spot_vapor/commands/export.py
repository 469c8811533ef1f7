"""`spot-vapor export [--model M] --format onnx --out critic.onnx`: the critic as the tick uses it, as an ONNX graph.

Writes the graph of models/onnx_export.py (one state encoded once, K candidates scored; K free) atomically, then
checks it: onnxruntime and torch score the same probe (one observation of bench/perception.py's synthetic scan, the
dense 15 x 15 candidate window of `bench tick`) and the JSON summary on stdout gives their largest difference and
each runtime's median time per call on one thread. `run --planner vapor --model critic.onnx` drives with the file.
"""

from __future__ import annotations

import json
import time

FORMATS = ("onnx",)
PROBE_REPEATS = 50


def add_arguments(parser):
    parser.add_argument("--model", default=None, metavar="FILE",
                        help="model file with a critic (default: the shipped vapor model)")
    parser.add_argument("--format", required=True, choices=FORMATS, help="what to export to")
    parser.add_argument("--out", required=True, metavar="FILE", help="the file to write (.onnx)")
    parser.add_argument("--config", default=None, help="configuration YAML (default configs/default.yaml)")


def main(args) -> int:
    from pathlib import Path

    from spot_vapor.config import ConfigError, load_config
    from spot_vapor.control.scorers import ONNX_SUFFIX

    if not args.out.lower().endswith(ONNX_SUFFIX):
        raise ConfigError("--out", "", f"{args.out}: an ONNX critic's file name ends in {ONNX_SUFFIX} (the scorers "
                                       "pick the runtime from it)")
    if Path(args.out).is_dir():
        raise ConfigError(args.out, "", "is a folder: --out names the file to write (e.g. critic.onnx)")
    config = load_config(args.config)
    import torch                                                   # after the checks: torch takes seconds

    from spot_vapor.control.scorers.vapor import SHIPPED_MODELS, VaporScorer
    from spot_vapor.control.scorers.vapor_onnx import OnnxCritic, OnnxVaporScorer
    from spot_vapor.models.model_file import load_model_file
    from spot_vapor.models.onnx_export import export_critic

    torch.set_num_threads(1)
    model = load_model_file(args.model or SHIPPED_MODELS / "vapor.pt")
    out = export_critic(model, args.out)
    torch_scorer, onnx_scorer = VaporScorer(model), OnnxVaporScorer(OnnxCritic(out))
    obs, candidates = probe(config, args.config)
    scores = {}
    for name, scorer in (("torch", torch_scorer), ("onnx", onnx_scorer)):
        scores[name], scores[f"{name}_ms"] = timed_scores(scorer, obs, candidates)
    print(json.dumps({
        "out": str(out), "format": args.format, "model": model.path, "algo": model.algo, "ablation": model.ablation,
        "bytes": out.stat().st_size, "probe_candidates": int(len(candidates)),
        "max_abs_diff": float(abs(scores["torch"] - scores["onnx"]).max()),
        "torch_score_ms": scores["torch_ms"], "onnx_score_ms": scores["onnx_ms"],
    }, indent=2, sort_keys=True))
    return 0


def probe(config, config_path=None):
    """One tick's Observation of bench/perception.py's synthetic scan and the dense window's candidates (K, 3) (the
    window of ``config_path`` made dense as `bench tick` makes it)."""
    import numpy as np

    from spot_vapor.bench.perception import _state, synthetic_scan
    from spot_vapor.bench.tick import DENSE_WINDOW
    from spot_vapor.config import load_config
    from spot_vapor.control.window import Planner
    from spot_vapor.core.types import Scan
    from spot_vapor.perception.observation import Perception

    perception = Perception(config.perception)
    perception.reset((8.0, 3.0), (0.0, 0.0))
    state = _state(0, np.random.default_rng(0))
    obs = perception.observe(state, Scan(synthetic_scan(0), time_s=state.time_s))
    dense = load_config(config_path, DENSE_WINDOW).control
    return obs, Planner(dense).plan(None, np.zeros(3), holonomic=True)


def timed_scores(scorer, obs, candidates):
    """The scores and the median ms of PROBE_REPEATS calls."""
    import numpy as np

    times = []
    for _ in range(PROBE_REPEATS):
        t0 = time.perf_counter()
        scores = scorer.score(obs, candidates)
        times.append((time.perf_counter() - t0) * 1e3)
    return np.asarray(scores, dtype=np.float64), float(np.median(times))
