"""Raw driving logs, format `spot-vapor-rawlog/1`: one self-describing, append-safe file per run.

The file is a sequence of records, each framed as
    magic b"SVLR" | kind u8 | payload length u32 | CRC-32 of (kind byte + payload) u32 | payload     (little-endian)
kinds: 0 HEADER (JSON, first record, exactly once), 1 TICK (zlib-compressed bytes of one numpy structured record
whose dtype the header spells out in ``fields``), 2 FOOTER (JSON, last record: the run ended cleanly).

The writer flushes to the OS about once per ``flush_interval_s`` of log time, so a crash loses at most about the last
second; a killed writer leaves a file whose last record is cut short. The reader keeps every complete record and
reports the cut tail (RawLogTruncatedWarning, ``RawLog.truncated``); a bad magic, a CRC mismatch or an undecodable
header is a RawLogError naming the file, the record and its byte offset. No footer means the run did not finish
(``RawLog.complete`` False), which is how `spot-vapor collect` knows to redo it.

Per tick (``TICK_FIELDS``; units SI, body frame x forward, y left):
    time_s            f8        backend clock (s)
    pose              f8 (3,)   odom x, y (m), yaw (rad)
    cmd               f4 (3,)   commanded body velocity vx, vy (m/s), wz (rad/s) at this tick; NaN when not known
    vel               f4 (3,)   measured body velocity
    joint_position    f4 (12,)  rad, driver.types.JOINT_NAMES order
    joint_velocity    f4 (12,)  rad/s
    joint_load        f4 (12,)  N·m
    foot_contact      u1 (4,)   fl, fr, hl, hr
    battery_current_a f4        A, positive when discharging
    battery_voltage_v f4        V
    status            u1        bit 0 powered, bit 1 estopped
    solid_contact     i1        0 none, else 1 + index in SOLID_CONTACT_TYPES; meaningful only when the header says
                                ``solid_contact_reported`` (the simulator), 0 otherwise
    scan_time_s       f8        time of the scan the maps came from; NaN before the first scan
    intensity_map     f2 (n,n)  perception's eq.-4 intensity cost map of that scan, [0, 100]
    height_map        f2 (n,n)  perception's eq.-5 height cost map, [0, 100]
    intensity_valid   u1        perception's flag: 0 when the scan had points without intensity
plus optional backend extras declared in the header (e.g. the simulator's ``foot_force`` f4 (4,)); NaN when absent.
Maps are computed with ``spot_vapor.perception.costmaps.scan_cost_maps`` (the live loop's code) at record time.
"""

from __future__ import annotations

import json
import math
import os
import struct
import time
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from spot_vapor.config import ConfigError
from spot_vapor.core.types import NUM_JOINTS, RobotState

RAWLOG_FORMAT = "spot-vapor-rawlog/1"
MAGIC = b"SVLR"
KIND_HEADER, KIND_TICK, KIND_FOOTER = 0, 1, 2
_FRAME = struct.Struct("<4sBII")
SOLID_CONTACT_TYPES = ("tree", "wall", "rock")
UNITS = {"time_s": "s", "pose": "m, m, rad (odom)", "cmd": "m/s, m/s, rad/s (body)", "vel": "m/s, m/s, rad/s (body)",
         "joint_position": "rad", "joint_velocity": "rad/s", "joint_load": "N*m", "battery_current_a": "A",
         "battery_voltage_v": "V", "scan_time_s": "s", "intensity_map": "cost [0, 100]", "height_map": "cost [0, 100]"}


class RawLogError(ConfigError):
    """A raw log is unreadable or corrupt. The message names the file and where."""


class RawLogTruncatedWarning(UserWarning):
    """A raw log ends in the middle of a record (the writer was killed): the complete records are kept."""


def tick_fields(map_size: int, extras: Mapping[str, tuple[str, tuple[int, ...]]] | None = None) -> list:
    """The tick record layout as [name, dtype string, shape] triples (stored in the header)."""
    n = int(map_size)
    fields = [
        ["time_s", "<f8", []], ["pose", "<f8", [3]], ["cmd", "<f4", [3]], ["vel", "<f4", [3]],
        ["joint_position", "<f4", [NUM_JOINTS]], ["joint_velocity", "<f4", [NUM_JOINTS]],
        ["joint_load", "<f4", [NUM_JOINTS]], ["foot_contact", "|u1", [4]],
        ["battery_current_a", "<f4", []], ["battery_voltage_v", "<f4", []], ["status", "|u1", []],
        ["solid_contact", "|i1", []], ["scan_time_s", "<f8", []],
        ["intensity_map", "<f2", [n, n]], ["height_map", "<f2", [n, n]], ["intensity_valid", "|u1", []],
    ]
    core = {f[0] for f in fields}
    for name, (dtype, shape) in (extras or {}).items():
        if name in core:
            raise ValueError(f"extra field {name!r} clashes with a core tick field")
        if np.dtype(dtype).kind != "f":
            raise ValueError(f"extra field {name!r}: only float extras are supported (absent -> NaN)")
        fields.append([f"extra.{name}", np.dtype(dtype).str, list(shape)])
    return fields


