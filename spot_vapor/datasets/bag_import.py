"""`spot-vapor import-bag`: ROS 1 / ROS 2 bags of a Spot's driving -> raw logs (`spot-vapor-rawlog/1`).

An imported log holds what `spot-vapor record` writes on the robot (source "real"): per control tick the state,
the cost maps of the latest LiDAR cloud and the commanded velocity where the bag has it, so `spot-vapor dataset`
reads it like any other log. Bags are read with rosbags (datasets/bag_reader.py), messages converted by
datasets/ros_messages.py.

Topics, by role. ``--topic ROLE=NAME`` names one; by default the first of the role's names that the bag has, else
the one topic of the role's type whose name ends in one of them (the same topic under a namespace):

    cloud      sensor_msgs/PointCloud2 (x, y, z, intensity)   /velodyne_points                 the velodyne driver
    odometry   nav_msgs/Odometry                              /spot/odometry, /odometry         spot_ros, spot_ros2
    joints     sensor_msgs/JointState                         /joint_states
    battery    spot_msgs/BatteryStateArray or sensor_msgs/BatteryState
                                                              /spot/status/battery_states, /status/battery_states
    cmd_vel    geometry_msgs/Twist or TwistStamped (optional)  /spot/cmd_vel, /cmd_vel
    tf, tf_static  tf2_msgs/TFMessage (optional)              /tf, /tf_static

Control ticks are the odometry messages, at most ``rate_hz`` a second (each at least 0.9 periods after the tick
before it), at their stamps. At each tick:
- pose and velocity: that odometry message (its twist rotated into the body frame unless it is there already);
- joints and battery: the latest message at or before the tick. A tick whose joints are older than
  JOINT_MAX_AGE_S or whose battery reading is older than BATTERY_MAX_AGE_S (or that comes before the first of
  either) is left out: the log has a gap there, which no dataset episode spans;
- maps: perception's cost maps (scan_cost_maps, the live loop's code) of the latest cloud stamped at or before the
  tick, its points moved into the body frame by the bag's /tf and /tf_static or by ``lidar_mount``. Ticks before the
  first cloud have none, as in a recording;
- command: the last cmd_vel received before the next tick, if received at most ``control.command_duration_s``
  before this one (the command's expiry); NaN otherwise (the robot was driven another way, or not at all), and
  NaN throughout without a cmd_vel topic, as `record` logs it.
Stamps are the messages' header stamps, or the bag's log time for a message without a header (or with a zero one).
Not imported (not among the default topics): foot contacts (logged as 0), power and E-Stop status (logged powered,
not estopped), solid contact (the header says it was not reported, as for every real log).

The log is written to a temp file and renamed when complete (spot_vapor/core/atomic.py): an import that fails leaves no
log. A cut bag gives the log of its complete part; the header's ``info.bag_cut`` and the footer say so.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from spot_vapor.config import Config, ConfigError, to_dict
from spot_vapor.core.types import RobotState, Scan
from spot_vapor.datasets import ros_messages as ros
from spot_vapor.datasets.bag_reader import Bag, BagError, open_bag

LOG_SUFFIX = ".vlog"
JOINT_MAX_AGE_S = 0.5
BATTERY_MAX_AGE_S = 2.0
TICK_SPACING = 0.9          # of a period: the least time between two ticks taken from the odometry stream
NS = 1_000_000_000


@dataclass(frozen=True)
class Role:
    """What a bag topic is used for: its default names (first match wins), accepted types, and whether an import
    needs it."""

    names: tuple[str, ...]
    msgtypes: tuple[str, ...]
    required: bool


ROLES = {
    "cloud": Role(("/velodyne_points",), ("sensor_msgs/msg/PointCloud2",), True),
    "odometry": Role(("/spot/odometry", "/odometry"), ("nav_msgs/msg/Odometry",), True),
    "joints": Role(("/joint_states",), ("sensor_msgs/msg/JointState",), True),
    "battery": Role(("/spot/status/battery_states", "/status/battery_states"),
                    ("spot_msgs/msg/BatteryStateArray", "sensor_msgs/msg/BatteryState"), True),
    "cmd_vel": Role(("/spot/cmd_vel", "/cmd_vel"), ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"),
                    False),
    "tf": Role(("/tf",), ("tf2_msgs/msg/TFMessage",), False),
    "tf_static": Role(("/tf_static",), ("tf2_msgs/msg/TFMessage",), False),
}


@dataclass
class ImportOptions:
    """How bags are read (the command's flags).

    Attributes:
        topics: role -> topic name, replacing the role's defaults.
        lidar_mount: the LiDAR's pose in the body frame, (x, y, z (m), roll, pitch, yaw (rad)); None: from tf.
        body_frame: tf frame of Spot's body; None: "body", or the one "<namespace>/body" of a namespaced robot.
        twist_frame: frame of the odometry's twist: "odom" (spot_ros and spot_ros2 publish the SDK's
            velocity_of_body_in_odom) or "body" (the ROS convention, the twist in child_frame_id).
        rate_hz: control ticks per second at most; None: the configuration's control.rate_hz.
        azimuth_step_deg: the LiDAR's angle between a ring's firings (Scan.azimuth_step_deg, for the eq.-4 "sum"
            map); None: unknown, the sums are taken as they are.
    """

    topics: dict[str, str] = field(default_factory=dict)
    lidar_mount: tuple[float, float, float, float, float, float] | None = None
    body_frame: str | None = None
    twist_frame: str = "odom"
    rate_hz: float | None = None
    azimuth_step_deg: float | None = None


@dataclass
class ImportResult:
    """One imported bag: where its log went, its ticks (count, seconds spanned), the clouds whose maps they hold,
    the ticks left out (reason -> count), whether the bag had commands, and why it counts as cut (None: whole)."""

    bag: str
    log: str
    format: str
    ticks: int
    duration_s: float
    clouds: int
    left_out: dict[str, int]
    commands: bool
    cut: str | None


def log_name(bag_path: str | Path) -> str:
    """The raw log's file name for a bag: run.bag, run.mcap, run.db3 and the folder run/ all give run.vlog."""
    path = Path(bag_path)
    stem = path.name if path.is_dir() else path.stem
    return stem + LOG_SUFFIX


