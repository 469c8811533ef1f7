"""ROS messages of a Spot's driving -> plain numbers in this project's units, frames and joint order.

Each function takes a message as rosbags decodes it (ROS 1 and ROS 2 messages have the same fields by name) and
returns floats or numpy arrays: SI units, body frame x forward, y left, z up, joints in the SDK's order
(driver.types.JOINT_NAMES), battery current positive when discharging (RobotState's conventions).
"""

from __future__ import annotations

import math

import numpy as np

from spot_vapor.core.types import JOINT_NAMES, NUM_JOINTS

# spot_ros / spot_ros2 name the SDK's joints after the URDF: fl.hx is front_left_hip_x, hl.kn rear_left_knee.
_LEG_NAMES = {"fl": "front_left", "fr": "front_right", "hl": "rear_left", "hr": "rear_right"}
_JOINT_PART_NAMES = {"hx": "hip_x", "hy": "hip_y", "kn": "knee"}
SPOT_ROS_JOINT_NAMES = {f"{_LEG_NAMES[leg]}_{_JOINT_PART_NAMES[part]}": f"{leg}.{part}"
                        for leg, part in (name.split(".") for name in JOINT_NAMES)}
_JOINT_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}

# sensor_msgs/PointField datatypes -> numpy
_POINT_FIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}

TWIST_FRAMES = ("odom", "body")


