"""`spot-vapor eval`: every method on every world for N trials; the paper's Tables I and II and Fig. 3."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

# The paper's four scenarios, then the kinds of vegetation the critic must judge: a vine-filled gate, a wall-to-wall
# band of tall grass, a hedge beside a rock wall of its height, a forest with undergrowth.
DEFAULT_WORLDS = ("scenario1", "scenario2", "scenario3", "scenario4", "vine-gate", "grass-band", "hedge-wall",
                  "forest-undergrowth")
MAX_TRIALS = 10_000       # per method and world: every trial's spec is made up front


def add_arguments(parser):
    from spot_vapor.commands.run import add_setting_argument
    from spot_vapor.evaluation.trials import PAPER_METHODS
    from spot_vapor.core.ray_engine import add_engine_arguments

    parser.add_argument("--methods", default=",".join(PAPER_METHODS),
                        help="comma-separated scorer names (default: every Table I method)")
    parser.add_argument("--worlds", nargs="+", default=list(DEFAULT_WORLDS),
                        help="world files or bundled names (default: the four scenarios and the four vegetation "
                             "worlds vine-gate, grass-band, hedge-wall, forest-undergrowth)")
    parser.add_argument("--trials", type=int, default=10, help="trials per method per world (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="drives every trial's start jitter and vegetation seed")
    parser.add_argument("--workers", type=int, default=None,
                        help="trials at a time (default: the cores there are; with --engine ray the cluster's CPUs)")
    add_engine_arguments(parser, "trial")
    parser.add_argument("--out", default="runs/eval", help="output folder (default runs/eval)")
    parser.add_argument("--resume", action="store_true",
                        help="finish an interrupted evaluation in --out, or add --methods to it (same worlds, "
                             "trials and seed: paired trials)")
    parser.add_argument("--model", action="append", default=[], metavar="METHOD=PATH",
                        help="model file for a learned method (default: the shipped model); repeatable")
    parser.add_argument("--config", default=None, help="configuration YAML (default configs/default.yaml)")
    add_setting_argument(parser)


def main(args) -> int:
    from spot_vapor.config import ConfigError, load_config, to_dict
    from spot_vapor.control.scorers import SCORER_NAMES
    from spot_vapor.evaluation import report
    from spot_vapor.evaluation.runner import ResultsFile, check_scorers, run_trials
    from spot_vapor.evaluation.trials import make_specs
    from spot_vapor.core.ray_engine import check_engine_flags
    from spot_vapor.sim.world import resolve_world
    from spot_vapor.core.validation import MAX_WORKERS, check_flags, seeds, within

    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        if m not in SCORER_NAMES:
            raise ConfigError("--methods", m, f"unknown method; known: {', '.join(SCORER_NAMES)}")
    check_flags(args, within(args, 1, MAX_TRIALS, "trials") + within(args, 1, MAX_WORKERS, "workers") +
                seeds(args, "seed"))
    check_engine_flags(args)
    model_paths = {}
    for item in args.model:
        method, sep, path = item.partition("=")
        if not sep or method not in methods:
            raise ConfigError("--model", item, "expected METHOD=PATH with METHOD one of --methods")
        model_paths[method] = path
    config = load_config(args.config)
    world_paths = [resolve_world(w) for w in args.worlds]
    specs = make_specs(methods, world_paths, args.trials, args.seed, model_paths, setting=args.setting)
    check_scorers(specs, config)

    out = Path(args.out)
    results_path = out / "trials.jsonl"
    if results_path.exists() and not args.resume:
        raise ConfigError(str(results_path), "", "an evaluation is already here: pass --resume to finish it, "
                                                 "or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    header = {"command": " ".join(sys.argv), "methods": methods, "worlds": [str(p) for p in world_paths],
              "trials": args.trials, "seed": args.seed, "setting": args.setting, "config": to_dict(config)}
    done = ResultsFile.read(results_path)
    previous = ResultsFile.read_header(results_path)
    if previous is not None:      # a header, with or without finished trials
        # Methods may be added (or left out) on a resume: a trial's start jitter and vegetation seed depend on the
        # world, the trial number and --seed only, so new methods face the very same trials.
        for key in ("worlds", "trials", "seed", "setting"):
            # an evaluation written before settings existed ran the route for the planner methods: "system"
            if previous.get(key, "system" if key == "setting" else None) != header[key]:
                raise ConfigError(str(results_path), key, f"--resume with a different {key} "
                                  f"({previous.get(key)!r} there, {header[key]!r} now)")
        known = {r["method"] for r in done} | set(previous.get("methods", []))
        added = [m for m in methods if m not in known]
        if added:
            print(f"eval: adding {', '.join(added)} to the evaluation in {out}", file=sys.stderr)
    finished = {(r["method"], r["world"], r["trial"]) for r in done}
    todo = [s for s in specs if s.key not in finished]
    where = (f"Ray ({args.ray_address or os.environ.get('RAY_ADDRESS') or 'local'})" if args.engine == "ray" else
             f"{args.workers or os.cpu_count() or 1} worker processes")
    print(f"eval: {len(specs)} trials ({len(methods)} methods x {len(world_paths)} worlds x {args.trials}), "
          f"{len(specs) - len(todo)} already done, on {where} -> {out}", file=sys.stderr)
    results = ResultsFile(results_path, header)
    started = time.monotonic()
    interrupted = False
    previous_handlers = _interrupt_on_signals()
    try:
        run_trials(todo, config, results, args.workers, engine=args.engine, ray_address=args.ray_address)
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: finished trials are kept; rerun with --resume to complete", file=sys.stderr)
    finally:
        for signum, handler in previous_handlers.items():
            signal.signal(signum, handler)
    elapsed = time.monotonic() - started

    records = ResultsFile.read(results_path)
    report.write_atomic(out / "trials.json", json.dumps(records, indent=1, allow_nan=True))
    summary = report.summarize(records)
    tables = report.table_markdown(summary, setting=args.setting)
    contribution = report.contribution_markdown(records)
    if contribution:
        tables += "\n" + contribution
    report.write_atomic(out / "table.md", tables)
    report.write_atomic(out / "table.csv", report.table_csv(summary))
    report.write_atomic(out / "inference.md", report.inference_markdown(records))
    names = {r["world"] for r in records}
    report.trajectory_figures(records, {n: p for n, p in _world_names(world_paths).items() if n in names}, out)
    print(tables)
    print(f"{len(records)}/{len(specs)} trials in {out} ({elapsed:.0f} s this run)", file=sys.stderr)
    return 130 if interrupted else 0


def _interrupt_on_signals() -> dict:
    """SIGINT and SIGTERM both end the evaluation the Ctrl-C way (finished trials kept, tables written). SIGINT is
    set explicitly: a job started in the background by a non-interactive shell inherits it ignored, and then
    neither Ctrl-C nor `kill -INT` would reach Python. Returns the previous handlers."""
    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        previous[signum] = signal.signal(signum, interrupt)
    return previous


def _world_names(world_paths) -> dict:
    from spot_vapor.sim.world import load_world

    return {load_world(p).name: p for p in world_paths}
