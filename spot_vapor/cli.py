"""The `spot-vapor` command. Each sub-command lives in spot_vapor/commands/<name>.py with
``add_arguments(parser)`` and ``main(args) -> int``; heavy imports happen inside ``main`` so that
`spot-vapor --help` stays fast."""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help). Order is the order shown in --help.
COMMANDS = {
    "run": ("spot_vapor.commands.run", "run one navigation trial on a backend (sim or real)"),
    "drive": ("spot_vapor.commands.drive", "hold one velocity command on a backend and summarise what happened"),
    "world": ("spot_vapor.commands.world", "check or generate world files"),
    "collect": ("spot_vapor.commands.collect", "drive the simulated Spot through generated worlds and log it"),
    "record": ("spot_vapor.commands.record", "record raw logs from a real Spot while an operator drives it"),
    "import-bag": ("spot_vapor.commands.import_bag", "turn ROS 1 / ROS 2 bags of a Spot's driving into raw logs"),
    "dataset": ("spot_vapor.commands.dataset", "build a goal-conditioned offline-RL dataset from raw logs"),
    "train": ("spot_vapor.commands.train", "train CQL-SAC, IQL or BC on a dataset"),
    "export": ("spot_vapor.commands.export", "export the critic as the tick uses it (ONNX)"),
    "eval": ("spot_vapor.commands.eval", "reproduce the paper's Tables I and II in simulation"),
    "exam": ("spot_vapor.commands.exam", "the critic's offline exam: top-1 regret against simulated rollouts"),
    "emulate": ("spot_vapor.commands.emulate", "serve the Spot API on 127.0.0.1, backed by the simulator"),
    "bench": ("spot_vapor.commands.bench", "print speed figures as JSON"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="spot-vapor", description="VAPOR navigation for Spot: simulate, train, evaluate, drive.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_main=module.main, _parser=p)
    return parser


def check_finite_numbers(args) -> None:
    """Every number flag (``type=float``) must be finite: argparse takes "nan" and "inf" as floats. Each command
    checks its own ranges (validation.check_flags)."""
    import math

    from spot_vapor.config import ConfigError

    for action in args._parser._actions:
        if action.type is not float or not action.option_strings:
            continue
        value = getattr(args, action.dest, None)
        values = value if isinstance(value, (list, tuple)) else [value]
        if any(v is not None and not math.isfinite(v) for v in values):
            raise ConfigError(action.option_strings[-1], "", f"expected finite numbers, got {value!r}"
                              if isinstance(value, (list, tuple)) else f"expected a finite number, got {value!r}")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_main", None):
        parser.print_help()
        return 2
    from spot_vapor.config import ConfigError
    from spot_vapor.core.types import BackendError

    try:
        check_finite_numbers(args)
        return int(args._main(args) or 0)
    except ConfigError as exc:  # bad world, config, log, dataset, checkpoint: the message names file and key
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BackendError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # output piped into `head` and closed: not an error of ours
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file or folder that cannot be written or read (a folder given for a file, ...)
        if exc.filename is None:
            raise
        # A rename onto the target (atomic writes) names the temp file first and the target second.
        print(f"error: {exc.filename2 or exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