def check_topic_flags(items: list[str]) -> dict[str, str]:
    """``--topic ROLE=NAME`` items -> {role: name}; ConfigError naming the flag for a bad one."""
    topics: dict[str, str] = {}
    for item in items:
        role, sep, name = item.partition("=")
        if not sep or not name:
            raise ConfigError("--topic", item, "expected ROLE=NAME")
        if role not in ROLES:
            raise ConfigError("--topic", item, f"unknown role {role!r}; roles: {', '.join(ROLES)}")
        if role in topics:
            raise ConfigError("--topic", item, f"{role} is given twice")
        topics[role] = name if name.startswith("/") else "/" + name
    return topics


def resolve_topics(bag: Bag, options: ImportOptions) -> dict[str, str | None]:
    """role -> the bag's topic for it (None for an optional role the bag lacks). BagError naming the bag for a
    missing or mistyped topic, listing the topics the bag has."""
    chosen: dict[str, str | None] = {}
    for role_name, role in ROLES.items():
        if role_name in options.topics:
            name = options.topics[role_name]
            if name not in bag.topics:
                raise _missing(bag, role_name, f"no topic {name} (--topic {role_name}={name})")
        else:
            name = _default_topic(bag, role_name, role)
            if name is None:
                if role.required:
                    tried = ", ".join(role.names)
                    raise _missing(bag, role_name, f"no {role_name} topic: tried {tried} (also under a namespace); "
                                                   f"name it with --topic {role_name}=NAME")
                chosen[role_name] = None
                continue
        msgtype = bag.topics[name].msgtype
        if msgtype not in role.msgtypes:
            raise BagError(str(bag.path), f"--topic {role_name}", f"{name} is {msgtype}; {role_name} needs "
                                                                 f"{' or '.join(role.msgtypes)}")
        chosen[role_name] = name
    used = [name for name in chosen.values() if name is not None]
    twice = sorted({name for name in used if used.count(name) > 1})
    if twice:
        raise BagError(str(bag.path), "--topic", f"{', '.join(twice)} is given to two roles")
    return chosen


def _default_topic(bag: Bag, role_name: str, role: Role) -> str | None:
    for name in role.names:
        if name in bag.topics:
            return name
    namespaced = sorted({t for t in bag.topics for name in role.names
                         if t.endswith(name) and bag.topics[t].msgtype in role.msgtypes})
    if len(namespaced) > 1:
        raise BagError(str(bag.path), f"--topic {role_name}", f"several {role_name} topics: {', '.join(namespaced)}; "
                                                              f"name one with --topic {role_name}=NAME")
    return namespaced[0] if namespaced else None