def stamp_ns(header) -> int:
    """A std_msgs/Header's stamp in ns (0 when unset)."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def sdk_joint_name(name: str) -> str | None:
    """The SDK's name (``fl.hx``) of a joint named in the SDK's form or spot_ros's (``front_left_hip_x``), with or
    without a namespace prefix (``spot/front_left_hip_x``); None for another joint (the arm's, say)."""
    base = name.rsplit("/", 1)[-1]
    if base in _JOINT_INDEX:
        return base
    return SPOT_ROS_JOINT_NAMES.get(base)


def joint_order(names) -> tuple[np.ndarray, list[str]]:
    """For a JointState's ``name`` list: (index (12,) int, the message's position of each SDK joint, -1 where it is
    absent; the SDK names of the absent ones)."""
    where = np.full(NUM_JOINTS, -1, dtype=np.int64)
    for position, name in enumerate(names):
        sdk = sdk_joint_name(name)
        if sdk is not None:
            where[_JOINT_INDEX[sdk]] = position
    return where, [JOINT_NAMES[i] for i in np.flatnonzero(where < 0)]


def joint_arrays(msg, where: np.ndarray) -> np.ndarray:
    """(3, 12) float64 position (rad), velocity (rad/s), load (N·m, the message's effort) in the SDK's order, from a
    sensor_msgs/JointState and its ``joint_order`` index. An empty velocity or effort list gives NaN."""
    out = np.full((3, NUM_JOINTS), np.nan)
    for row, values in enumerate((msg.position, msg.velocity, msg.effort)):
        values = np.asarray(values, dtype=np.float64)
        if len(values) == len(msg.name):
            out[row] = values[where]
    return out


def odometry(msg, twist_frame: str) -> tuple[float, float, float, float, float, float]:
    """(x, y (m), yaw (rad), vx, vy (m/s, body frame), wz (rad/s)) of a nav_msgs/Odometry.

    ``twist_frame``: where the message's twist is expressed. "odom": spot_ros and spot_ros2 publish the SDK's
    velocity_of_body_in_odom, rotated here into the body frame by the pose's yaw. "body": the ROS convention (the
    twist in ``child_frame_id``)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    vx, vy = float(lin.x), float(lin.y)
    if twist_frame == "odom":
        c, s = math.cos(yaw), math.sin(yaw)
        vx, vy = c * vx + s * vy, -s * vx + c * vy
    return float(p.x), float(p.y), yaw, vx, vy, float(ang.z)


def battery(msg, msgtype: str) -> tuple[float, float]:
    """(current (A, positive when discharging), voltage (V)) of a sensor_msgs/BatteryState or a spot_msgs
    BatteryStateArray. Both carry the current negative when discharging (sensor_msgs by its definition, spot_msgs as
    the SDK reports it); several batteries: the currents add up, the voltage is their mean. None: NaN."""
    if msgtype.endswith("BatteryStateArray"):
        states = list(msg.battery_states)
        if not states:
            return math.nan, math.nan
        return -float(sum(b.current for b in states)), float(np.mean([b.voltage for b in states]))
    return -float(msg.current), float(msg.voltage)


def battery_stamp_ns(msg, msgtype: str) -> int:
    """The battery reading's stamp in ns (0 when unset): a BatteryStateArray has no header of its own, its first
    battery's stands for it."""
    if msgtype.endswith("BatteryStateArray"):
        states = list(msg.battery_states)
        return stamp_ns(states[0].header) if states else 0
    return stamp_ns(msg.header)


def twist(msg) -> tuple[float, float, float]:
    """(vx, vy (m/s), wz (rad/s)) of a geometry_msgs/Twist (the body-frame velocity command)."""
    return float(msg.linear.x), float(msg.linear.y), float(msg.angular.z)


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """(3, 3) rotation of a quaternion (normalised first)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n > 0:
        raise ValueError("zero quaternion")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose_matrix(translation, rotation: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform from a translation (3,) and a rotation (3, 3)."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def euler_pose_matrix(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(4, 4) transform of a pose given as x, y, z (m) and roll, pitch, yaw (rad; R = Rz(yaw) Ry(pitch) Rx(roll))."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), \
        math.sin(yaw)
    rotation = np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                         [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                         [-sp, cp * sr, cp * cr]])
    return pose_matrix((x, y, z), rotation)


def frame_name(name: str) -> str:
    """A tf frame id without ROS 1's leading slash."""
    return name.lstrip("/")


def tf_edges(msg) -> list[tuple[str, str, int, np.ndarray]]:
    """(parent frame, child frame, stamp ns, (4, 4) parent_T_child) of each transform in a tf2_msgs/TFMessage."""
    edges = []
    for t in msg.transforms:
        tr, rot = t.transform.translation, t.transform.rotation
        matrix = pose_matrix((tr.x, tr.y, tr.z), quaternion_matrix(rot.x, rot.y, rot.z, rot.w))
        edges.append((frame_name(t.header.frame_id), frame_name(t.child_frame_id), stamp_ns(t.header), matrix))
    return edges


def cloud_points(msg) -> np.ndarray:
    """(N, 4) float32 x, y, z (m, the cloud's own frame) and intensity of a sensor_msgs/PointCloud2; intensity NaN
    when the cloud has no ``intensity`` field. Raises ValueError for a cloud without x, y, z or shorter than its
    size says."""
    fields = {f.name: f for f in msg.fields}
    missing = [name for name in ("x", "y", "z") if name not in fields]
    if missing:
        raise ValueError(f"the point cloud has no {', '.join(missing)} field (fields: {', '.join(fields) or 'none'})")
    order = ">" if msg.is_bigendian else "<"
    wanted = [name for name in ("x", "y", "z", "intensity") if name in fields]
    for name in wanted:
        if fields[name].datatype not in _POINT_FIELD_TYPES:
            raise ValueError(f"point field {name!r} has an unknown datatype {fields[name].datatype}")
    dtype = np.dtype({"names": wanted, "formats": [order + _POINT_FIELD_TYPES[fields[n].datatype] for n in wanted],
                      "offsets": [fields[n].offset for n in wanted], "itemsize": int(msg.point_step)})
    height, width, row_step = int(msg.height), int(msg.width), int(msg.row_step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if data.size < height * row_step or row_step < width * msg.point_step:
        raise ValueError(f"the point cloud holds {data.size} bytes, its {height} x {width} points need "
                         f"{height * row_step}")
    rows = data[:height * row_step].reshape(height, row_step)[:, :width * msg.point_step]
    points = np.ascontiguousarray(rows).view(dtype).reshape(-1)
    out = np.full((points.size, 4), np.nan, dtype=np.float32)
    for column, name in enumerate(wanted):
        out[:, column] = points[name]
    return out
