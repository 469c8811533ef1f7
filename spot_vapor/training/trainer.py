"""The training loop: sample batches, update, log, checkpoint, resume, plot, export.

Output directory layout:
  checkpoint.pt   latest checkpoint (models/checkpoint.py), written atomically every ``checkpoint_every`` updates
                  and at the end
  metrics.jsonl   one JSON object per ``log_every`` updates (the means over that interval); append-only, and on
                  resume the lines past the checkpoint (from the lost segment) are dropped first
  curves.png      loss and Q-value curves, drawn at the end
  model.pt        the exported model file (models/model_file.py)

Determinism: ``seed`` seeds the network initialisation (torch), the batch sampler (numpy Generator) and the
algorithm's torch.Generator; all three states are checkpointed, so a resumed run gives the same weights as an
uninterrupted one.
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from spot_vapor.core.atomic import open_append, save_figure_atomic, write_text_atomic
from spot_vapor.config import read_text, to_dict
from spot_vapor.training.algorithm import Algorithm, batch_to
from spot_vapor.models.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from spot_vapor.config.learning import ABLATIONS, ALGORITHMS, LearningConfig
from spot_vapor.models.model_file import write_model_file
from spot_vapor.models.networks import ActionFrame, Variant

CHECKPOINT_NAME = "checkpoint.pt"
METRICS_NAME = "metrics.jsonl"
CURVES_NAME = "curves.png"
MODEL_NAME = "model.pt"


class PrecisionWarning(UserWarning):
    """The requested precision runs, but much slower than float32 on this machine."""


def cpu_has_bfloat16_kernels() -> bool:
    """Whether oneDNN has native bfloat16 kernels on this CPU (AVX-512 or newer); without them bfloat16 autocast
    works but its convolutions fall back to reference code."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):     # a torch without oneDNN: assume not
        return False


def make_algorithm(algo: str, ablation: str, map_size: int, learning: LearningConfig, device="cpu",
                   seed: int = 0, frame: ActionFrame | None = None) -> Algorithm:
    """Build a freshly initialised algorithm; network weights are drawn from torch's global RNG seeded here.
    ``frame``: the dataset's action scale and cell size, needed by a critic with ``network.action_path``."""
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; expected one of {list(ALGORITHMS)}")
    variant = Variant.from_ablation(ablation)
    torch.manual_seed(seed)
    if algo == "cql-sac":
        from spot_vapor.training.cql_sac import CQLSAC

        return CQLSAC(map_size, learning.network, variant, learning.cql, learning.gamma, device, seed, frame=frame)
    if algo == "iql":
        from spot_vapor.training.iql import IQL

        return IQL(map_size, learning.network, variant, learning.iql, learning.gamma, device, seed, frame=frame)
    from spot_vapor.training.bc import BC

    return BC(map_size, learning.network, variant, learning.bc, learning.gamma, device, seed)


@dataclass
class TrainResult:
    out_dir: Path
    updates: int
    resumed_from: int          # update count of the checkpoint resumed from (0 for a fresh run)
    model_path: Path | None
    last_metrics: dict
    seconds: float


class ProgressBar:
    """One self-overwriting stderr line: updates, rate, a few losses. At most ~4 redraws per second."""

    def __init__(self, total: int, stream=None, enabled: bool = True):
        self.total, self.stream, self.enabled = total, stream or sys.stderr, enabled
        self.start = time.perf_counter()
        self.last_draw = 0.0

    def update(self, done: int, first: int, metrics: dict, force: bool = False) -> None:
        now = time.perf_counter()
        if not self.enabled or (not force and now - self.last_draw < 0.25):
            return
        self.last_draw = now
        rate = (done - first) / max(now - self.start, 1e-9)
        width = 24
        filled = int(width * done / max(self.total, 1))
        shown = "  ".join(f"{k} {v:.3g}" for k, v in metrics.items()
                          if k in ("critic_loss", "policy_loss", "value_loss", "q_data", "q_random", "cql_gap"))
        eta = (self.total - done) / rate if rate > 0 else float("inf")
        self.stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{self.total}  {rate:.2f} upd/s  "
                          f"eta {eta:.0f}s  {shown}\033[K")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _rewrite_metrics_upto(path: Path, updates: int) -> None:
    """Keep only metrics lines with update <= ``updates`` (a resumed run redoes the rest); drop a torn last line."""
    if not path.exists():
        return
    kept = []
    for line in read_text(path).splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line torn by a crash
        if int(row.get("update", 0)) <= updates:
            kept.append(line)
    write_text_atomic(path, "".join(k + "\n" for k in kept))


