"""`spot-vapor collect --backend sim --worlds N --minutes M [--seed S] --out DIR [--workers W] [--driver D]
[--near-misses RATE] [--engine processes|ray [--ray-address ADDR]]`.

Drives the simulated Spot like a teleoperator (``--driver wander``: random; ``operator``: skilled, plans through
the world; ``--near-misses RATE``: it also heads for a trunk RATE times per second and swerves late, or touches it)
through N procedurally generated worlds (world i: seed S*1000+i),
M minutes of sim time each, one raw log per run in DIR (run-0000.vlog, ...). Progress goes to stderr; a final JSON
summary (sim minutes, bytes per minute, sim minutes per wall minute) to stdout. Rerunning skips complete runs and
redoes incomplete ones, so an interrupted collection resumes where it stopped. A run that fails is reported and
left for the next invocation; the others go on (exit status 1 if any failed).
"""

from __future__ import annotations

import json

NEAR_MISS_KEY = "learning.collect.operator.near_miss_rate_per_s"


def add_arguments(parser):
    from spot_vapor.core.ray_engine import add_engine_arguments

    parser.add_argument("--backend", choices=["sim"], default="sim",
                        help="only the simulator (real logs come from `spot-vapor record`)")
    parser.add_argument("--worlds", type=int, required=True, help="number of generated worlds (one run each)")
    parser.add_argument("--minutes", type=float, required=True, help="sim minutes of driving per world")
    parser.add_argument("--seed", type=int, default=None, help="collection seed (default: config seed)")
    parser.add_argument("--out", required=True, metavar="DIR", help="directory of the raw logs")
    parser.add_argument("--workers", type=int, default=None,
                        help="runs at a time (default 1; with --engine ray the cluster's CPUs)")
    add_engine_arguments(parser, "run")
    parser.add_argument("--driver", choices=["wander", "operator"], default=None,
                        help="who drives: the random wanderer or the skilled operator (default: config, wander)")
    parser.add_argument("--near-misses", type=float, default=None, metavar="RATE",
                        help="operator only: near misses per second (learning.collect.operator.near_miss_rate_per_s)")
    parser.add_argument("--config", metavar="YAML", default=None, help="configuration file (default configs/default.yaml)")


def main(args) -> int:
    from spot_vapor.config import ConfigError, load_config
    from spot_vapor.collection.collect import collect, summarise
    from spot_vapor.core.ray_engine import check_engine_flags
    from spot_vapor.core.validation import MAX_WORKERS, at_least, check_flags, positive, seeds, within

    check_flags(args, at_least(args, 1, "worlds") + within(args, 1, MAX_WORKERS, "workers") + positive(args, "minutes") +
                seeds(args, "seed"))
    check_engine_flags(args)
    overrides = {}
    if args.driver:
        overrides["learning.collect.driver"] = args.driver
    if args.near_misses is not None:
        overrides[NEAR_MISS_KEY] = args.near_misses
    config = load_config(args.config, overrides, {NEAR_MISS_KEY: "--near-misses"})
    if args.near_misses is not None and config.learning.collect.driver != "operator":
        raise ConfigError("--near-misses", "", "only the operator drives near misses: add --driver operator")
    seed = config.seed if args.seed is None else args.seed
    summaries = collect(args.out, args.worlds, args.minutes, seed, config, workers=args.workers, engine=args.engine,
                        ray_address=args.ray_address)
    result = summarise(summaries)
    result.update({"out": args.out, "seed": seed, "minutes_per_world": args.minutes})
    print(json.dumps(result, indent=2, sort_keys=True))
    return 1 if result["failed"] else 0
