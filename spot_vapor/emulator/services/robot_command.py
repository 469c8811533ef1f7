"""RobotCommand: stand (with body offsets), sit, stop, SE2 velocity, SE2 trajectory, stance, self-right, safe power
off; and their feedback.

Frames. Velocity (``se2_velocity_request``) in "odom" / "vision" (one frame in the emulator) is held in that frame,
in "body" / "flat_body" in the body's. Trajectories (``se2_trajectory_request``) in "odom" / "vision" are followed
there; in "body" / "flat_body" they are taken relative to the body at receipt. Stance foot positions likewise.
Another frame is STATUS_UNKNOWN_FRAME.

End times (robot clock): a velocity needs one (else STATUS_INVALID_REQUEST), in the past is STATUS_EXPIRED, more
than ``max_command_duration_s`` ahead STATUS_TOO_DISTANT. A trajectory needs one too and is followed until it; the
robot stops there unless it is at the goal. A stance end time in the past is STATUS_EXPIRED.

Body control (``MobilityParams.body_control``): ``base_offset_rt_footprint`` (what ``synchro_stand_command``'s
body_height / footprint_R_body build) or ``body_pose`` with a root frame (odom, vision, body, flat_body), one pose
or a timed SE3 trajectory. Every point must lie within sim/body_pose.LIMITS, else STATUS_INVALID_REQUEST naming the
component. Mobility needs motor power (STATUS_NOT_POWERED_ON) and the current lease. Arm and gripper commands, and
the full-body commands not listed, are STATUS_UNSUPPORTED.

Feedback follows what the SDK's blocking helpers poll: mobility STATUS_PROCESSING with stand STATUS_IS_STANDING
(once the body has reached its offset) / sit STATUS_IS_SITTING; trajectory STATUS_GOING_TO_GOAL / NEAR_GOAL /
AT_GOAL and BODY_STATUS_MOVING / SETTLED (mobility STATUS_COMMAND_TIMED_OUT when its end time passed short of the
goal); stance STATUS_GOING_TO_STANCE / STANCED / TOO_FAR_AWAY; a mobility command replaced by a newer one is
STATUS_COMMAND_OVERRIDDEN; self-right STATUS_COMPLETED (the emulated robot is always upright: it sits); safe power
off STATUS_POWERED_OFF.
"""

from __future__ import annotations

import math

from bosdyn.api import basic_command_pb2, robot_command_pb2, robot_command_service_pb2_grpc
from bosdyn.api.spot import robot_command_pb2 as spot_command_pb2
from bosdyn.client.math_helpers import Quat, SE3Pose

from spot_vapor.core.types import LEGS
from spot_vapor.sim import spot_model
from spot_vapor.sim.body_pose import BodyOffset, quaternion_to_zxy
from spot_vapor.emulator.motion import BodyTrajectory, Se2Goal, compose, relative
from spot_vapor.emulator.robot import CommandRecord
from spot_vapor.emulator.services.common import duration_s, rpc, timestamp_s
from spot_vapor.emulator.services.lease import check_lease

R = robot_command_pb2.RobotCommandResponse
FB = basic_command_pb2.RobotCommandFeedbackStatus
TrajFB = basic_command_pb2.SE2TrajectoryCommand.Feedback
StanceFB = basic_command_pb2.StanceCommand.Feedback
SelfRightFB = basic_command_pb2.SelfRightCommand.Feedback
WORLD_FRAMES = ("odom", "vision")
BODY_FRAMES = ("body", "flat_body")
STANCE_REACH_M = 0.2     # a stance foot further than this from its nominal place is out of reach without walking


class CommandRejected(Exception):
    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def nominal_foot_xy(leg: str) -> tuple[float, float]:
    """A foot's nominal place in the footprint frame: below its hip, HIP_Y_OUT further out."""
    hip = spot_model.hip_x_position(leg)
    return float(hip[0]), float(hip[1] + spot_model.leg_signs(leg)[1] * spot_model.HIP_Y_OUT)


def frame_pose_se2(robot, frame: str) -> tuple[float, float, float]:
    """Planar pose of a named frame in odom, now: identity for odom/vision, the body's for body/flat_body."""
    if frame in WORLD_FRAMES:
        return 0.0, 0.0, 0.0
    if frame in BODY_FRAMES:
        (x, y, _), quat = robot.body_pose()
        return x, y, quaternion_to_zxy(quat)[0]
    raise CommandRejected(R.STATUS_UNKNOWN_FRAME, f"frame {frame!r} is not one of "
                                                  f"{', '.join(WORLD_FRAMES + BODY_FRAMES)}")