def read_metrics(path: str | Path) -> list[dict]:
    rows = []
    for line in read_text(path).splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return rows


def train(dataset, dataset_path: str, out_dir: str | Path, algo: str, ablation: str, learning: LearningConfig,
          seed: int = 0, updates: int | None = None, resume: bool = False, device: str | None = None,
          threads: int | None = None, progress: bool = True, plot: bool = True) -> TrainResult:
    """Train ``algo`` on ``dataset`` (an OfflineDataset or anything with ``sample``, ``meta``, ``action_scale``,
    ``map_size``) until ``updates`` updates in total, checkpointing into ``out_dir``; export model.pt at the end."""
    if ablation not in ABLATIONS:
        raise ValueError(f"unknown ablation {ablation!r}; expected one of {list(ABLATIONS)}")
    cfg = learning.train
    total = int(updates if updates is not None else cfg.updates)
    device = torch.device(device or cfg.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise CheckpointError("--device", "", "CUDA requested but torch sees no GPU")
    torch.set_num_threads(int(threads or cfg.threads))
    if cfg.precision == "bfloat16" and device.type == "cpu" and not cpu_has_bfloat16_kernels():
        warnings.warn(
            "learning.train.precision bfloat16: this CPU has no native bfloat16 kernels (oneDNN reports none: "
            "AVX2 without AVX-512), so bfloat16 convolutions run on slow reference code - measured 10x slower than "
            "float32 on such a CPU (`spot-vapor bench train`: cql_bfloat16_updates_per_s). Use --precision float32 "
            "here.", PrecisionWarning, stacklevel=2)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path, metrics_path = out / CHECKPOINT_NAME, out / METRICS_NAME

    frame = ActionFrame.of(dataset.action_scale, dataset.meta["perception"])
    algorithm = make_algorithm(algo, ablation, dataset.map_size, learning, device, seed, frame=frame)
    rng = np.random.default_rng(seed)
    resumed_from = 0
    if ckpt_path.exists():
        if not resume:
            raise CheckpointError(str(ckpt_path), "", "a checkpoint already exists here: pass --resume to continue "
                                                      "it, or choose another --out")
        ckpt = load_checkpoint(ckpt_path, map_location=device)
        for key, mine in (("algo", algo), ("ablation", ablation), ("seed", seed)):
            if ckpt[key] != mine:
                raise CheckpointError(str(ckpt_path), key, f"checkpoint was made with {key} {ckpt[key]!r}, "
                                                          f"this run asks for {mine!r}")
        learning_dict = to_dict(learning)
        for section in ("gamma", "batch_size", "network", "cql", "iql", "bc"):
            if ckpt["learning"].get(section) != learning_dict[section]:
                raise CheckpointError(str(ckpt_path), f"learning.{section}",
                                      "configuration differs from the checkpoint's; resume needs the same one")
        # The batch stream depends on the augmentation and the terminal share and kind, the arithmetic on the precision
        # (checkpoints without a key were made before it existed, i.e. without it).
        made_with = ckpt["learning"].get("train", {})
        for key, absent in (("mirror_augment", False), ("terminal_fraction", 0.0), ("terminal_kind", "any"),
                            ("precision", "float32")):
            if made_with.get(key, absent) != getattr(learning.train, key):
                raise CheckpointError(str(ckpt_path), f"learning.train.{key}",
                                      "differs from the checkpoint's; resume needs the same one")
        try:
            algorithm.load_state_dict(ckpt["algorithm"])
            rng.bit_generator.state = ckpt["numpy_rng"]
        except (RuntimeError, KeyError, ValueError, TypeError) as exc:
            raise CheckpointError(str(ckpt_path), "algorithm", f"does not fit this run ({exc})") from None
        resumed_from = algorithm.updates
        _rewrite_metrics_upto(metrics_path, resumed_from)
    else:
        if resume:
            # Nothing to continue (e.g. stopped before the first checkpoint): say so rather than start silently.
            warnings.warn(f"{ckpt_path}: no checkpoint to resume from: starting a fresh run", stacklevel=2)
        if metrics_path.exists():   # rows of a run stopped before its first checkpoint: this one starts afresh
            _rewrite_metrics_upto(metrics_path, 0)

    def checkpoint():
        save_checkpoint(ckpt_path, {
            "algo": algo, "ablation": ablation, "seed": seed, "dataset": str(dataset_path),
            "learning": to_dict(learning), "updates": algorithm.updates, "algorithm": algorithm.state_dict(),
            "numpy_rng": rng.bit_generator.state,
        })

    bar = ProgressBar(total, enabled=progress)
    start = time.perf_counter()
    sums: dict[str, float] = {}
    count = 0
    last: dict = {}
    with open_append(metrics_path) as metrics_file:
        while algorithm.updates < total:
            batch = batch_to(dataset.sample(learning.batch_size, rng, learning.train.mirror_augment,
                                              learning.train.terminal_fraction, learning.train.terminal_kind),
                             device)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=cfg.precision == "bfloat16"):
                m = algorithm.update(batch)
            for k, v in m.items():
                sums[k] = sums.get(k, 0.0) + v
            count += 1
            n = algorithm.updates
            if n % cfg.log_every == 0 or n == total:
                last = {k: v / count for k, v in sums.items()}
                row = {"update": n, "wall_s": round(time.perf_counter() - start, 3), **last}
                metrics_file.write(json.dumps(row) + "\n")
                metrics_file.flush()
                sums, count = {}, 0
            if n % cfg.checkpoint_every == 0 or n == total:
                checkpoint()
            bar.update(n, resumed_from, m, force=n == total)
    bar.close()
    if algorithm.updates == resumed_from and not ckpt_path.exists():
        checkpoint()

    if plot:
        plot_curves(metrics_path, out / CURVES_NAME, title=f"{algo} ({ablation})")
    model_path = out / MODEL_NAME
    write_model_file(model_path, algorithm.export(), algo=algo, ablation=ablation, map_size=dataset.map_size,
                     network=to_dict(learning.network), action_scale=dataset.action_scale, dataset_meta=dataset.meta,
                     dataset_path=str(dataset_path), learning=to_dict(learning), seed=seed,
                     updates=algorithm.updates)
    return TrainResult(out, algorithm.updates, resumed_from, model_path, last, time.perf_counter() - start)


def plot_curves(metrics_path: Path, png_path: Path, title: str = "") -> None:
    """Losses (left) and Q on dataset / random / policy actions (right) against updates; written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(metrics_path) if metrics_path.exists() else []
    fig, (ax_loss, ax_q) = plt.subplots(1, 2, figsize=(11, 4))
    x = [r["update"] for r in rows]
    style = {"marker": "o", "markersize": 3} if len(rows) < 30 else {}   # a short run still shows its points
    for key in ("critic_loss", "td_loss", "policy_loss", "value_loss"):
        if rows and key in rows[0]:
            ax_loss.plot(x, [r.get(key, np.nan) for r in rows], label=key, **style)
    ax_loss.set_xlabel("update")
    ax_loss.set_ylabel("loss")
    ax_loss.set_yscale("symlog")
    for key in ("q_data", "q_random", "q_policy", "q_target", "v"):
        if rows and key in rows[0]:
            ax_q.plot(x, [r.get(key, np.nan) for r in rows], label=key, **style)
    ax_q.set_xlabel("update")
    ax_q.set_ylabel("Q")
    for ax in (ax_loss, ax_q):
        if ax.lines:
            ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure_atomic(fig, png_path, dpi=100)
    plt.close(fig)
