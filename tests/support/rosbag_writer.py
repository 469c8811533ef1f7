"""Bags of simulated driving, written with rosbags the way spot_ros / spot_ros2 and the velodyne driver record them.

``write_bag(path, drive, style)``: ``drive`` is what a `spot-vapor collect` run saw (``Drive``: each tick's
RobotState and command, each scan in the body frame); ``style`` says how the robot's driver named things:

- "spot_ros" (ROS 1): /spot/odometry, /joint_states with front_left_hip_x names, /spot/status/battery_states
  (spot_msgs/BatteryStateArray), /spot/cmd_vel, /velodyne_points in frame velodyne, the mount in /tf_static;
- "spot_ros2": /odometry, /joint_states with the SDK's fl.hx names, /status/battery_states (sensor_msgs/
  BatteryState), /cmd_vel, /velodyne_points in frame velodyne, and no tf (the import gets --lidar-mount);
- "spot_ros2_namespaced": everything under /opal (joints opal/front_left_hip_x, frames opal/body), the cloud on
  /lidar/points (the import renames it), the mount as a chain of two static transforms.

The odometry's twist is the SDK's velocity_of_body_in_odom, as both drivers publish it. The LiDAR mount is a pure
lift by MOUNT_Z_M (the simulator's), so moving the points into the sensor frame and back changes only their z by an
ulp, never the cell a point falls in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spot_vapor.core.types import JOINT_NAMES
from spot_vapor.datasets.ros_messages import SPOT_ROS_JOINT_NAMES

MOUNT_Z_M = 0.2
NS = 1_000_000_000
SPOT_MSGS_BATTERY = """std_msgs/Header header
string identifier
float64 charge_percentage
builtin_interfaces/Duration estimated_runtime
float64 current
float64 voltage
float64[] temperatures
uint8 status
"""
SPOT_MSGS_BATTERY_ARRAY = "spot_msgs/BatteryState[] battery_states\n"
TF_MESSAGE = "geometry_msgs/TransformStamped[] transforms\n"      # not in rosbags' ROS 1 store
_FRIENDLY = {sdk: friendly for friendly, sdk in SPOT_ROS_JOINT_NAMES.items()}


@dataclass
class Drive:
    """Ticks of a drive: states (RobotState), commands ((vx, vy, wz) or None), and the scans (Scan, body frame)."""

    states: list = field(default_factory=list)
    commands: list = field(default_factory=list)
    scans: list = field(default_factory=list)


def typestore(ros1: bool):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = dict(get_types_from_msg(SPOT_MSGS_BATTERY, "spot_msgs/msg/BatteryState"))
    types.update(get_types_from_msg(SPOT_MSGS_BATTERY_ARRAY, "spot_msgs/msg/BatteryStateArray"))
    if ros1:
        types.update(get_types_from_msg(TF_MESSAGE, "tf2_msgs/msg/TFMessage"))
    store.register(types)
    return store


class _Messages:
    """Message builders over one typestore (ROS 1 headers have a seq, ROS 2's do not)."""

    def __init__(self, store, ros1: bool):
        self.store, self.ros1, self.t = store, ros1, store.types

    def header(self, stamp_ns: int, frame: str):
        stamp = self.t["builtin_interfaces/msg/Time"](sec=stamp_ns // NS, nanosec=stamp_ns % NS)
        if self.ros1:
            return self.t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return self.t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def vector(self, x=0.0, y=0.0, z=0.0):
        return self.t["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def quaternion_yaw(self, yaw: float):
        return self.t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    def odometry(self, state, stamp_ns: int, prefix: str):
        t = self.t
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        pose = t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=state.x, y=state.y, z=0.0),
                                           orientation=self.quaternion_yaw(state.yaw))
        twist = t["geometry_msgs/msg/Twist"](linear=self.vector(c * state.vx - s * state.vy,
                                                                s * state.vx + c * state.vy),
                                             angular=self.vector(z=state.wz))
        return t["nav_msgs/msg/Odometry"](
            header=self.header(stamp_ns, prefix + "odom"), child_frame_id=prefix + "body",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))

    def joints(self, state, stamp_ns: int, names: list[str]):
        return self.t["sensor_msgs/msg/JointState"](
            header=self.header(stamp_ns, ""), name=names, position=np.asarray(state.joint_position, float),
            velocity=np.asarray(state.joint_velocity, float), effort=np.asarray(state.joint_load, float))

    def battery_array(self, state, stamp_ns: int):
        t = self.t
        battery = t["spot_msgs/msg/BatteryState"](
            header=self.header(stamp_ns, ""), identifier="battery", charge_percentage=80.0,
            estimated_runtime=t["builtin_interfaces/msg/Duration"](sec=3600, nanosec=0),
            current=-state.battery_current_a, voltage=state.battery_voltage_v, temperatures=np.full(4, 30.0),
            status=2)
        return t["spot_msgs/msg/BatteryStateArray"](battery_states=[battery])

    def battery(self, state, stamp_ns: int):
        return self.t["sensor_msgs/msg/BatteryState"](
            header=self.header(stamp_ns, ""), voltage=state.battery_voltage_v, temperature=30.0,
            current=-state.battery_current_a, charge=math.nan, capacity=math.nan, design_capacity=math.nan,
            percentage=0.8, power_supply_status=2, power_supply_health=1, power_supply_technology=3, present=True,
            cell_voltage=np.zeros(0, np.float32), cell_temperature=np.zeros(0, np.float32), location="",
            serial_number="")

    def twist(self, command):
        vx, vy, wz = command
        return self.t["geometry_msgs/msg/Twist"](linear=self.vector(vx, vy), angular=self.vector(z=wz))

    def cloud(self, scan, stamp_ns: int, frame: str, intensity: bool = True):
        """A velodyne-driver-like cloud: x, y, z, intensity (float32) and ring (uint16), 32-byte points, in the
        sensor frame (the body points lowered by the mount)."""
        t = self.t
        names = ["x", "y", "z", "intensity", "ring"] if intensity else ["x", "y", "z", "ring"]
        formats = {"x": "<f4", "y": "<f4", "z": "<f4", "intensity": "<f4", "ring": "<u2"}
        offsets = {"x": 0, "y": 4, "z": 8, "intensity": 12, "ring": 16}
        codes = {"<f4": 7, "<u2": 4}
        dtype = np.dtype({"names": names, "formats": [formats[n] for n in names],
                          "offsets": [offsets[n] for n in names], "itemsize": 32})
        points = np.zeros(len(scan.points), dtype)
        points["x"], points["y"] = scan.points[:, 0], scan.points[:, 1]
        points["z"] = (scan.points[:, 2].astype(np.float64) - MOUNT_Z_M).astype(np.float32)
        if intensity:
            points["intensity"] = scan.points[:, 3]
        fields = [t["sensor_msgs/msg/PointField"](name=n, offset=offsets[n], datatype=codes[formats[n]], count=1)
                  for n in names]
        return t["sensor_msgs/msg/PointCloud2"](
            header=self.header(stamp_ns, frame), height=1, width=len(points), fields=fields, is_bigendian=False,
            point_step=32, row_step=32 * len(points), data=np.frombuffer(points.tobytes(), np.uint8),
            is_dense=True)

    def static_tf(self, chain: list[tuple[str, str, float]], stamp_ns: int):
        t = self.t
        transforms = [t["geometry_msgs/msg/TransformStamped"](
            header=self.header(stamp_ns, parent), child_frame_id=child,
            transform=t["geometry_msgs/msg/Transform"](translation=self.vector(z=lift),
                                                       rotation=self.quaternion_yaw(0.0)))
            for parent, child, lift in chain]
        return t["tf2_msgs/msg/TFMessage"](transforms=transforms)