def _missing(bag: Bag, role_name: str, problem: str) -> BagError:
    have = "; ".join(f"{t.name} ({t.msgtype}, {t.count})" for t in bag.topics.values()) or "none"
    return BagError(str(bag.path), f"--topic {role_name}", f"{problem}. The bag's topics: {have}")


# --- the bag's state streams -------------------------------------------------------------------------------------

@dataclass
class _Series:
    """Readings of one topic in time order: times (M,) int64 ns, values (M, ...) float64."""

    times: np.ndarray
    values: np.ndarray

    @classmethod
    def of(cls, times: list[int], values: list, width: int) -> _Series:
        if not times:
            return cls(np.zeros(0, np.int64), np.zeros((0, width)))
        order = np.argsort(np.asarray(times, np.int64), kind="stable")
        return cls(np.asarray(times, np.int64)[order], np.asarray(values, np.float64).reshape(len(times), -1)[order])

    def latest(self, t_ns: int) -> int:
        """Index of the last reading at or before ``t_ns``, -1 before the first."""
        return int(np.searchsorted(self.times, t_ns, side="right")) - 1


class TransformTree:
    """The bag's tf frames: static transforms, and the dynamic ones as time series (each parent_T_child, 4 x 4)."""

    def __init__(self):
        self.static: dict[tuple[str, str], np.ndarray] = {}
        self.dynamic: dict[tuple[str, str], list[tuple[int, np.ndarray]]] = {}

    def add(self, edges, static: bool) -> None:
        for parent, child, t_ns, matrix in edges:
            if static:
                self.static[(parent, child)] = matrix
            else:
                self.dynamic.setdefault((parent, child), []).append((t_ns, matrix))

    def frames(self) -> set[str]:
        return {f for edge in (*self.static, *self.dynamic) for f in edge}

    def lookup(self, target: str, source: str, t_ns: int) -> np.ndarray | None:
        """target_T_source (4, 4) at ``t_ns`` (a dynamic transform: the latest at or before it, else its first),
        or None when no chain of transforms joins the two frames."""
        if target == source:
            return np.eye(4)
        links: dict[str, list[tuple[str, tuple[str, str], bool]]] = {}
        for edge in (*self.static, *self.dynamic):
            parent, child = edge
            links.setdefault(parent, []).append((child, edge, False))
            links.setdefault(child, []).append((parent, edge, True))
        previous: dict[str, tuple[str, tuple[str, str], bool]] = {}
        queue, seen = [target], {target}
        while queue and source not in seen:
            frame = queue.pop(0)
            for neighbour, edge, inverted in links.get(frame, []):
                if neighbour not in seen:
                    seen.add(neighbour)
                    previous[neighbour] = (frame, edge, inverted)
                    queue.append(neighbour)
        if source not in seen:
            return None
        matrix, frame = np.eye(4), source
        while frame != target:
            parent_frame, edge, inverted = previous[frame]
            step = self._edge(edge, t_ns)
            matrix = (np.linalg.inv(step) if inverted else step) @ matrix
            frame = parent_frame
        return matrix

    def _edge(self, edge: tuple[str, str], t_ns: int) -> np.ndarray:
        if edge in self.static:
            return self.static[edge]
        series = self.dynamic[edge]
        times = [t for t, _ in series]
        i = int(np.searchsorted(times, t_ns, side="right")) - 1
        return series[max(i, 0)][1]


@dataclass
class _Streams:
    """Pass 1 over a bag: everything but the clouds' points."""

    odometry: _Series            # x, y, yaw, vx, vy, wz
    joints: _Series              # position (12), velocity (12), load (12)
    battery: _Series             # current, voltage
    commands: _Series            # vx, vy, wz
    cloud_stamps: np.ndarray     # (C,) int64 ns, in bag order
    cloud_frames: list[str]      # (C,) the clouds' frame ids
    transforms: TransformTree