def _dtype(fields) -> np.dtype:
    return np.dtype([(name, dtype, tuple(shape)) for name, dtype, shape in fields])


@dataclass
class LogTick:
    """What one control tick appends to a log.

    Attributes:
        state: the RobotState read this tick.
        command: (vx, vy, wz) commanded this tick, or None when not known (then logged as NaN).
        intensity_map, height_map: (n, n) perception cost maps of the latest scan, or None before the first scan.
        intensity_valid: perception's CostMaps.intensity_valid for those maps.
        scan_time_s: time of that scan (NaN when no scan).
        extras: optional extra readings declared in the writer's ``extras`` (name -> array).
    """

    state: RobotState
    command: tuple[float, float, float] | None = None
    intensity_map: np.ndarray | None = None
    height_map: np.ndarray | None = None
    intensity_valid: bool = True
    scan_time_s: float = math.nan
    extras: dict[str, Any] = field(default_factory=dict)


def tick_from_scan(state: RobotState, command, scan, perception_config, extras=None) -> LogTick:
    """A LogTick whose maps come from ``scan`` through perception's scan_cost_maps (the live loop's code)."""
    from spot_vapor.perception.costmaps import scan_cost_maps

    if scan is None:
        return LogTick(state=state, command=command, extras=dict(extras or {}))
    maps = scan_cost_maps(scan, perception_config)
    return LogTick(state=state, command=command, intensity_map=maps.intensity, height_map=maps.height,
                   intensity_valid=maps.intensity_valid, scan_time_s=float(scan.time_s), extras=dict(extras or {}))


def _frame(kind: int, payload: bytes) -> bytes:
    crc = zlib.crc32(payload, zlib.crc32(bytes([kind])))
    return _FRAME.pack(MAGIC, kind, len(payload), crc) + payload


