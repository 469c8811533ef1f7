"""Rules for the configuration dataclasses' ``validate()`` methods.

A ``validate(self) -> list[tuple[str, str]]`` returns (field, problem) pairs; ``spot_vapor.config.from_dict`` raises
the first as a ConfigError naming file and key. Each helper here checks one rule on some fields of ``obj`` and returns
the pairs for the fields that break it, in the order the names are given, so a validate() reads as a list of rules::

    def validate(self):
        return positive(self, "linear_accel", "dt_s") + at_least(self, 2, "samples_vx", "samples_vy")

A check with its own message (orderings between fields, "need vx_min <= 0 < vx_max", ...) stays a plain ``if``.

The helpers live here, not in ``spot_vapor/config.py``, because that module imports every section's config module.
"""

from __future__ import annotations

from typing import Any

Problems = list[tuple[str, str]]

_BOUNDS = ("[]", "(]", "[)", "()")


def _number(x: Any) -> str:
    """A bound as written in a message: 2 -> "2", 1.0 -> "1", 0.5 -> "0.5"."""
    if isinstance(x, float) and x.is_integer():
        return str(int(x))
    return str(x)


def positive(obj: Any, *names: str) -> Problems:
    """(name, "must be > 0") for each field in ``names`` whose value is <= 0."""
    return [(name, "must be > 0") for name in names if getattr(obj, name) <= 0]


def non_negative(obj: Any, *names: str) -> Problems:
    """(name, "must be >= 0") for each field in ``names`` whose value is < 0."""
    return [(name, "must be >= 0") for name in names if getattr(obj, name) < 0]


def at_least(obj: Any, bound: Any, *names: str) -> Problems:
    """(name, "must be >= bound") for each field in ``names`` whose value is < ``bound``, e.g. "must be >= 1"."""
    message = f"must be >= {_number(bound)}"
    return [(name, message) for name in names if getattr(obj, name) < bound]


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
    for name in names:
        value = getattr(obj, name)
        inside = (low < value if low_open else low <= value) and (value < high if high_open else value <= high)
        if not inside:
            problems.append((name, message))
    return problems