STYLES = {
    # style: ROS 1?, topic names, joint naming, battery type, cloud frame, tf chain (parent, child, lift)
    "spot_ros": dict(ros1=True, odometry="/spot/odometry", joints="/joint_states",
                     battery="/spot/status/battery_states", cmd_vel="/spot/cmd_vel", cloud="/velodyne_points",
                     joint_names=[_FRIENDLY[n] for n in JOINT_NAMES], battery_array=True, prefix="",
                     frame="velodyne", chain=[("body", "velodyne", MOUNT_Z_M)]),
    "spot_ros2": dict(ros1=False, odometry="/odometry", joints="/joint_states", battery="/status/battery_states",
                      cmd_vel="/cmd_vel", cloud="/velodyne_points", joint_names=list(JOINT_NAMES),
                      battery_array=False, prefix="", frame="velodyne", chain=[]),
    "spot_ros2_namespaced": dict(ros1=False, odometry="/opal/odometry", joints="/opal/joint_states",
                                 battery="/opal/status/battery_states", cmd_vel="/opal/cmd_vel",
                                 cloud="/lidar/points", joint_names=[f"opal/{_FRIENDLY[n]}" for n in JOINT_NAMES],
                                 battery_array=True, prefix="opal/", frame="opal/velodyne",
                                 chain=[("opal/body", "opal/velodyne_base_link", 0.05),
                                        ("opal/velodyne_base_link", "opal/velodyne", MOUNT_Z_M - 0.05)]),
}


