"""Rules for the configuration dataclasses' ``validate()`` methods.

A ``validate(self) -> list[tuple[str, str]]`` returns (field, problem) pairs; ``spot_vapor.config.from_dict`` raises
the first as a ConfigError naming file and key. Each helper here checks one rule on some fields of ``obj`` and returns
the pairs for the fields that break it, in the order the names are given, so a validate() reads as a list of rules::

    def validate(self):
        return positive(self, "linear_accel", "dt_s") + at_least(self, 2, "samples_vx", "samples_vy")

A check with its own message (orderings between fields, "need vx_min <= 0 < vx_max", ...) stays a plain ``if``.
A field that is None (an optional setting, or a command-line flag that was not given) is not checked; NaN breaks every
rule. ``check_flags(args, problems)`` raises the same pairs for a command's parsed arguments, naming the flag.

The helpers live here, not in ``spot_vapor/config/__init__.py``, because that module imports every section's config module.
"""

from __future__ import annotations

from typing import Any

Problems = list[tuple[str, str]]

_BOUNDS = ("[]", "(]", "[)", "()")

# Seeds of the configuration and of command-line flags: what every random generator in use (numpy, torch) accepts.
SEED_MAX = 2**32 - 1
# Worker processes a command may start (eval, collect): one simulator each.
MAX_WORKERS = 1024


def _number(x: Any) -> str:
    """A bound as written in a message: 2 -> "2", 1.0 -> "1", 0.5 -> "0.5"."""
    if isinstance(x, float) and x.is_integer():
        return str(int(x))
    return str(x)


def _set(obj: Any, names: tuple[str, ...]) -> list[tuple[str, Any]]:
    """(name, value) for the fields in ``names`` that are not None."""
    return [(name, value) for name in names if (value := getattr(obj, name)) is not None]


def positive(obj: Any, *names: str) -> Problems:
    """(name, "must be > 0") for each field in ``names`` whose value is <= 0."""
    return [(name, "must be > 0") for name, value in _set(obj, names) if not value > 0]


def non_negative(obj: Any, *names: str) -> Problems:
    """(name, "must be >= 0") for each field in ``names`` whose value is < 0."""
    return [(name, "must be >= 0") for name, value in _set(obj, names) if not value >= 0]


def at_least(obj: Any, bound: Any, *names: str) -> Problems:
    """(name, "must be >= bound") for each field in ``names`` whose value is < ``bound``, e.g. "must be >= 1"."""
    message = f"must be >= {_number(bound)}"
    return [(name, message) for name, value in _set(obj, names) if not value >= bound]


def within(obj: Any, low: Any, high: Any, *names: str, bounds: str = "[]") -> Problems:
    """(name, "must be within [low, high]") for each field in ``names`` whose value lies outside the interval.

    ``bounds`` says which ends are included, as in the message: "[]" (both, the default), "(]", "[)" or "()";
    e.g. ``within(self, 0, 1, "stuck_fraction", bounds="()")`` -> ("stuck_fraction", "must be within (0, 1)").
    """
    if bounds not in _BOUNDS:
        raise ValueError(f"bounds must be one of {', '.join(_BOUNDS)}, got {bounds!r}")
    low_open, high_open = bounds[0] == "(", bounds[1] == ")"
    message = f"must be within {bounds[0]}{_number(low)}, {_number(high)}{bounds[1]}"
    problems = []
    for name, value in _set(obj, names):
        inside = (low < value if low_open else low <= value) and (value < high if high_open else value <= high)
        if not inside:
            problems.append((name, message))
    return problems


def seeds(obj: Any, *names: str) -> Problems:
    """within(obj, 0, SEED_MAX, *names): seeds are integers in [0, 2^32 - 1]."""
    return within(obj, 0, SEED_MAX, *names)


def flag_name(name: str) -> str:
    """The command-line flag of an argparse destination: "time_limit" -> "--time-limit"."""
    return "--" + name.replace("_", "-")


def check_flags(args: Any, problems: Problems) -> None:
    """Raise the first (name, problem) pair that the helpers above found in a command's parsed ``args`` as a
    ConfigError naming the flag, e.g. ``check_flags(args, positive(args, "time_limit"))`` ->
    "--time-limit: must be > 0, got -3.0" (the CLI prints it as an ``error:`` line and exits 2)."""
    from spot_vapor.config import ConfigError

    for name, problem in problems:
        raise ConfigError(flag_name(name), "", f"{problem}, got {getattr(args, name)!r}")
