"""Typed configuration from YAML.

Every section of the configuration is a dataclass owned by the package that uses it (``config/sim.py``,
``config/perception.py``, ...). ``Config`` composes them. ``load_config`` reads ``configs/default.yaml`` (or a
user file) into it; an unknown key or a value of the wrong type is a ``ConfigError`` that names the file and the
key path, e.g. ``configs/default.yaml: planner.w_max: expected a number, got 'fast'``.

``from_dict`` is the one generic converter; world files, checkpoints and logs reuse it for their own dataclasses.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Mapping

import yaml

# Section dataclasses: light modules (dataclasses only).
from spot_vapor.config.control import ControlConfig
from spot_vapor.config.spot import SpotBackendConfig
from spot_vapor.config.learning import LearningConfig
from spot_vapor.config.perception import PerceptionConfig
from spot_vapor.config.sim import SimConfig
from spot_vapor.core.validation import seeds

REPO_CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs"
PACKAGE_CONFIG_DIR = Path(__file__).resolve().parents[1] / "data" / "configs"


class ConfigError(ValueError):
    """A configuration (or other validated YAML/JSON document) is invalid. The message names file and key."""

    def __init__(self, source: str, key: str, problem: str):
        self.source, self.key, self.problem = str(source), key, problem
        where = f"{self.source}: {key}" if key else self.source
        super().__init__(f"{where}: {problem}")


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _convert(tp: Any, value: Any, source: str, key: str) -> Any:
    """Convert ``value`` to type ``tp`` or raise ConfigError naming ``source`` and ``key``."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for option in args:
            if option is type(None):
                continue
            try:
                return _convert(option, value, source, key)
            except ConfigError as exc:
                errors.append(exc.problem)
        raise ConfigError(source, key, " or ".join(errors) if errors else f"unexpected {_describe(value)}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(source, key, f"expected one of {list(args)}, got {_describe(value)}")
        return value
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, source, key)
    if origin in (list, tuple) or tp in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(source, key, f"expected a list, got {_describe(value)}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(source, key, f"expected a list of {len(args)} items, got {len(value)}")
            return tuple(_convert(a, v, source, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
        item_type = args[0] if args else Any
        items = [_convert(item_type, v, source, f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if (origin is tuple or tp is tuple) else items
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(source, key, f"expected a mapping, got {_describe(value)}")
        vt = args[1] if len(args) == 2 else Any
        return {str(k): _convert(vt, v, source, f"{key}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"expected true or false, got {_describe(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(source, key, f"expected an integer, got {_describe(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, key, f"expected a number, got {_describe(value)}")
        if not math.isfinite(float(value)):
            raise ConfigError(source, key, f"expected a finite number, got {_describe(value)}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, f"expected a string, got {_describe(value)}")
        return value
    if isinstance(tp, type) and isinstance(value, tp):
        return value
    raise ConfigError(source, key, f"expected {getattr(tp, '__name__', tp)}, got {_describe(value)}")


def from_dict(cls: type, data: Any, source: str = "<config>", key: str = ""):
    """Build dataclass ``cls`` from a mapping. Missing keys take the dataclass default; unknown keys are errors.

    After construction, a ``validate(self) -> list[tuple[str, str]]`` method on the dataclass, if present, may
    return (field, problem) pairs for value checks (ranges, orderings); they are raised as ConfigError.
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(source, key or "<top>", f"expected a mapping, got {_describe(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    prefix = f"{key}." if key else ""
    for name in data:
        if name not in fields:
            known = ", ".join(sorted(fields))
            raise ConfigError(source, f"{prefix}{name}", f"unknown key (known keys: {known})")
    kwargs = {}
    for name, field in fields.items():
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], source, f"{prefix}{name}")
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(source, f"{prefix}{name}", "required key is missing")
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if callable(validate):
        for field_name, problem in validate() or ():
            raise ConfigError(source, f"{prefix}{field_name}", problem)
    return obj


def to_dict(obj: Any) -> Any:
    """Plain-data (JSON/YAML-safe) form of a config dataclass, for embedding in artefacts."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def read_text(path: str | Path, error: type[ConfigError] = ConfigError, what: str = "file") -> str:
    """A text file's content as UTF-8; a missing, unreadable or undecodable (binary) file is ``error`` naming it."""
    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise error(str(path), "", f"cannot read {what}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise error(str(path), "", f"cannot read {what}: not UTF-8 text (byte {exc.start}: "
                                   f"{exc.object[exc.start:exc.start + 1]!r}); is it a binary file?") from None


class _Loader(yaml.SafeLoader):
    """yaml.safe_load, with two changes: a key given twice in one mapping is an error (not "the last one wins"),
    and numbers in exponent form (``1e6``, ``1.5e3``, ``-2E-3``) are floats, as YAML 1.2 reads them (PyYAML's
    YAML 1.1 rule reads them as text unless they have both a dot and a signed exponent)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                try:
                    key = self.construct_object(key_node, deep=True)
                    hash(key)
                except (yaml.YAMLError, TypeError):
                    continue  # the base class reports unhashable keys itself
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark,
                        f"duplicate key {key!r} (first given at line {seen[key].line + 1})", key_node.start_mark)
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep)


_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+.0123456789"))


def read_yaml(path: str | Path, error: type[ConfigError] = ConfigError, what: str = "file") -> Any:
    """Read a YAML file; a missing or binary file, a syntax error or a duplicate key is ``error`` naming the file
    (and line)."""
    text = read_text(path, error, what)
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise error(str(path), "", f"invalid YAML{where}: {problem}") from None


def default_config_path() -> Path:
    """configs/default.yaml in a source checkout, else the copy shipped as package data."""
    for candidate in (REPO_CONFIG_DIR / "default.yaml", PACKAGE_CONFIG_DIR / "default.yaml"):
        if candidate.is_file():
            return candidate
    raise ConfigError("configs/default.yaml", "", "default configuration not found")


@dataclasses.dataclass
class Config:
    """The whole configuration. ``seed`` drives worlds, trials, datasets and training."""

    seed: int = 0
    sim: SimConfig = dataclasses.field(default_factory=SimConfig)
    perception: PerceptionConfig = dataclasses.field(default_factory=PerceptionConfig)
    control: ControlConfig = dataclasses.field(default_factory=ControlConfig)
    learning: LearningConfig = dataclasses.field(default_factory=LearningConfig)
    real: SpotBackendConfig = dataclasses.field(default_factory=SpotBackendConfig)

    def validate(self):
        return seeds(self, "seed")


def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None,
                flags: Mapping[str, str] | None = None):
    """Load the configuration from ``path`` (default: configs/default.yaml), then apply dotted ``overrides``.

    ``overrides`` maps dotted keys to values, e.g. ``{"control.rate_hz": 20}`` (CLI flags land here); ``flags`` maps
    such a key to the flag it came from, which a bad value's ConfigError then names instead of the file.
    """
    path = Path(path) if path is not None else default_config_path()
    data = read_yaml(path) or {}
    if not isinstance(data, dict):
        raise ConfigError(str(path), "<top>", "expected a mapping of sections")
    for dotted, value in (overrides or {}).items():
        node = data
        parts = dotted.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    try:
        return from_dict(Config, data, str(path))
    except ConfigError as exc:
        if exc.key not in (flags or {}):
            raise
        raise ConfigError(flags[exc.key], "", f"{exc.problem}, got {overrides[exc.key]!r}") from None
