"""`spot-vapor bench train`: CQL-SAC updates per second at batch 256 on 2 CPU threads, paper-sized networks.

Keys: ``cql_updates_per_s`` (the state encoded once per network per batch and broadcast over the 1 + 3 N actions
per state), ``cql_updates_per_s_reencode`` (the same update re-running the encoder for every (state, action) pair,
as the official code did) and their ratio, from the same run; ``cql_updates_per_s_plain_trunk`` (the conv trunk as
plain torch layers at full resolution: no phase split, no fused CBAM; networks.MapEncoder) and
``cql_trunk_speedup``; ``cql_update_gflop`` (the update's convolutions and matrix products, forward and
backward, counted by torch's FlopCounterMode), ``sgemm_gflops`` (this machine's float32 matrix-product peak on the
same threads) and ``cql_updates_per_s_at_sgemm_peak``, their ratio: the rate if every counted FLOP ran at that peak
and nothing else took time, an upper bound on ``cql_updates_per_s``;
``cql_bfloat16_updates_per_s`` (the update under bfloat16 autocast, `train --precision bfloat16`) and
``cpu_bfloat16_kernels`` (whether oneDNN has native bfloat16 kernels here; without them, on AVX2-only CPUs, the
bfloat16 update is about 10x slower than float32 and `train` warns); per-ablation
rates; ``iql_updates_per_s`` and ``bc_updates_per_s``; and ``score_vapor_256_ms`` /
``score_vapor_256_reencode_ms``: the vapor scorer alone over 256 candidates on one thread (the whole-tick
figures are ``tick_vapor_ms`` in `spot-vapor bench tick`). The batch is synthetic (random maps): speed does not
depend on the data.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from spot_vapor.config import load_config
from spot_vapor.datasets.build import default_action_scale
from spot_vapor.datasets.dataset import Batch
from spot_vapor.bench.models import ReencodingCQLSAC
from spot_vapor.models.networks import ActionFrame, MapEncoder, Variant
from spot_vapor.training.trainer import cpu_has_bfloat16_kernels, make_algorithm

BATCH_SIZE = 256
THREADS = 2


def synthetic_batch(batch_size: int, map_size: int, seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    maps = torch.rand((batch_size, 3, map_size, map_size), generator=g) * 100
    next_maps = torch.rand((batch_size, 3, map_size, map_size), generator=g) * 100
    return Batch(maps=maps, prop=torch.rand((batch_size, 2), generator=g),
                 action=torch.rand((batch_size, 3), generator=g) * 2 - 1, reward=torch.randn(batch_size, generator=g),
                 next_maps=next_maps, next_prop=torch.rand((batch_size, 2), generator=g), done=torch.zeros(batch_size))


def updates_per_s(algo, batch, repeats: int, warmup: int = 2, bfloat16: bool = False) -> float:
    """Median updates per second; ``bfloat16``: under autocast, as `train` runs with precision bfloat16."""
    def update():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bfloat16):
            algo.update(batch)

    for _ in range(warmup):
        update()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        update()
        times.append(time.perf_counter() - t)
    return 1.0 / float(np.median(times))


def update_gflop(algo, batch) -> float:
    """Floating-point work of one update (GFLOP): the convolutions and matrix products, forward and backward, as
    torch's FlopCounterMode counts them (elementwise work - CBAM, LayerNorm, ReLU, Adam - is not counted). Needs
    an algorithm whose trunk is plain torch layers (the fused CBAM's nested autograd is not countable)."""
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter:
        algo.update(batch)
    return counter.get_total_flops() / 1e9


def sgemm_gflops(threads: int, size: int = 1024, repeats: int = 10) -> float:
    """This machine's float32 matrix-product throughput on ``threads`` threads (GFLOP/s, median of size^3
    products): the ceiling any update's convolutions and matrix products can run at."""
    torch.set_num_threads(threads)
    g = torch.Generator().manual_seed(0)
    a, b = torch.rand((size, size), generator=g), torch.rand((size, size), generator=g)
    for _ in range(3):
        a @ b
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t)
    return 2 * size ** 3 / float(np.median(times)) / 1e9