def _read_streams(bag: Bag, topics: dict[str, str | None], options: ImportOptions) -> _Streams:
    role_of = {name: role for role, name in topics.items() if name is not None}
    columns: dict[str, tuple[list, list]] = {role: ([], []) for role in ("odometry", "joints", "battery", "cmd_vel")}
    cloud_stamps, cloud_frames = [], []
    transforms = TransformTree()
    joint_orders: dict[tuple[str, ...], np.ndarray] = {}
    for topic, log_ns, msg in bag.messages(list(role_of)):
        role = role_of[topic]
        if role == "cloud":
            cloud_stamps.append(ros.stamp_ns(msg.header) or log_ns)
            cloud_frames.append(ros.frame_name(msg.header.frame_id))
        elif role in ("tf", "tf_static"):
            transforms.add(ros.tf_edges(msg), static=role == "tf_static")
        elif role == "odometry":
            columns[role][0].append(ros.stamp_ns(msg.header) or log_ns)
            columns[role][1].append(ros.odometry(msg, options.twist_frame))
        elif role == "joints":
            names = tuple(msg.name)
            if names not in joint_orders:
                where, absent = ros.joint_order(names)
                if absent:
                    raise BagError(str(bag.path), f"--topic joints={topic}",
                                   f"the joint states lack {', '.join(absent)} (their names: {', '.join(names)}); "
                                   f"expected Spot's 12 leg joints named fl.hx or front_left_hip_x (with or "
                                   f"without a namespace prefix)")
                joint_orders[names] = where
            columns[role][0].append(ros.stamp_ns(msg.header) or log_ns)
            columns[role][1].append(ros.joint_arrays(msg, joint_orders[names]).reshape(-1))
        elif role == "battery":
            msgtype = bag.topics[topic].msgtype
            columns[role][0].append(ros.battery_stamp_ns(msg, msgtype) or log_ns)
            columns[role][1].append(ros.battery(msg, msgtype))
        elif role == "cmd_vel":
            stamped = hasattr(msg, "header")
            # When the command was given: a TwistStamped's stamp, else the time the bag received it.
            columns[role][0].append((ros.stamp_ns(msg.header) if stamped else 0) or log_ns)
            columns[role][1].append(ros.twist(msg.twist if stamped else msg))
    widths = {"odometry": 6, "joints": 36, "battery": 2, "cmd_vel": 3}
    series = {role: _Series.of(*columns[role], widths[role]) for role in columns}
    return _Streams(series["odometry"], series["joints"], series["battery"], series["cmd_vel"],
                    np.asarray(cloud_stamps, np.int64), cloud_frames, transforms)


# --- ticks --------------------------------------------------------------------------------------------------------

@dataclass
class _Tick:
    time_ns: int
    odometry: int                 # row of the odometry series
    joints: int
    battery: int
    command: tuple[float, float, float] | None
    cloud: int                    # rank of its cloud among the clouds sorted by stamp; -1: none yet


def _ticks(streams: _Streams, rate_hz: float, command_expiry_s: float) -> tuple[list[_Tick], dict[str, int]]:
    """The control ticks (see the module docstring) and the odometry messages left out, by reason."""
    period_ns = int(round(NS / rate_hz))
    cloud_times = np.sort(streams.cloud_stamps, kind="stable")
    left_out = {"joints_stale": 0, "battery_stale": 0}
    ticks: list[_Tick] = []
    last_ns = None
    odometry = streams.odometry
    for row, t_ns in enumerate(odometry.times.tolist()):
        if last_ns is not None and t_ns - last_ns < TICK_SPACING * period_ns:
            continue
        last_ns = t_ns
        j = streams.joints.latest(t_ns)
        if j < 0 or t_ns - streams.joints.times[j] > JOINT_MAX_AGE_S * NS:
            left_out["joints_stale"] += 1
            continue
        b = streams.battery.latest(t_ns)
        if b < 0 or t_ns - streams.battery.times[b] > BATTERY_MAX_AGE_S * NS:
            left_out["battery_stale"] += 1
            continue
        command = None
        c = streams.commands.latest(t_ns + period_ns - 1)        # received before the next tick
        if c >= 0 and t_ns - streams.commands.times[c] <= command_expiry_s * NS:
            command = tuple(float(v) for v in streams.commands.values[c])
        cloud = int(np.searchsorted(cloud_times, t_ns, side="right")) - 1
        ticks.append(_Tick(t_ns, row, j, b, command, cloud))
    return ticks, left_out


