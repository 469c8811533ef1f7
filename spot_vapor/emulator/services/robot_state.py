"""RobotState: the simulator's proprioception as a Spot ``RobotState`` proto; hardware configuration, link models
and metrics.

Conversions (HAL -> Spot API):
- joints in JOINT_NAMES order (fl.hx ... hr.kn), position / velocity / load;
- foot contacts as FootState CONTACT_MADE / CONTACT_LOST in leg order fl, fr, hl, hr;
- battery current NEGATIVE when discharging (the SDK's sign), voltage, charge and runtime from the integrated
  current (emulator/motion.Battery);
- ``kinematic_state.transforms_snapshot`` as a Spot's (``fill_snapshot``): root "body"; "odom" and "vision"
  children of body holding body_tform_odom (the body's full 3-D pose, the ground at odom z = 0); "flat_body" (the
  body's position and yaw, gravity aligned) child of body; "gpe" (the ground plane below the body: origin on the
  ground, z along its normal, x along the body's heading) child of odom; body velocity as velocity_of_body_in_odom
  (odom frame).
Hardware configuration: the simulated Spot's URDF and its links; GetRobotLinkModel serves each link as an OBJ model.
Metrics: distance walked, time powered on, time moving, battery energy used.
"""

from __future__ import annotations

import math

from bosdyn.api import robot_state_pb2, robot_state_service_pb2_grpc
from bosdyn.client.math_helpers import Quat, SE3Pose

from spot_vapor.core.types import JOINT_NAMES
from spot_vapor.sim import spot_model
from spot_vapor.sim.body_pose import quaternion_to_zxy
from spot_vapor.emulator.link_models import link_models
from spot_vapor.emulator.services.common import InvalidRequest, rpc, set_duration, set_timestamp

SENSOR_FRAME = "sensor"


def _edge(snapshot, child: str, parent: str, pose: SE3Pose) -> None:
    edge = snapshot.child_to_parent_edge_map[child]
    edge.parent_frame_name = parent
    edge.parent_tform_child.CopyFrom(pose.to_proto())


def fill_snapshot(snapshot, body_pose, children=()) -> None:
    """A Spot-style frame tree for ``body_pose`` ((x, y, z), (qx, qy, qz, qw): the body in odom). ``children``:
    (name, SE3Pose body_tform_frame) of frames fixed on the body (sensors, cameras)."""
    (x, y, z), (qx, qy, qz, qw) = body_pose
    odom_t_body = SE3Pose(x, y, z, Quat(w=qw, x=qx, y=qy, z=qz))
    body_t_odom = odom_t_body.inverse()
    yaw = quaternion_to_zxy((qx, qy, qz, qw))[0]
    heading = Quat.from_yaw(yaw)
    body = snapshot.child_to_parent_edge_map["body"]
    body.parent_frame_name = ""
    body.parent_tform_child.rotation.w = 1.0
    for frame in ("odom", "vision"):
        _edge(snapshot, frame, "body", body_t_odom)
    _edge(snapshot, "flat_body", "body", body_t_odom * SE3Pose(x, y, z, heading))
    _edge(snapshot, "gpe", "odom", SE3Pose(x, y, 0.0, heading))
    for name, pose in children:
        _edge(snapshot, name, "body", pose)