def score_speed(config, repeats: int, candidates: int = 256) -> dict:
    """Median ms of VaporScorer.score (encode once) and score_reencoded over ``candidates`` candidates, 1 thread."""
    from types import SimpleNamespace

    from spot_vapor.bench.models import bench_scorer

    torch.set_num_threads(1)
    scorer = bench_scorer(config)
    rng = np.random.default_rng(0)
    n = config.perception.map_size
    obs = SimpleNamespace(maps=rng.uniform(0, 100, (3, n, n)).astype(np.float32),
                          stability=np.array([0.5, 0.2], np.float32))
    cands = (rng.uniform(-1, 1, (candidates, 3)) * scorer.action_scale).astype(np.float32)
    out = {}
    for key, fn, reps in (("score_vapor_256_ms", scorer.score, repeats),
                          ("score_vapor_256_reencode_ms", scorer.score_reencoded, max(repeats // 10, 3))):
        fn(obs, cands)
        times = []
        for _ in range(reps):
            t = time.perf_counter()
            fn(obs, cands)
            times.append((time.perf_counter() - t) * 1e3)
        out[key] = float(np.median(times))
    return out


def run(quick: bool = False) -> dict:
    torch.set_num_threads(THREADS)
    config = load_config()
    learning = config.learning
    n = config.perception.map_size
    batch = synthetic_batch(BATCH_SIZE, n)
    repeats = 3 if quick else 10
    result: dict = {"batch_size": BATCH_SIZE, "threads": THREADS, "map_size": n, "repeats": repeats,
                    "cql_n_actions": learning.cql.cql_n_actions}
    # The frame a dataset of this configuration would give (a critic with network.action_path needs it).
    frame = ActionFrame.of(default_action_scale(config), {"cell_size_m": config.perception.cell_size_m})
    cql = make_algorithm("cql-sac", "none", n, learning, frame=frame)
    result["parameters_cql_sac"] = cql.parameter_count()
    result["cql_updates_per_s"] = updates_per_s(cql, batch, repeats)
    # The same update with the plain trunk (full resolution, torch CBAM), for the ratio in the same run.
    plain = make_algorithm("cql-sac", "none", n, learning, frame=frame)
    for module in plain.modules.values():
        for encoder in module.modules():
            if isinstance(encoder, MapEncoder):
                encoder.phase_split = False
    result["cql_updates_per_s_plain_trunk"] = updates_per_s(plain, batch, repeats)
    result["cql_trunk_speedup"] = result["cql_updates_per_s"] / result["cql_updates_per_s_plain_trunk"]
    # The ceiling: the update's counted work at this machine's matrix-product peak, with nothing else to do.
    result["cql_update_gflop"] = update_gflop(plain, batch)
    result["sgemm_gflops"] = sgemm_gflops(THREADS)
    result["cql_updates_per_s_at_sgemm_peak"] = result["sgemm_gflops"] / result["cql_update_gflop"]
    torch.manual_seed(0)        # make_algorithm's seeding, for the same initial weights
    reencode = ReencodingCQLSAC(n, learning.network, Variant.from_ablation("none"), learning.cql, learning.gamma,
                                frame=frame)
    result["cql_updates_per_s_reencode"] = updates_per_s(reencode, batch, 1 if quick else 2, warmup=0 if quick else 1)
    result["cql_reencode_slowdown"] = result["cql_updates_per_s"] / result["cql_updates_per_s_reencode"]
    bf16 = make_algorithm("cql-sac", "none", n, learning, frame=frame)
    result["cql_bfloat16_updates_per_s"] = updates_per_s(bf16, batch, repeats, bfloat16=True)
    result["cpu_bfloat16_kernels"] = cpu_has_bfloat16_kernels()     # without them bfloat16 is the slower one
    result.update(score_speed(config, 20 if quick else 200))
    torch.set_num_threads(THREADS)
    if not quick:
        for ablation in ("no-attention", "no-proprio"):
            algo = make_algorithm("cql-sac", ablation, n, learning, frame=frame)
            result[f"cql_{ablation.replace('-', '_')}_updates_per_s"] = updates_per_s(algo, batch, repeats)
        for name in ("iql", "bc"):
            algo = make_algorithm(name, "none", n, learning, frame=frame)
            result[f"{name}_updates_per_s"] = updates_per_s(algo, batch, repeats)
    return result