def _state(streams: _Streams, tick: _Tick) -> RobotState:
    x, y, yaw, vx, vy, wz = streams.odometry.values[tick.odometry]
    joints = streams.joints.values[tick.joints].reshape(3, -1)
    current, voltage = streams.battery.values[tick.battery]
    return RobotState(time_s=tick.time_ns / NS, x=x, y=y, yaw=yaw, vx=vx, vy=vy, wz=wz,
                      joint_position=joints[0], joint_velocity=joints[1], joint_load=joints[2],
                      foot_contact=np.zeros(4, bool), battery_current_a=current, battery_voltage_v=voltage)


def _body_frame(options: ImportOptions, frames: set[str]) -> str:
    if options.body_frame:
        return ros.frame_name(options.body_frame)
    if "body" in frames:
        return "body"
    namespaced = sorted(f for f in frames if f.endswith("/body"))
    return namespaced[0] if len(namespaced) == 1 else "body"


def _check_cloud_frames(bag: Bag, streams: _Streams, options: ImportOptions, body: str) -> None:
    """Every cloud frame must reach the body frame through tf (unless --lidar-mount gives the mount): checked before
    anything is written."""
    if options.lidar_mount is not None:
        return
    for frame in sorted(set(streams.cloud_frames)):
        if streams.transforms.lookup(body, frame, int(streams.cloud_stamps[0])) is None:
            frames = ", ".join(sorted(streams.transforms.frames())) or "none"
            raise BagError(str(bag.path), "--lidar-mount",
                           f"no transform from the clouds' frame {frame!r} to the body frame {body!r} in the bag's "
                           f"/tf and /tf_static (their frames: {frames}); give the LiDAR's mount with --lidar-mount "
                           f"X Y Z ROLL PITCH YAW (or the body's frame with --body-frame)")


def import_bag(bag: Bag, topics: dict[str, str | None], log_path: str | Path, config: Config,
               options: ImportOptions, progress: Callable[[str], None] | None = None) -> ImportResult:
    """Import one open bag (its topics from ``resolve_topics``) into the raw log ``log_path``, atomically."""
    from spot_vapor.core.atomic import atomic_path
    from spot_vapor.datasets.rawlog import LogTick, RawLogWriter
    from spot_vapor.perception.costmaps import scan_cost_maps

    say = progress or (lambda message: None)
    rate_hz = float(options.rate_hz or config.control.rate_hz)
    streams = _read_streams(bag, topics, options)
    ticks, left_out = _ticks(streams, rate_hz, config.control.command_duration_s)
    if not ticks:
        raise BagError(str(bag.path), "", f"no control tick: {len(streams.odometry.times)} odometry messages, "
                                          f"{len(streams.joints.times)} joint states, {len(streams.battery.times)} "
                                          f"battery readings, none in time with the others ({left_out})")
    if not len(streams.cloud_stamps):
        raise BagError(str(bag.path), f"--topic cloud={topics['cloud']}", "the cloud topic holds no message")
    body = _body_frame(options, streams.transforms.frames())
    _check_cloud_frames(bag, streams, options, body)
    mount = None if options.lidar_mount is None else ros.euler_pose_matrix(*options.lidar_mount)
    by_stamp = np.argsort(streams.cloud_stamps, kind="stable")
    rank_of = np.empty(len(by_stamp), np.int64)
    rank_of[by_stamp] = np.arange(len(by_stamp))
    needed = {t.cloud for t in ticks if t.cloud >= 0}

    info = {"imported_from": str(bag.path), "bag_format": bag.format, "topics": topics, "rate_hz": rate_hz,
            "lidar_mount": list(options.lidar_mount) if options.lidar_mount is not None else None,
            "body_frame": body, "twist_frame": options.twist_frame, "bag_cut": bag.cut,
            "command": "cmd_vel" if topics["cmd_vel"] else "unknown (the bag has no cmd_vel)"}
    maps: dict[int, tuple] = {}
    written = 0
    with atomic_path(log_path) as tmp:
        writer = RawLogWriter(tmp, source="real", config=to_dict(config), perception=to_dict(config.perception),
                              info=info)
        try:
            def write_ready() -> None:
                nonlocal written
                while written < len(ticks) and (ticks[written].cloud < 0 or ticks[written].cloud in maps):
                    tick = ticks[written]
                    state = _state(streams, tick)
                    if tick.cloud < 0:
                        writer.append(LogTick(state=state, command=tick.command))
                    else:
                        cost, scan_time_s = maps[tick.cloud]
                        writer.append(LogTick(state=state, command=tick.command, intensity_map=cost.intensity,
                                              height_map=cost.height, intensity_valid=cost.intensity_valid,
                                              scan_time_s=scan_time_s))
                        for rank in [r for r in maps if r < tick.cloud]:
                            del maps[rank]
                    written += 1

            write_ready()
            for index, (_, _, msg) in enumerate(bag.messages([topics["cloud"]])):
                if index >= len(rank_of):
                    raise BagError(str(bag.path), "", "the bag changed while it was read")
                rank = int(rank_of[index])
                if rank in needed:
                    stamp = int(streams.cloud_stamps[index])
                    maps[rank] = (scan_cost_maps(_body_scan(bag, topics["cloud"], msg, stamp, streams, mount, body,
                                                            options), config.perception), stamp / NS)
                write_ready()
            if written < len(ticks):
                raise BagError(str(bag.path), "", "the bag changed while it was read")
        except BaseException:
            writer.abandon()
            raise
        duration_s = (ticks[-1].time_ns - ticks[0].time_ns) / NS
        writer.close({"reason": "bag cut" if bag.cut else "bag end", "bag_cut": bag.cut, "left_out": left_out,
                      "clouds": len(needed), "duration_s": duration_s})
    if bag.cut:
        say(f"{bag.path}: the bag is cut: {bag.cut}. Imported its complete part: {len(ticks)} ticks, "
            f"{duration_s:.1f} s")
    return ImportResult(bag=str(bag.path), log=str(log_path), format=bag.format, ticks=len(ticks),
                        duration_s=duration_s, clouds=len(needed), left_out=left_out,
                        commands=topics["cmd_vel"] is not None, cut=bag.cut)