def _odom_tform_body(robot) -> SE3Pose:
    (x, y, z), (qx, qy, qz, qw) = robot.body_pose()
    return SE3Pose(x, y, z, Quat(w=qw, x=qx, y=qy, z=qz))


def _odom_tform_root(robot, frame: str) -> SE3Pose:
    if frame in WORLD_FRAMES:
        return SE3Pose(0, 0, 0, Quat())
    if frame == "body":
        return _odom_tform_body(robot)
    if frame == "flat_body":
        body = _odom_tform_body(robot)
        return SE3Pose(body.x, body.y, body.z, Quat.from_yaw(quaternion_to_zxy(
            (body.rot.x, body.rot.y, body.rot.z, body.rot.w))[0]))
    raise CommandRejected(R.STATUS_UNKNOWN_FRAME, f"body pose root frame {frame!r} is not one of "
                                                  f"{', '.join(WORLD_FRAMES + BODY_FRAMES)}")


def _offset_of(pose: SE3Pose) -> BodyOffset:
    yaw, roll, pitch = quaternion_to_zxy((pose.rot.x, pose.rot.y, pose.rot.z, pose.rot.w))
    return BodyOffset(x=pose.x, y=pose.y, z=pose.z, roll=roll, pitch=pitch, yaw=yaw)


def body_trajectory(robot, mobility, now: float) -> BodyTrajectory | None:
    """The body trajectory of a mobility request's params; None for the nominal body."""
    if not mobility.HasField("params"):
        return None
    params = spot_command_pb2.MobilityParams()
    if not mobility.params.Unpack(params):
        raise CommandRejected(R.STATUS_INVALID_REQUEST, f"mobility params of type {mobility.params.type_url!r}")
    if not params.HasField("body_control"):
        return None
    control = params.body_control
    if control.HasField("base_offset_rt_footprint"):
        traj, to_footprint = control.base_offset_rt_footprint, None
    elif control.HasField("body_pose"):
        traj = control.body_pose.base_offset_rt_root
        fx, fy, fyaw = robot.footprint()
        (_, _, bz), _ = robot.body_pose()
        odom_t_footprint = SE3Pose(fx, fy, bz - robot.sim.applied_body_offset().z, Quat.from_yaw(fyaw))
        to_footprint = odom_t_footprint.inverse() * _odom_tform_root(robot, control.body_pose.root_frame_name)
    else:
        raise CommandRejected(R.STATUS_UNSUPPORTED, "body control: only base_offset_rt_footprint and body_pose")
    reference = timestamp_s(traj.reference_time) if traj.HasField("reference_time") else now
    points = []
    for point in traj.points:
        pose = SE3Pose.from_proto(point.pose)
        offset = _offset_of(pose if to_footprint is None else to_footprint * pose)
        bad = offset.out_of_range()
        if bad:
            raise CommandRejected(R.STATUS_INVALID_REQUEST, "body offset out of range: " + ", ".join(bad))
        points.append((reference + duration_s(point.time_since_reference), offset))
    points.sort(key=lambda p: p[0])
    if not points or (len(points) == 1 and points[0][1].is_zero()):
        return None
    return BodyTrajectory(points=points, start=robot.sim.applied_body_offset(), start_time=now)


def _end_time(request, now: float, what: str, required: bool = True) -> float | None:
    if not request.HasField("end_time"):
        if required:
            raise CommandRejected(R.STATUS_INVALID_REQUEST, f"{what} without end_time")
        return None
    end_time = timestamp_s(request.end_time)
    if end_time <= now:
        raise CommandRejected(R.STATUS_EXPIRED, f"end_time is {now - end_time:.2f} s in the past (robot clock)")
    return end_time


