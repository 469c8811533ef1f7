"""Spot API protos -> HAL types: ``robot_state_to_hal`` (RobotState) and ``cloud_to_body_points`` (point-cloud
service, xyz only -> (N, 4) with intensity NaN), ``se3_matrix`` (4x4 from a bosdyn SE3Pose).

Units and conventions (see core/types.py): joints in JOINT_NAMES order by NAME (a joint the robot does not report
is NaN, which the safety layer treats as bad data); battery current sign flipped to positive-when-discharging; pose
and velocity from the transforms snapshot's odom frame; body velocity = R(yaw)^T * velocity_of_body_in_odom.
"""

from __future__ import annotations

import math

import numpy as np
from bosdyn.api import point_cloud_pb2, robot_state_pb2
from bosdyn.client.frame_helpers import BODY_FRAME_NAME, ODOM_FRAME_NAME, get_a_tform_b

from spot_vapor.core.types import JOINT_NAMES, NUM_JOINTS, RobotState

_JOINT_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}


def yaw_of(rot) -> float:
    """Yaw (rad) of a bosdyn Quat (w, x, y, z)."""
    return math.atan2(2.0 * (rot.w * rot.z + rot.x * rot.y), 1.0 - 2.0 * (rot.y * rot.y + rot.z * rot.z))


def se3_matrix(pose) -> np.ndarray:
    """(4, 4) homogeneous matrix of a bosdyn math_helpers.SE3Pose."""
    return np.asarray(pose.to_matrix(), dtype=np.float64)


def robot_state_to_hal(proto, robot_to_local_s: float) -> RobotState:
    """Convert a bosdyn.api.RobotState. ``robot_to_local_s`` is added to robot timestamps (minus the clock skew)."""
    ks = proto.kinematic_state
    odom_t_body = get_a_tform_b(ks.transforms_snapshot, ODOM_FRAME_NAME, BODY_FRAME_NAME)
    if odom_t_body is None:
        x = y = yaw = float("nan")
    else:
        x, y, yaw = odom_t_body.x, odom_t_body.y, yaw_of(odom_t_body.rot)
    v = ks.velocity_of_body_in_odom
    c, s = (math.cos(yaw), math.sin(yaw)) if math.isfinite(yaw) else (float("nan"), float("nan"))
    vx = c * v.linear.x + s * v.linear.y
    vy = -s * v.linear.x + c * v.linear.y
    position = np.full(NUM_JOINTS, np.nan)
    velocity = np.full(NUM_JOINTS, np.nan)
    load = np.full(NUM_JOINTS, np.nan)
    for joint in ks.joint_states:
        i = _JOINT_INDEX.get(joint.name)
        if i is not None:
            position[i], velocity[i], load[i] = joint.position.value, joint.velocity.value, joint.load.value
    contacts = np.array([f.contact == robot_state_pb2.FootState.CONTACT_MADE for f in proto.foot_state[:4]], bool)
    if len(contacts) < 4:
        contacts = np.concatenate([contacts, np.zeros(4 - len(contacts), bool)])
    if proto.battery_states:
        current = -float(sum(b.current.value for b in proto.battery_states))
        voltage = float(np.mean([b.voltage.value for b in proto.battery_states]))
    else:
        current = voltage = float("nan")
    stamp = ks.acquisition_timestamp.seconds + ks.acquisition_timestamp.nanos * 1e-9
    powered = proto.power_state.motor_power_state == robot_state_pb2.PowerState.MOTOR_POWER_STATE_ON
    estopped = any(e.state == robot_state_pb2.EStopState.STATE_ESTOPPED for e in proto.estop_states)
    return RobotState(time_s=stamp + robot_to_local_s, x=x, y=y, yaw=yaw, vx=vx, vy=vy, wz=v.angular.z,
                      joint_position=position, joint_velocity=velocity, joint_load=load, foot_contact=contacts,
                      battery_current_a=current, battery_voltage_v=voltage, powered=powered, estopped=estopped)


def cloud_to_body_points(cloud) -> np.ndarray:
    """(N, 4) float32 body-frame xyz + NaN intensity from a bosdyn.api.PointCloud (ENCODING_XYZ_32F)."""
    if cloud.encoding != point_cloud_pb2.PointCloud.ENCODING_XYZ_32F:
        raise ValueError(f"unsupported point-cloud encoding {cloud.encoding}")
    xyz = np.frombuffer(cloud.data, dtype=np.float32).reshape(-1, 3).astype(np.float64)
    body_t_sensor = get_a_tform_b(cloud.source.transforms_snapshot, BODY_FRAME_NAME, cloud.source.frame_name_sensor)
    if body_t_sensor is not None:
        m = se3_matrix(body_t_sensor)
        xyz = xyz @ m[:3, :3].T + m[:3, 3]
    out = np.full((len(xyz), 4), np.nan, np.float32)
    out[:, :3] = xyz
    return out