def _body_scan(bag: Bag, topic: str, msg, stamp_ns: int, streams: _Streams, mount: np.ndarray | None, body: str,
               options: ImportOptions) -> Scan:
    """The cloud as a Scan in the body frame (points float32; the transform applied in float64)."""
    try:
        points = ros.cloud_points(msg)
    except ValueError as exc:
        raise BagError(str(bag.path), f"{topic} at {stamp_ns / NS:.3f} s", str(exc)) from None
    body_T_sensor = mount if mount is not None else \
        streams.transforms.lookup(body, ros.frame_name(msg.header.frame_id), stamp_ns)
    if body_T_sensor is None:
        raise BagError(str(bag.path), f"{topic} at {stamp_ns / NS:.3f} s",
                       f"no transform from {msg.header.frame_id!r} to {body!r}: give --lidar-mount")
    xyz = points[:, :3].astype(np.float64) @ body_T_sensor[:3, :3].T + body_T_sensor[:3, 3]
    points[:, :3] = xyz
    return Scan(points=points, time_s=stamp_ns / NS, source=f"bag {topic}",
                azimuth_step_deg=options.azimuth_step_deg)


def import_bags(bag_paths: list[str | Path], out_dir: str | Path, config: Config, options: ImportOptions,
                progress: Callable[[str], None] | None = None) -> list[ImportResult]:
    """Import each bag into ``out_dir/<name>.vlog``. Every bag is opened and its topics resolved before any log is
    written, so a missing topic or a bag that cannot be read stops the import before it starts."""
    say = progress or (lambda message: None)
    names: dict[str, str] = {}
    for path in bag_paths:
        name = log_name(path)
        if name in names:
            raise ConfigError(str(path), "", f"gives the same log name {name} as {names[name]}: import it into "
                                             f"another --out")
        names[name] = str(path)
    bags: list[tuple[Bag, dict[str, str | None]]] = []
    try:
        for path in bag_paths:
            bag = open_bag(path)
            bags.append((bag, resolve_topics(bag, options)))
        results = []
        for bag, topics in bags:
            say(f"importing {bag.path} ({bag.format}): " + ", ".join(f"{r} {t}" for r, t in topics.items() if t))
            result = import_bag(bag, topics, Path(out_dir) / log_name(bag.path), config, options, progress)
            say(f"  -> {result.log}: {result.ticks} ticks over {result.duration_s:.1f} s, {result.clouds} clouds"
                + ("" if result.commands else ", no commands (NaN)"))
            results.append(result)
        return results
    finally:
        for bag, _ in bags:
            bag.close()