class RobotCommandServicer(robot_command_service_pb2_grpc.RobotCommandServiceServicer):
    def __init__(self, robot):
        self.robot = robot

    @rpc(robot_command_pb2.RobotCommandResponse)
    def RobotCommand(self, request, response, context):
        robot = self.robot
        if not check_lease(robot, request.lease, response.lease_use_result):
            response.status = R.STATUS_UNKNOWN
            response.message = "lease is not the current one"
            return
        now = robot.robot_time()
        try:
            record = self._dispatch(request.command, now)
        except CommandRejected as rejected:
            response.status = rejected.status
            response.message = str(rejected)
            return
        command_id = robot.new_id()
        with robot.lock:
            robot.commands[command_id] = record
            robot.active_command_id = command_id
        response.robot_command_id = command_id
        response.status = R.STATUS_OK

    def _dispatch(self, command, now: float) -> CommandRecord:
        robot = self.robot
        if command.HasField("full_body_command"):
            fb = command.full_body_command
            if fb.HasField("safe_power_off_request"):
                robot.sit()
                robot.power_off(safe=True)
                return CommandRecord("safe_power_off", now)
            if fb.HasField("stop_request"):
                robot.stop()
                return CommandRecord("stop", now)
            if fb.HasField("selfright_request"):
                if not robot.motors_on:
                    raise CommandRejected(R.STATUS_NOT_POWERED_ON, "motors are off")
                robot.sit()           # already upright: self-right ends sitting, ready to stand
                robot.event("self-right: already upright")
                return CommandRecord("selfright", now)
            raise CommandRejected(R.STATUS_UNSUPPORTED, f"full-body command {fb.WhichOneof('command')!r} is not "
                                                        "emulated (safe power off, stop, self-right are)")
        sync = command.synchronized_command
        if not command.HasField("synchronized_command") or not sync.HasField("mobility_command"):
            raise CommandRejected(R.STATUS_UNSUPPORTED, "the emulated robot has no arm or gripper: only mobility "
                                                        "and full-body commands")
        if sync.HasField("arm_command") or sync.HasField("gripper_command"):
            raise CommandRejected(R.STATUS_UNSUPPORTED, "the emulated robot has no arm or gripper")
        mob = sync.mobility_command
        if not robot.motors_on:
            raise CommandRejected(R.STATUS_NOT_POWERED_ON, "motors are off")
        which = mob.WhichOneof("command")
        if which == "stand_request":
            robot.stand(body_trajectory(robot, mob, now))
            return CommandRecord("stand", now)
        if which == "sit_request":
            robot.sit()
            return CommandRecord("sit", now)
        if which == "stop_request":
            robot.stop()
            return CommandRecord("stop_mobility", now)
        if which == "se2_velocity_request":
            return self._velocity(mob, now)
        if which == "se2_trajectory_request":
            return self._trajectory(mob, now)
        if which == "stance_request":
            return self._stance(mob, now)
        raise CommandRejected(R.STATUS_UNSUPPORTED, f"mobility command {which!r} is not emulated (stand, sit, "
                                                    "stop, se2 velocity, se2 trajectory, stance are)")

    def _velocity(self, mob, now: float) -> CommandRecord:
        robot, req = self.robot, mob.se2_velocity_request
        frame = req.se2_frame_name
        if frame not in WORLD_FRAMES + BODY_FRAMES:
            raise CommandRejected(R.STATUS_UNKNOWN_FRAME, f"velocity frame {frame!r} is not supported")
        end_time = _end_time(req, now, "velocity command")
        if end_time - now > robot.max_command_duration_s:
            raise CommandRejected(R.STATUS_TOO_DISTANT, f"end_time is {end_time - now:.2f} s ahead "
                                                        f"(max {robot.max_command_duration_s})")
        body = body_trajectory(robot, mob, now)
        v = req.velocity
        robot.velocity(v.linear.x, v.linear.y, v.angular, end_time, world=frame in WORLD_FRAMES, body=body)
        return CommandRecord("velocity", now, end_time=end_time)

    def _trajectory(self, mob, now: float) -> CommandRecord:
        robot, req = self.robot, mob.se2_trajectory_request
        frame_pose = frame_pose_se2(robot, req.se2_frame_name)
        end_time = _end_time(req, now, "trajectory command")
        if not req.trajectory.points:
            raise CommandRejected(R.STATUS_INVALID_REQUEST, "trajectory without points")
        traj = req.trajectory
        reference = timestamp_s(traj.reference_time) if traj.HasField("reference_time") else now
        points = sorted(((reference + duration_s(pt.time_since_reference),
                          compose(frame_pose, (pt.pose.position.x, pt.pose.position.y, pt.pose.angle)))
                         for pt in traj.points), key=lambda p: p[0])
        body = body_trajectory(robot, mob, now)
        goal = Se2Goal(points=points, start=robot.footprint(), start_time=now, end_time=end_time)
        robot.se2_trajectory(goal, body)
        return CommandRecord("se2_trajectory", now, end_time=end_time, goal=goal)

    def _stance(self, mob, now: float) -> CommandRecord:
        robot, req = self.robot, mob.stance_request
        frame_pose = frame_pose_se2(robot, req.stance.se2_frame_name)
        end_time = _end_time(req, now, "stance command", required=False)
        missing = [leg for leg in LEGS if leg not in req.stance.foot_positions]
        if missing:
            raise CommandRejected(R.STATUS_INVALID_REQUEST, f"stance without foot positions for {missing}")
        footprint = robot.footprint()
        feet = {}
        for leg in LEGS:
            pos = req.stance.foot_positions[leg]
            x, y, _ = relative(footprint, compose(frame_pose, (pos.x, pos.y, 0.0)))
            feet[leg] = (x, y)
        reach = all(math.dist(feet[leg], nominal_foot_xy(leg)) <= STANCE_REACH_M for leg in LEGS)
        body = body_trajectory(robot, mob, now)
        if reach:
            robot.stance(feet, body)
        else:
            robot.event("stance out of reach: feet stay")
        return CommandRecord("stance", now, end_time=end_time, stance_ok=reach)

    @rpc(robot_command_pb2.RobotCommandFeedbackResponse)
    def RobotCommandFeedback(self, request, response, context):
        robot = self.robot
        with robot.lock:
            record = robot.commands.get(request.robot_command_id)
            current = robot.active_command_id == request.robot_command_id
            standing, motors_on = robot.standing, robot.motors_on
            body_settled = robot.body_settled()
            stance_settled = robot.sim.stance_settled()
            now = robot.robot_time()
        fb = response.feedback
        if record is None:
            fb.full_body_feedback.status = FB.STATUS_UNKNOWN
            return
        if record.kind == "safe_power_off":
            fb.full_body_feedback.status = FB.STATUS_PROCESSING
            fb.full_body_feedback.safe_power_off_feedback.status = (
                basic_command_pb2.SafePowerOffCommand.Feedback.STATUS_IN_PROGRESS if motors_on
                else basic_command_pb2.SafePowerOffCommand.Feedback.STATUS_POWERED_OFF)
            return
        if record.kind == "stop":
            fb.full_body_feedback.status = FB.STATUS_PROCESSING
            fb.full_body_feedback.stop_feedback.SetInParent()
            return
        if record.kind == "selfright":
            fb.full_body_feedback.status = FB.STATUS_PROCESSING
            fb.full_body_feedback.selfright_feedback.status = SelfRightFB.STATUS_COMPLETED
            return
        mob = fb.synchronized_feedback.mobility_command_feedback
        mob.status = FB.STATUS_PROCESSING if current else FB.STATUS_COMMAND_OVERRIDDEN
        if record.kind == "stand":
            mob.stand_feedback.status = (basic_command_pb2.StandCommand.Feedback.STATUS_IS_STANDING
                                         if standing and body_settled
                                         else basic_command_pb2.StandCommand.Feedback.STATUS_IN_PROGRESS)
        elif record.kind == "sit":
            mob.sit_feedback.status = basic_command_pb2.SitCommand.Feedback.STATUS_IS_SITTING
        elif record.kind == "stop_mobility":
            mob.stop_feedback.SetInParent()
        elif record.kind == "velocity":
            if current and record.end_time is not None and now > record.end_time:
                mob.status = FB.STATUS_COMMAND_TIMED_OUT
            mob.se2_velocity_feedback.SetInParent()
        elif record.kind == "se2_trajectory":
            goal = record.goal
            if current and goal.timed_out:
                mob.status = FB.STATUS_COMMAND_TIMED_OUT
            traj = mob.se2_trajectory_feedback
            traj.status = getattr(TrajFB, "STATUS_" + goal.status)
            traj.body_movement_status = TrajFB.BODY_STATUS_SETTLED if goal.settled else TrajFB.BODY_STATUS_MOVING
            traj.final_goal_status = (TrajFB.FINAL_GOAL_STATUS_ACHIEVABLE if goal.status == "AT_GOAL"
                                      else TrajFB.FINAL_GOAL_STATUS_IN_PROGRESS)
        elif record.kind == "stance":
            mob.stance_feedback.status = (StanceFB.STATUS_TOO_FAR_AWAY if not record.stance_ok
                                          else StanceFB.STATUS_STANCED if stance_settled
                                          else StanceFB.STATUS_GOING_TO_STANCE)

    @rpc(robot_command_pb2.ClearBehaviorFaultResponse)
    def ClearBehaviorFault(self, request, response, context):
        response.status = robot_command_pb2.ClearBehaviorFaultResponse.STATUS_CLEARED