class RawLogWriter:
    """Append ticks to a new raw log.

    ``RawLogWriter(path, source="sim"|"real", config=<dict>, perception=<dict with map_size, cell_size_m, ...>,
    world=<name or None>, extras={"foot_force": ("<f4", (4,))}, solid_contact_reported=bool, info=<dict>)``;
    ``append(LogTick)`` per tick; ``close(summary)`` writes the footer. An existing file at ``path`` is replaced.
    The writer never buffers more than ``flush_interval_s`` of log time.
    """

    def __init__(self, path: str | Path, *, source: str, config: Mapping[str, Any], perception: Mapping[str, Any],
                 world: str | None = None, extras: Mapping[str, tuple[str, tuple[int, ...]]] | None = None,
                 solid_contact_reported: bool = False, info: Mapping[str, Any] | None = None,
                 flush_interval_s: float = 1.0):
        if source not in ("sim", "real"):
            raise ValueError(f"source must be 'sim' or 'real', got {source!r}")
        self.path = Path(path)
        self.map_size = int(perception["map_size"])
        self.fields = tick_fields(self.map_size, extras)
        self.dtype = _dtype(self.fields)
        self.extras = dict(extras or {})
        self.flush_interval_s = float(flush_interval_s)
        self.header = {
            "format": RAWLOG_FORMAT, "source": source, "world": world, "created_unix_s": time.time(),
            "config": dict(config), "perception": dict(perception),
            "map": {"map_size": self.map_size, "cell_size_m": float(perception["cell_size_m"])},
            "units": UNITS, "fields": self.fields, "compression": "zlib",
            "solid_contact_reported": bool(solid_contact_reported), "solid_contact_types": list(SOLID_CONTACT_TYPES),
            "info": dict(info or {}),
        }
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._file.write(_frame(KIND_HEADER, json.dumps(self.header, sort_keys=True).encode("utf-8")))
        self._file.flush()
        self._last_flush_t: float | None = None
        self.ticks = 0
        self.bytes_written = self._file.tell()
        self._record = np.zeros((), dtype=self.dtype)

    def append(self, tick: LogTick) -> None:
        s, r, n = tick.state, self._record, self.map_size
        r["time_s"] = s.time_s
        r["pose"] = (s.x, s.y, s.yaw)
        r["cmd"] = tick.command if tick.command is not None else (math.nan,) * 3
        r["vel"] = (s.vx, s.vy, s.wz)
        r["joint_position"] = s.joint_position
        r["joint_velocity"] = s.joint_velocity
        r["joint_load"] = s.joint_load
        r["foot_contact"] = np.asarray(s.foot_contact, dtype=bool)
        r["battery_current_a"] = s.battery_current_a
        r["battery_voltage_v"] = s.battery_voltage_v
        r["status"] = int(bool(s.powered)) | (int(bool(s.estopped)) << 1)
        r["solid_contact"] = (1 + SOLID_CONTACT_TYPES.index(s.solid_contact)
                              if s.solid_contact in SOLID_CONTACT_TYPES else 0)
        r["scan_time_s"] = tick.scan_time_s
        if tick.intensity_map is None or tick.height_map is None:
            r["intensity_map"] = 0.0
            r["height_map"] = 0.0
        else:
            if np.shape(tick.intensity_map) != (n, n) or np.shape(tick.height_map) != (n, n):
                raise ValueError(f"maps must be ({n}, {n}), got {np.shape(tick.intensity_map)}")
            r["intensity_map"] = tick.intensity_map
            r["height_map"] = tick.height_map
        r["intensity_valid"] = bool(tick.intensity_valid)
        for name in self.extras:
            value = tick.extras.get(name)
            r[f"extra.{name}"] = math.nan if value is None else value
        record = _frame(KIND_TICK, zlib.compress(r.tobytes(), 1))
        self._file.write(record)
        self.ticks += 1
        self.bytes_written += len(record)
        if self._last_flush_t is None or not s.time_s - self._last_flush_t < self.flush_interval_s:
            self._file.flush()
            self._last_flush_t = s.time_s

    def close(self, summary: Mapping[str, Any] | None = None) -> None:
        """Write the footer (the run is complete), flush, fsync and close. Idempotent."""
        if self._file is None:
            return
        footer = {"ticks": self.ticks, "closed_unix_s": time.time(), **dict(summary or {})}
        self._file.write(_frame(KIND_FOOTER, json.dumps(footer, sort_keys=True).encode("utf-8")))
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self._file = None

    def abandon(self) -> None:
        """Close without a footer (the run is incomplete and will be redone)."""
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None


@dataclass
class RawLog:
    """A read raw log. ``ticks`` is a numpy structured array (T,) with the header's fields (maps float16)."""

    path: str
    header: dict[str, Any]
    ticks: np.ndarray
    footer: dict[str, Any] | None
    truncated: bool

    @property
    def complete(self) -> bool:
        return self.footer is not None

    def __len__(self) -> int:
        return int(self.ticks.shape[0])

    def state(self, i: int) -> RobotState:
        """The RobotState of tick ``i`` (as logged: float32 precision)."""
        t = self.ticks[i]
        code = int(t["solid_contact"])
        status = int(t["status"])
        extras = {name[len("extra."):]: np.array(t[name], dtype=np.float64)
                  for name in self.ticks.dtype.names if name.startswith("extra.")}
        x, y, yaw = (float(v) for v in t["pose"])
        vx, vy, wz = (float(v) for v in t["vel"])
        return RobotState(
            time_s=float(t["time_s"]), x=x, y=y, yaw=yaw, vx=vx, vy=vy, wz=wz,
            joint_position=t["joint_position"].astype(np.float64),
            joint_velocity=t["joint_velocity"].astype(np.float64),
            joint_load=t["joint_load"].astype(np.float64),
            foot_contact=t["foot_contact"].astype(bool),
            battery_current_a=float(t["battery_current_a"]), battery_voltage_v=float(t["battery_voltage_v"]),
            powered=bool(status & 1), estopped=bool(status & 2),
            solid_contact=SOLID_CONTACT_TYPES[code - 1] if 1 <= code <= len(SOLID_CONTACT_TYPES) else None,
            extras=extras)

    def states(self) -> Iterator[RobotState]:
        for i in range(len(self)):
            yield self.state(i)

    @property
    def solid_contact(self) -> np.ndarray:
        """(T,) bool: touching a solid object. All False when the source cannot know (real robot)."""
        if not self.header.get("solid_contact_reported", False):
            return np.zeros(len(self), dtype=bool)
        return self.ticks["solid_contact"] > 0


