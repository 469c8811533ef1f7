"""`spot-vapor train --dataset FILE|minari:NAME --algo cql-sac|iql|bc --out DIR`: offline RL on a goal-conditioned
dataset (a `spot-vapor dataset` .npz, or a Minari dataset it wrote).

Checkpoints every ``learning.train.checkpoint_every`` updates into DIR; ``--resume`` continues a run exactly (run it
again with a larger ``--updates`` to train on after a stop); writes metrics.jsonl, curves.png and the model file
model.pt that the ``vapor`` / policy scorers load.
"""

from __future__ import annotations

from spot_vapor.config.learning import ABLATIONS, ALGORITHMS, PRECISIONS


def add_arguments(parser):
    parser.add_argument("--dataset", required=True,
                        help="dataset file made by `spot-vapor dataset`, or minari:NAME for a Minari dataset it "
                             "wrote (under $MINARI_DATASETS_PATH)")
    parser.add_argument("--algo", required=True, choices=ALGORITHMS)
    parser.add_argument("--ablation", default="none", choices=ABLATIONS,
                        help="paper ablations: drop the attention blocks or the proprioception branch")
    parser.add_argument("--out", required=True, help="output directory (checkpoint, metrics, plot, model)")
    parser.add_argument("--updates", type=int, default=None, help="total gradient updates (default: config)")
    parser.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    parser.add_argument("--seed", type=int, default=None, help="seed (default: config seed)")
    parser.add_argument("--device", default=None, help="cpu, cuda or cuda:N (default: config)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: config, 2)")
    parser.add_argument("--precision", default=None, choices=PRECISIONS,
                        help="bfloat16: mixed-precision updates, 1.25x faster on a CPU with AVX-512 (oneDNN bfloat16 "
                             "kernels), 10x slower on one without: warned (default: config, float32)")
    parser.add_argument("--config", default=None, help="configuration YAML (default: configs/default.yaml)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def main(args) -> int:
    import dataclasses
    import sys

    from spot_vapor.config import load_config
    from spot_vapor.core.validation import at_least, check_flags, seeds

    check_flags(args, at_least(args, 1, "updates", "threads") + seeds(args, "seed"))
    from spot_vapor.gym import minari_dataset  # torch: after the checks
    from spot_vapor.datasets.dataset import OfflineDataset
    from spot_vapor.training.trainer import train

    config = load_config(args.config)
    if args.precision is not None:
        config.learning.train = dataclasses.replace(config.learning.train, precision=args.precision)
    if args.dataset.startswith(minari_dataset.MINARI_PREFIX):
        minari_dataset.require_minari("--dataset")
        dataset = minari_dataset.load_minari(args.dataset[len(minari_dataset.MINARI_PREFIX):])
    else:
        dataset = OfflineDataset.load(args.dataset)
    seed = config.seed if args.seed is None else args.seed
    print(f"training {args.algo} ({args.ablation}) on {args.dataset}: {len(dataset)} transitions, seed {seed}",
          file=sys.stderr)
    result = train(dataset, args.dataset, args.out, args.algo, args.ablation, config.learning, seed=seed,
                   updates=args.updates, resume=args.resume, device=args.device, threads=args.threads,
                   progress=not args.no_progress)
    how = f"resumed at {result.resumed_from}, " if result.resumed_from else ""
    print(f"{result.updates} updates ({how}{result.seconds:.1f} s in this run); model: {result.model_path}",
          file=sys.stderr)
    return 0
