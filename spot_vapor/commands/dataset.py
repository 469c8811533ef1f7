"""`spot-vapor dataset --logs DIR --out FILE [--format npz|minari] [--episodes-per-run K] [--seed S]`.

Builds a goal-conditioned offline-RL dataset (spot-vapor-dataset/2, one .npz) from the raw logs (*.vlog) in DIR:
K episodes per run, each a random start and a goal 8-20 m (straight line) further along the same trajectory, with
the paper's rewards (eqs. 7-10). Progress and skipped logs go to stderr, a JSON summary to stdout.

``--format minari --out NAME`` writes the same episodes as the Minari dataset NAME ([namespace/]name-v<version>)
under $MINARI_DATASETS_PATH (default ~/.minari/datasets) instead: SpotVapor-v0 steps (gym/minari_dataset.py),
loaded by ``minari.load_dataset(NAME)`` and trained on with ``spot-vapor train --dataset minari:NAME``.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

EPISODES_KEY = "learning.dataset.episodes_per_run"
FORMATS = ("npz", "minari")


def add_arguments(parser):
    parser.add_argument("--logs", required=True, metavar="DIR", help="directory of raw logs (*.vlog)")
    parser.add_argument("--out", required=True, metavar="FILE|NAME",
                        help="dataset file to write (.npz, atomically); with --format minari the Minari dataset id")
    parser.add_argument("--format", choices=FORMATS, default="npz",
                        help="npz (default) or minari: SpotVapor-v0 steps under $MINARI_DATASETS_PATH "
                             "(needs the [gym] extra)")
    parser.add_argument("--episodes-per-run", type=int, default=None, metavar="K",
                        help="goal-conditioned episodes drawn per run (default: learning.dataset.episodes_per_run)")
    parser.add_argument("--seed", type=int, default=None, help="relabelling seed (default: config seed)")
    parser.add_argument("--strict", action="store_true",
                        help="a bad or truncated log is an error instead of being skipped")
    parser.add_argument("--config", metavar="YAML", default=None, help="configuration file (default configs/default.yaml)")


def main(args) -> int:
    from spot_vapor.config import ConfigError, load_config
    from spot_vapor.core.validation import check_flags, seeds

    check_flags(args, seeds(args, "seed"))
    if args.format == "npz" and Path(args.out).is_dir():
        raise ConfigError(args.out, "", "is a folder: --out names the dataset file to write (e.g. data/sim.npz)")
    overrides = {}
    if args.episodes_per_run is not None:
        overrides[EPISODES_KEY] = args.episodes_per_run
    if args.strict:
        overrides["learning.dataset.on_bad_log"] = "error"
    config = load_config(args.config, overrides, {EPISODES_KEY: "--episodes-per-run"})
    seed = config.seed if args.seed is None else args.seed
    from spot_vapor.gym import minari_dataset  # torch: after the checks
    from spot_vapor.datasets.build import DatasetBuildWarning, assemble_dataset, find_logs
    from spot_vapor.datasets.dataset import save_dataset

    if args.format == "minari":
        minari_dataset.require_minari("--format")
        minari_dataset.check_new_dataset_id(args.out, "--out")

    logs = find_logs(args.logs)
    say = lambda m: print(m, file=sys.stderr, flush=True)          # noqa: E731

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"warning: {message}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("always", DatasetBuildWarning)
        warnings.showwarning = show
        dataset = assemble_dataset(logs, config, seed, progress=say, target=args.out)
    summary = dict(dataset.meta["counts"])
    if args.format == "minari":
        folder, episodes = minari_dataset.write_minari(dataset, args.out, env_config=args.config, progress=say)
        summary.update({"minari_path": str(folder), "minari_episodes": episodes})
    else:
        save_dataset(args.out, dataset.arrays, dataset.meta)
    summary.update({"out": args.out, "format": args.format, "seed": seed})
    print(json.dumps(summary, indent=2, sort_keys=True))
    return 0