def stamp(time_s: float) -> int:
    return int(round(time_s * NS))


def write_bag(path: Path, drive: Drive, style: str, storage: str = "sqlite3", intensity: bool = True) -> Path:
    """Write ``drive`` as a bag at ``path`` (a .bag file for ROS 1, a folder for ROS 2 with ``storage`` "sqlite3"
    or "mcap"). Every message's log time is its stamp; cmd_vel's is its tick's."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin, Writer as Writer2

    s = STYLES[style]
    store = typestore(s["ros1"])
    m = _Messages(store, s["ros1"])
    serialize = store.serialize_ros1 if s["ros1"] else store.serialize_cdr
    if s["ros1"]:
        writer = Writer1(path)
    else:
        writer = Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP if storage == "mcap"
                         else StoragePlugin.SQLITE3)
    battery_type = "spot_msgs/msg/BatteryStateArray" if s["battery_array"] else "sensor_msgs/msg/BatteryState"
    with writer:
        def connection(topic, msgtype):
            return writer.add_connection(topic, msgtype, typestore=store)

        c_odom = connection(s["odometry"], "nav_msgs/msg/Odometry")
        c_joints = connection(s["joints"], "sensor_msgs/msg/JointState")
        c_battery = connection(s["battery"], battery_type)
        c_cmd = connection(s["cmd_vel"], "geometry_msgs/msg/Twist")
        c_cloud = connection(s["cloud"], "sensor_msgs/msg/PointCloud2")
        messages = []       # (log time, connection, message, type)
        if s["chain"]:
            c_tf = connection("/tf_static", "tf2_msgs/msg/TFMessage")
            first = stamp(drive.states[0].time_s)
            messages.append((first, c_tf, m.static_tf(s["chain"], first), "tf2_msgs/msg/TFMessage"))
        for state, command in zip(drive.states, drive.commands):
            t = stamp(state.time_s)
            messages.append((t, c_odom, m.odometry(state, t, s["prefix"]), "nav_msgs/msg/Odometry"))
            messages.append((t, c_joints, m.joints(state, t, s["joint_names"]), "sensor_msgs/msg/JointState"))
            messages.append((t, c_battery, (m.battery_array if s["battery_array"] else m.battery)(state, t),
                             battery_type))
            if command is not None:
                messages.append((t, c_cmd, m.twist(command), "geometry_msgs/msg/Twist"))
        for scan in drive.scans:
            t = stamp(scan.time_s)
            messages.append((t, c_cloud, m.cloud(scan, t, s["frame"], intensity), "sensor_msgs/msg/PointCloud2"))
        for t, conn, msg, msgtype in sorted(messages, key=lambda item: item[0]):
            writer.write(conn, t, serialize(msg, msgtype))
    return path
