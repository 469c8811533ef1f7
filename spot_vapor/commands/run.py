"""`spot-vapor run`: one navigation trial on a backend (sim or real) with one planner/scorer.

Prints a readable outcome, or one JSON object with ``--json`` (keys: outcome, time_s, path_length_m,
normalized_path_length, mean_current_a, mode_switches, message, scorer, ticks, safety_stops, scorer_ms, tick_ms,
goal_xy, start_xy, final_goal_distance_m, log_path, plot_path, backend, world, seed, setting).

Exit code: 0 when the goal was reached; 1 for any other outcome (collision, entrapped, timeout, out_of_bounds,
error); 130 when stopped by Ctrl-C / SIGTERM; 2 for a bad config, world or model file.
"""

from __future__ import annotations

import json
import math
import sys

from spot_vapor.driver.factory import add_backend_arguments


def add_arguments(parser):
    from spot_vapor.control.scorers import SCORER_NAMES

    add_backend_arguments(parser)
    parser.add_argument("--planner", default="dwa", metavar="NAME",
                        help=f"scorer over the planner's candidates, or an end-to-end policy: {', '.join(SCORER_NAMES)}"
                             " (default dwa)")
    parser.add_argument("--model", default=None, help="checkpoint for learned planners (vapor, cql-sac, iql, bc)")
    parser.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"), default=None,
                        help="goal relative to the start pose, metres, x forward, y left (default: the world's goal)")
    parser.add_argument("--log", metavar="DIR", default=None, help="write per-tick JSON lines and a trajectory PNG here")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.add_argument("--config", default=None, help="configuration YAML (default configs/default.yaml)")
    parser.add_argument("--time-limit", type=float, default=None, metavar="S",
                        help="override the world's (or, without a world, control.time_limit_s) time limit")
    add_setting_argument(parser)
    parser.add_argument("--geofence", metavar="FILE", default=None,
                        help="the site's boundary, a polygon relative to the start pose (docs/control.md); solid to "
                             "the planner. Default: a world's bounds, none on a robot without a world")


def add_setting_argument(parser) -> None:
    """--setting, shared with `spot-vapor eval`."""
    parser.add_argument("--setting", choices=("system", "local"), default="system",
                        help="system: every method follows the route planner's sub-goals (default); local: no "
                             "route layer, every method heads for the goal itself, as in the paper")


def main(args) -> int:
    from spot_vapor.config import load_config
    from spot_vapor.control.loop import compose, inverse, run_trial
    from spot_vapor.control.scorers import UnknownScorerError, make_scorer
    from spot_vapor.driver.factory import check_backend_arguments, load_world_from_args, make_backend
    from spot_vapor.perception.geofence import load_geofence
    from spot_vapor.core.validation import check_flags, positive

    check_backend_arguments(args)
    check_flags(args, positive(args, "time_limit"))
    config = load_config(args.config)
    geofence = load_geofence(args.geofence) if args.geofence else None
    seed = args.seed if args.seed is not None else config.seed
    try:
        scorer = make_scorer(args.planner, config, args.model)
    except UnknownScorerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    # The real robot has no world unless one is named (then it only sets the map, bounds and limits).
    world = load_world_from_args(args, default="demo" if args.backend == "sim" else None)
    if args.goal is not None:
        goal = tuple(args.goal)
        _check_goal(goal, world)
    elif world is not None:
        # The world's goal, relative to the world's start pose: the same meaning on both backends.
        s = world.start
        goal = compose(inverse((s.x, s.y, s.yaw)), (world.goal.x, world.goal.y, 0.0))[:2]
    else:
        print("error: --backend real needs --goal X Y (relative to the start pose) or a --world", file=sys.stderr)
        return 2

    backend = make_backend(args, config, world=world if args.backend == "sim" else None)
    with backend:
        result = run_trial(backend, goal, scorer, config, goal_frame="relative", world=world, log_dir=args.log,
                           seed=seed, time_limit_s=args.time_limit, setting=args.setting, geofence=geofence)

    summary = result.summary()
    summary.update(backend=args.backend, world=world.name if world is not None else None, seed=seed,
                   setting=args.setting)
    if args.json:
        print(json.dumps(summary, sort_keys=True))
    else:
        print(format_result(summary))
    if result.outcome == "reached":
        return 0
    return 130 if result.outcome == "stopped" else 1


def _check_goal(goal, world) -> None:
    """--goal (relative to the start pose) must lie inside the world's bounds, where there is a world."""
    from spot_vapor.config import ConfigError
    from spot_vapor.control.loop import compose

    if not math.isfinite(math.hypot(*goal)):
        raise ConfigError("--goal", "", f"too far: {goal[0]:g} {goal[1]:g}")
    if world is not None:
        s, b = world.start, world.bounds
        x, y, _ = compose((s.x, s.y, s.yaw), (goal[0], goal[1], 0.0))
        if not b.contains(x, y):
            raise ConfigError("--goal", "", f"{goal[0]:g} {goal[1]:g} from the start is ({x:g}, {y:g}) in world "
                                            f"{world.name}, outside its bounds x [{b.xmin:g}, {b.xmax:g}], "
                                            f"y [{b.ymin:g}, {b.ymax:g}]")


def format_result(s: dict) -> str:
    def num(v, fmt):
        return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

    where = f" on {s['world']}" if s.get("world") else ""
    lines = [
        f"{s['outcome'].upper()}{where} with {s['scorer']}: {s['message']}",
        f"  time {num(s['time_s'], '.1f')} s, path {num(s['path_length_m'], '.2f')} m "
        f"({num(s['normalized_path_length'], '.2f')} x straight line), mean current {num(s['mean_current_a'], '.1f')} A, "
        f"{s['mode_switches']} mode switches, {s['ticks']} ticks",
        f"  scorer {num((s['scorer_ms'] or {}).get('median'), '.2f')} ms median per tick, whole tick "
        f"{num((s['tick_ms'] or {}).get('median'), '.2f')} ms",
    ]
    if s.get("safety_stops"):
        lines.append("  safety stops: " + ", ".join(f"{k} x{v}" for k, v in sorted(s["safety_stops"].items())))
    if s.get("log_path"):
        lines.append(f"  log: {s['log_path']}")
    if s.get("plot_path"):
        lines.append(f"  plot: {s['plot_path']}")
    return "\n".join(lines)