def _iter_records(path: Path, data: bytes):
    """Yield (kind, payload, offset) of every complete record; the last item may be ("truncated", None, offset)."""
    offset, size, index = 0, len(data), 0
    while offset < size:
        if size - offset < _FRAME.size:
            yield "truncated", None, offset
            return
        magic, kind, length, crc = _FRAME.unpack_from(data, offset)
        if magic != MAGIC:
            raise RawLogError(str(path), f"record {index}", f"bad record marker at byte {offset} (corrupt log)")
        start = offset + _FRAME.size
        if start + length > size:
            yield "truncated", None, offset
            return
        payload = data[start:start + length]
        if zlib.crc32(payload, zlib.crc32(bytes([kind]))) != crc:
            raise RawLogError(str(path), f"record {index}", f"CRC mismatch at byte {offset} (corrupt log)")
        yield kind, payload, offset
        offset = start + length
        index += 1


def read_rawlog(path: str | Path, *, decode_ticks: bool = True) -> RawLog:
    """Read and validate a raw log. Truncated tail: complete records kept, RawLogTruncatedWarning issued.
    Corruption, a wrong format version or a missing header: RawLogError naming the file.
    ``decode_ticks=False`` checks framing and CRCs only (``ticks`` is then empty) — a cheap completeness check."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RawLogError(str(path), "", f"cannot read raw log: {exc.strerror or exc}") from None
    header = footer = None
    payloads: list[bytes] = []
    truncated = False
    for kind, payload, offset in _iter_records(path, data):
        if kind == "truncated":
            truncated = True
            break
        if header is None:
            if kind != KIND_HEADER:
                raise RawLogError(str(path), "header", "the first record is not a header (not a spot-vapor raw log?)")
            try:
                header = json.loads(payload.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise RawLogError(str(path), "header", f"undecodable header ({exc})") from None
            if not isinstance(header, dict) or header.get("format") != RAWLOG_FORMAT:
                got = header.get("format") if isinstance(header, dict) else header
                raise RawLogError(str(path), "header.format", f"expected {RAWLOG_FORMAT!r}, got {got!r}")
            continue
        if footer is not None:
            raise RawLogError(str(path), "footer", f"record after the footer at byte {offset} (corrupt log)")
        if kind == KIND_TICK:
            payloads.append(payload)
        elif kind == KIND_FOOTER:
            try:
                footer = json.loads(payload.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise RawLogError(str(path), "footer", f"undecodable footer ({exc})") from None
        else:
            raise RawLogError(str(path), "record", f"unknown record kind {kind} at byte {offset}")
    if header is None:
        if truncated:
            raise RawLogError(str(path), "header", "file ends before the header is complete (empty or cut log)")
        raise RawLogError(str(path), "header", "empty file: no header")
    try:
        dtype = _dtype(header["fields"])
    except (KeyError, TypeError, ValueError) as exc:
        raise RawLogError(str(path), "header.fields", f"invalid tick layout ({exc})") from None
    if truncated:
        warnings.warn(f"{path}: raw log is truncated (the writer stopped mid-record); keeping the "
                      f"{len(payloads)} complete ticks", RawLogTruncatedWarning, stacklevel=2)
    if not decode_ticks:
        ticks = np.zeros(0, dtype=dtype)
    else:
        ticks = np.empty(len(payloads), dtype=dtype)
        raw = ticks.view(np.uint8).reshape(len(payloads), dtype.itemsize) if payloads else None
        for i, payload in enumerate(payloads):
            try:
                body = zlib.decompress(payload)
            except zlib.error as exc:
                raise RawLogError(str(path), f"tick {i}", f"undecodable tick record ({exc})") from None
            if len(body) != dtype.itemsize:
                raise RawLogError(str(path), f"tick {i}", f"tick record of {len(body)} bytes, the header's layout "
                                  f"needs {dtype.itemsize}")
            raw[i] = np.frombuffer(body, dtype=np.uint8)
    return RawLog(path=str(path), header=header, ticks=ticks, footer=footer, truncated=truncated)


def is_complete(path: str | Path) -> bool:
    """True when ``path`` is a readable raw log with a footer (a finished run). Never raises, never warns."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RawLogTruncatedWarning)
            return read_rawlog(path, decode_ticks=False).complete
    except RawLogError:
        return False
