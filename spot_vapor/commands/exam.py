"""`spot-vapor exam`: the critic's offline exam (evaluation/exam.py): each scorer's top-1 regret against an oracle
that tries the planner's candidates in the simulator, overall and per kind of situation. Prints JSON like `bench`;
``--out DIR`` also writes exam.json and exam.md there."""

from __future__ import annotations

import json
import sys
from pathlib import Path

DEFAULT_SCORERS = ("vapor", "vapor-no-proprio", "vapor-no-attention", "goal", "dwa")


def add_arguments(parser):
    parser.add_argument("--model", default=None, help="model file for the vapor scorer (default: the shipped one)")
    parser.add_argument("--scorers", default=",".join(DEFAULT_SCORERS),
                        help="comma-separated scorers to examine (default: vapor, its ablations, goal, dwa)")
    parser.add_argument("--situations", type=int, default=20, help="situations, cycling through the kinds trunk, "
                                                                   "vines, bush, grass, open (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="draws every situation and the candidates tried")
    parser.add_argument("--candidates", type=int, default=24,
                        help="candidates tried per situation besides each scorer's top-1 (default 24)")
    parser.add_argument("--continuation", default="goal",
                        help="scorer that drives each rollout after its 0.5 s decision (default goal)")
    parser.add_argument("--continuation-s", type=float, default=3.0, help="seconds it drives (default 3)")
    parser.add_argument("--workers", type=int, default=2, help="rollouts at a time (default 2)")
    parser.add_argument("--out", default=None, help="also write exam.json and exam.md into this folder")
    parser.add_argument("--config", default=None, help="configuration YAML (default configs/default.yaml)")


def main(args) -> int:
    from spot_vapor.core.atomic import write_text_atomic
    from spot_vapor.config import ConfigError, load_config
    from spot_vapor.control.scorers import SCORER_NAMES
    from spot_vapor.evaluation.exam import exam_markdown, run_exam

    names = [n.strip() for n in args.scorers.split(",") if n.strip()]
    for name in names + [args.continuation]:
        if name not in SCORER_NAMES:
            raise ConfigError("--scorers" if name in names else "--continuation", name,
                              f"unknown scorer; known: {', '.join(SCORER_NAMES)}")
    for flag, value, low in (("--situations", args.situations, 1), ("--candidates", args.candidates, 1),
                             ("--workers", args.workers, 1)):
        if value < low:
            raise ConfigError(flag, str(value), f"expected at least {low}")
    if not 0.5 <= args.continuation_s <= 30:
        raise ConfigError("--continuation-s", str(args.continuation_s), "expected 0.5 to 30 seconds")
    config = load_config(args.config)
    models = {"vapor": args.model} if args.model else {}
    exam = run_exam(names, config, situations=args.situations, seed=args.seed, continuation=args.continuation,
                    continuation_s=args.continuation_s, max_candidates=args.candidates, workers=args.workers,
                    model_paths=models)
    exam["model"] = args.model
    text = json.dumps(exam, indent=1, allow_nan=True)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "exam.json", text)
        write_text_atomic(out / "exam.md", exam_markdown(exam))
    print(json.dumps({k: v for k, v in exam.items() if k != "results"}, indent=2, allow_nan=True))
    print(exam_markdown(exam), file=sys.stderr)
    return 0