def fill_robot_state(robot, proto) -> None:
    with robot.lock:
        state = robot.sim.read_state()
        body_pose = robot.sim.body_pose()
        motors_on, stop_level = robot.motors_on, robot.stop_level()
        battery_model = robot.battery
        charge = battery_model.charge_percentage
        runtime = battery_model.runtime_left_s(state.battery_current_a, state.battery_voltage_v)
    now = robot.robot_time()
    proto.power_state.motor_power_state = (robot_state_pb2.PowerState.MOTOR_POWER_STATE_ON if motors_on
                                           else robot_state_pb2.PowerState.MOTOR_POWER_STATE_OFF)
    proto.power_state.shore_power_state = robot_state_pb2.PowerState.SHORE_POWER_STATE_OFF
    proto.power_state.robot_power_state = robot_state_pb2.PowerState.ROBOT_POWER_STATE_ON
    proto.power_state.locomotion_charge_percentage.value = charge
    set_duration(proto.power_state.locomotion_estimated_runtime, runtime)
    set_timestamp(proto.power_state.timestamp, now)
    battery = proto.battery_states.add()
    battery.identifier = "emulated-battery"
    battery.current.value = -float(state.battery_current_a)
    battery.voltage.value = float(state.battery_voltage_v)
    battery.charge_percentage.value = charge
    set_duration(battery.estimated_runtime, runtime)
    battery.status = robot_state_pb2.BatteryState.STATUS_DISCHARGING
    set_timestamp(battery.timestamp, now)
    estop = proto.estop_states.add()
    estop.name = "software"
    estop.type = robot_state_pb2.EStopState.TYPE_SOFTWARE
    estop.state = (robot_state_pb2.EStopState.STATE_NOT_ESTOPPED if stop_level == 4
                   else robot_state_pb2.EStopState.STATE_ESTOPPED)
    ks = proto.kinematic_state
    set_timestamp(ks.acquisition_timestamp, now)
    for i, name in enumerate(JOINT_NAMES):
        joint = ks.joint_states.add()
        joint.name = name
        joint.position.value = float(state.joint_position[i])
        joint.velocity.value = float(state.joint_velocity[i])
        joint.load.value = float(state.joint_load[i])
    fill_snapshot(ks.transforms_snapshot, body_pose)
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    ks.velocity_of_body_in_odom.linear.x = c * state.vx - s * state.vy
    ks.velocity_of_body_in_odom.linear.y = s * state.vx + c * state.vy
    ks.velocity_of_body_in_odom.angular.z = state.wz
    ks.velocity_of_body_in_vision.CopyFrom(ks.velocity_of_body_in_odom)
    for contact in state.foot_contact:
        foot = proto.foot_state.add()
        foot.contact = (robot_state_pb2.FootState.CONTACT_MADE if contact
                        else robot_state_pb2.FootState.CONTACT_LOST)


def _metric(metrics, label: str, units: str, *, float_value=None, duration=None):
    param = metrics.add()
    param.label = label
    param.units = units
    if float_value is not None:
        param.float_value = float_value
    else:
        set_duration(param.duration, duration)


class RobotStateServicer(robot_state_service_pb2_grpc.RobotStateServiceServicer):
    def __init__(self, robot):
        self.robot = robot

    @rpc(robot_state_pb2.RobotStateResponse)
    def GetRobotState(self, request, response, context):
        fill_robot_state(self.robot, response.robot_state)

    @rpc(robot_state_pb2.RobotMetricsResponse)
    def GetRobotMetrics(self, request, response, context):
        robot = self.robot
        with robot.lock:
            b = robot.battery
            distance, powered, moving, energy = b.distance_m, b.powered_s, b.moving_s, b.energy_used_wh
        metrics = response.robot_metrics
        set_timestamp(metrics.timestamp, robot.robot_time())
        _metric(metrics.metrics, "distance", "m", float_value=distance)
        _metric(metrics.metrics, "electric power time", "s", duration=powered)
        _metric(metrics.metrics, "time moving", "s", duration=moving)
        _metric(metrics.metrics, "battery energy used", "Wh", float_value=energy)

    @rpc(robot_state_pb2.RobotHardwareConfigurationResponse)
    def GetRobotHardwareConfiguration(self, request, response, context):
        config = response.hardware_configuration
        for name in link_models():
            config.skeleton.links.add().name = name
        config.skeleton.urdf = spot_model.urdf_text()
        config.can_power_command_request_off_robot = True
        config.redundant_safety_stop_enabled = False

    @rpc(robot_state_pb2.RobotLinkModelResponse)
    def GetRobotLinkModel(self, request, response, context):
        model = link_models().get(request.link_name)
        if model is None:
            raise InvalidRequest(f"no link named {request.link_name!r}")
        response.link_model.file_name = f"{request.link_name}.obj"
        response.link_model.file_contents = model
