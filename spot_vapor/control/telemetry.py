"""Per-tick telemetry of a run: JSON lines, append-safe.

File ``<log_dir>/<name>.jsonl`` (format ``spot-vapor-run-log/1``):
- line 1, ``{"type": "header", "format", "config", "world", "seed", "scorer", "backend", "goal", "started_utc"}``;
- one ``{"type": "tick", ...}`` line per control tick: ``tick``, ``t`` (s since start, backend clock), pose ``x``,
  ``y``, ``yaw`` (world frame when a world is known, else odom), measured ``v`` [vx, vy, wz], ``current_a``,
  ``cmd`` [vx, vy, wz] as sent, ``mode`` (holonomic | nonholonomic | policy | stopped), ``condition`` (eq. 11 C),
  ``stability_norm``, ``intensity_fraction``, ``score`` (chosen candidate's score or null), ``candidates``,
  ``safety`` (why the command was zeroed, or null), ``ms`` {perception, plan, score, tick} (wall-clock compute);
- a last ``{"type": "result", ...}`` line with the trial's outcome (absent if the process died).
Each line is flushed when written, so a crash loses at most the line being written and never corrupts earlier ones.
Non-finite floats are written as null (JSON has no NaN).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

LOG_FORMAT = "spot-vapor-run-log/1"


def jsonable(value: Any) -> Any:
    """Plain JSON data: numpy to Python, non-finite floats to None, tuples to lists."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    return value


def unique_path(directory: Path, stem: str, suffix: str) -> Path:
    """``directory/stem.suffix``, or stem-2, stem-3 ... when it exists (never overwrite a previous run)."""
    path = directory / f"{stem}{suffix}"
    k = 2
    while path.exists():
        path = directory / f"{stem}-{k}{suffix}"
        k += 1
    return path


class RunLog:
    """Append-safe JSON-lines writer for one trial. ``RunLog(None)`` is a no-op sink."""

    def __init__(self, log_dir: str | Path | None, name: str = "run"):
        self.path: Path | None = None
        self._file = None
        if log_dir is None:
            return
        directory = Path(log_dir)
        directory.mkdir(parents=True, exist_ok=True)
        self.path = unique_path(directory, name, ".jsonl")
        self._file = open(self.path, "x", encoding="utf-8")

    @property
    def stem_path(self) -> Path | None:
        """Path without suffix, for sibling artefacts (the trajectory PNG)."""
        return self.path.with_suffix("") if self.path else None

    def write(self, record: dict) -> None:
        if self._file is None:
            return
        self._file.write(json.dumps(jsonable(record), separators=(",", ":")) + "\n")
        self._file.flush()

    def header(self, **fields) -> None:
        self.write({"type": "header", "format": LOG_FORMAT,
                    "started_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), **fields})

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def read_run_log(path: str | Path) -> tuple[dict, list[dict], dict | None]:
    """(header, tick records, result or None). A torn last line (crash mid-write) is ignored."""
    from spot_vapor.config import ConfigError, read_text

    header, ticks, result = None, [], None
    for line in read_text(path, what="run log").splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        kind = record.get("type")
        if kind == "header":
            header = record
        elif kind == "tick":
            ticks.append(record)
        elif kind == "result":
            result = record
    if header is None or header.get("format") != LOG_FORMAT:
        raise ConfigError(str(path), "format", f"not a {LOG_FORMAT} run log")
    return header, ticks, result
