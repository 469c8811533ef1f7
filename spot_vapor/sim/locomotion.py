"""Spot's locomotion under body-velocity commands: command semantics, a resistible base drive and a trot gait.

Three parts, stepped once per physics step by the sim backend:

``VelocityCommand`` — Spot's mobility-command semantics: a body-frame (vx, vy, wz) valid for ``duration_s``; a new
command replaces the old one; on expiry the setpoint is zero. Velocities are clamped to the configured limits and
the setpoint moves towards the target no faster than the acceleration limits.

``BaseDrive`` — the body is driven by a JOINT_FIXED constraint to the world whose target pose runs at most
``lead_m`` / ``lead_rad`` ahead of the body (no wind-up: a blocked robot does not build up a target it later
jumps to). The target keeps the body level (roll = pitch = 0) at the stance height. The constraint's force limit
is what makes the body resistible: pybullet applies ``maxForce`` per constraint row (N on the three linear rows,
N·m on the three angular ones), so one number decides what the robot pushes through. The limit falls with speed
as ``min(F_max, P_max / v)``: the legs deliver bounded mechanical power, so resistance that grows with the
vegetation pushed (bushes) slows the robot smoothly instead of only stalling or not.

``TrotGait`` — diagonal-pair trot in joint position control: stride from the measured body velocity, frequency
from speed, swing height; foot targets through the analytic leg IK. The legs carry the body, touch the ground and
vegetation, so joint positions, velocities, loads and foot contacts are real readings.
"""

from __future__ import annotations

import math
import numpy as np
import pybullet as p

from spot_vapor.core.types import LEGS, NUM_JOINTS
from spot_vapor.sim import spot_model
from spot_vapor.sim.body_pose import BodyOffset
from spot_vapor.config.sim import DriveConfig, GaitConfig, LocomotionConfig


STRIDE_FRACTION = 0.85
STANCE_RATE_M_S = 0.2        # how fast a stance command moves the nominal foot positions


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class VelocityCommand:
    """Holds the active command and produces the acceleration-limited setpoint (body frame)."""

    def __init__(self, config: LocomotionConfig):
        self.config = config
        self.target = np.zeros(3)        # clamped commanded (vx, vy, wz)
        self.expires_at = -math.inf      # sim time (s)
        self.setpoint = np.zeros(3)      # what the drive follows now

    def set(self, vx: float, vy: float, wz: float, duration_s: float, now_s: float) -> None:
        c = self.config
        self.target = np.array([np.clip(vx, -c.max_vx, c.max_vx), np.clip(vy, -c.max_vy, c.max_vy),
                                np.clip(wz, -c.max_wz, c.max_wz)], dtype=float)
        self.expires_at = now_s + float(duration_s)

    def clear(self) -> None:
        self.target = np.zeros(3)
        self.expires_at = -math.inf

    def active_target(self, now_s: float) -> np.ndarray:
        return self.target if now_s < self.expires_at - 1e-12 else np.zeros(3)

    def step(self, now_s: float, dt: float) -> np.ndarray:
        c = self.config
        want = self.active_target(now_s)
        dv = want[:2] - self.setpoint[:2]
        max_dv = c.max_linear_accel * dt
        norm = float(np.hypot(dv[0], dv[1]))
        if norm > max_dv:
            dv *= max_dv / norm
        self.setpoint[:2] += dv
        self.setpoint[2] += float(np.clip(want[2] - self.setpoint[2], -c.max_angular_accel * dt,
                                          c.max_angular_accel * dt))
        return self.setpoint


class BaseDrive:
    """Force-limited constraint that carries the body towards a short-leash target pose."""

    def __init__(self, client: int, robot: int, params: DriveConfig):
        self.client, self.robot, self.params = client, robot, params
        self.constraint = -1
        self.ref = np.zeros(3)   # x, y, yaw of the target (world frame)
        self.force_limit = params.max_force_n

    def reset(self, x: float, y: float, yaw: float) -> None:
        self.ref = np.array([x, y, yaw], dtype=float)
        pos = [x, y, self.params.stand_height_m]
        quat = p.getQuaternionFromEuler([0, 0, yaw])
        if self.constraint >= 0:
            p.removeConstraint(self.constraint, physicsClientId=self.client)
        # A prismatic (slider) constraint along world z: x, y, roll, pitch and yaw are driven, height is left
        # free so that the legs carry the body's weight (real joint loads and foot forces).
        self.constraint = p.createConstraint(self.robot, -1, -1, -1, p.JOINT_PRISMATIC, [0, 0, 1], [0, 0, 0], pos,
                                             childFrameOrientation=quat, physicsClientId=self.client)
        p.changeConstraint(self.constraint, pos, quat, maxForce=self.params.max_force_n, erp=self.params.erp,
                           physicsClientId=self.client)

    def step(self, pose: tuple[float, float, float], body_speed: float, yaw_rate: float, setpoint: np.ndarray,
             dt: float, offset: BodyOffset | None = None) -> None:
        """``ref`` is the footprint's target; with a body ``offset`` (sim/body_pose.py) the body is held at the
        footprint composed with it, and the leash compares the footprint under the body with ``ref``."""
        prm = self.params
        x, y, yaw = pose
        if offset is not None:
            yaw -= offset.yaw
            cf, sf = math.cos(yaw), math.sin(yaw)
            x -= cf * offset.x - sf * offset.y
            y -= sf * offset.x + cf * offset.y
        c, s = math.cos(self.ref[2]), math.sin(self.ref[2])
        vx, vy, wz = setpoint
        self.ref[0] += (c * vx - s * vy) * dt
        self.ref[1] += (s * vx + c * vy) * dt
        self.ref[2] += wz * dt
        # Short leash: the target never runs more than lead ahead of where the body really is.
        dx, dy = self.ref[0] - x, self.ref[1] - y
        dist = math.hypot(dx, dy)
        if dist > prm.lead_m:
            self.ref[0] = x + dx * prm.lead_m / dist
            self.ref[1] = y + dy * prm.lead_m / dist
        dyaw = wrap_angle(self.ref[2] - yaw)
        if abs(dyaw) > prm.lead_rad:
            self.ref[2] = yaw + math.copysign(prm.lead_rad, dyaw)
        # Power-limited push (see module docstring); the angular rows count with a 0.4 m lever.
        speed = max(body_speed + 0.4 * abs(yaw_rate), 1e-3)
        self.force_limit = min(prm.max_force_n, prm.max_power_w / speed)
        target = [self.ref[0], self.ref[1], prm.stand_height_m]
        quat = p.getQuaternionFromEuler([0, 0, self.ref[2]])
        if offset is not None:
            c, s = math.cos(self.ref[2]), math.sin(self.ref[2])
            target[0] += c * offset.x - s * offset.y
            target[1] += s * offset.x + c * offset.y
            quat = p.multiplyTransforms([0, 0, 0], quat, [0, 0, 0], offset.quaternion_xyzw())[1]
        p.changeConstraint(self.constraint, target, quat, maxForce=self.force_limit, physicsClientId=self.client)

    def applied_wrench(self) -> np.ndarray:
        """(5,) last applied constraint row forces as pybullet reports them for the slider: 2 linear (N), 3 angular
        (N·m), in the constraint's frame."""
        return np.asarray(p.getConstraintState(self.constraint, physicsClientId=self.client), dtype=float)


def _foot_in_offset_body(foot, hip, pose):
    """A foot target relative to the hip in the footprint-aligned nominal body, moved into the offset body:
    body_p = R^T (nominal_p - p_offset), returned relative to the hip again."""
    r, (ox, oy, oz) = pose
    px, py, pz = foot[0] + hip[0] - ox, foot[1] + hip[1] - oy, foot[2] + hip[2] - oz
    return (r[0][0] * px + r[1][0] * py + r[2][0] * pz - hip[0],
            r[0][1] * px + r[1][1] * py + r[2][1] * pz - hip[1],
            r[0][2] * px + r[1][2] * py + r[2][2] * pz - hip[2])


class TrotGait:
    """Diagonal trot (fl+hr, fr+hl) in joint position control."""

    def __init__(self, client: int, robot: int, params: GaitConfig, stand_height_m: float):
        self.client, self.robot, self.params = client, robot, params
        self.phase = 0.0
        self.amplitude = 0.0
        self.joint_indices = list(range(NUM_JOINTS))
        self.forces = [spot_model.JOINT_EFFORT[k] for _ in LEGS for k in ("hx", "hy", "kn")]
        self.hips = {leg: spot_model.hip_x_position(leg) for leg in LEGS}
        foot_z = -(stand_height_m - spot_model.FOOT_RADIUS)
        self.nominal = {leg: np.array([0.0, spot_model.leg_signs(leg)[1] * spot_model.HIP_Y_OUT, foot_z])
                        for leg in LEGS}
        self.targets = self.stand_pose()
        # the same values as floats, for the per-tick arithmetic in step()
        self.foot_body_xy = {leg: (float((self.hips[leg] + self.nominal[leg])[0]),
                                   float((self.hips[leg] + self.nominal[leg])[1])) for leg in LEGS}
        self.nominal_xyz = {leg: tuple(float(v) for v in self.nominal[leg]) for leg in LEGS}
        self.hips_xyz = {leg: tuple(float(v) for v in self.hips[leg]) for leg in LEGS}
        self.stance_target: dict[str, tuple[float, float]] | None = None

    def stand_pose(self) -> np.ndarray:
        return np.concatenate([spot_model.leg_ik(leg, self.nominal[leg]) for leg in LEGS])

    def set_stance(self, feet_xy: dict[str, tuple[float, float]]) -> None:
        """Step the feet to ``feet_xy`` (per leg, footprint frame, metres): the nominal foot positions move
        there at STANCE_RATE_M_S while the legs step in place."""
        self.stance_target = {leg: (float(feet_xy[leg][0]), float(feet_xy[leg][1])) for leg in LEGS}

    def stance_settled(self) -> bool:
        return self.stance_target is None

    def _step_stance(self, dt: float) -> None:
        done = True
        for leg in LEGS:
            hip = self.hips_xyz[leg]
            want_x, want_y = self.stance_target[leg][0] - hip[0], self.stance_target[leg][1] - hip[1]
            nx, ny, nz = self.nominal_xyz[leg]
            dx, dy = want_x - nx, want_y - ny
            dist = math.hypot(dx, dy)
            limit = STANCE_RATE_M_S * dt
            if dist > limit:
                dx, dy = dx * limit / dist, dy * limit / dist
                done = False
            self.nominal_xyz[leg] = (nx + dx, ny + dy, nz)
            self.nominal[leg] = np.array(self.nominal_xyz[leg])
            self.foot_body_xy[leg] = (hip[0] + nx + dx, hip[1] + ny + dy)
        if done:
            self.stance_target = None

    def step(self, body_vel: np.ndarray, setpoint: np.ndarray, dt: float,
             offset: BodyOffset | None = None) -> np.ndarray:
        """body_vel, setpoint: body-frame (vx, vy, wz). With a body ``offset`` (sim/body_pose.py) the feet are
        placed in the footprint frame and moved into the offset body's frame before the leg IK. Returns and
        applies the (12,) joint targets."""
        prm = self.params
        stepping = self.stance_target is not None
        if stepping:
            self._step_stance(dt)
        moving = (stepping or float(np.abs(setpoint).max()) > 1e-3
                  or math.hypot(body_vel[0], body_vel[1]) > 0.05)
        want = 1.0 if moving else 0.0
        self.amplitude += float(np.clip(want - self.amplitude, -prm.ramp_per_s * dt, prm.ramp_per_s * dt))
        speed = min(math.hypot(body_vel[0], body_vel[1]) + 0.3 * abs(body_vel[2]), 1.0)
        freq = prm.min_frequency_hz + (prm.max_frequency_hz - prm.min_frequency_hz) * speed
        if self.amplitude > 0.0:
            self.phase = (self.phase + freq * dt) % 1.0
        stance_time = 0.5 / freq
        # Stride from the measured velocity, a little short of it and never beyond the setpoint: the stance feet
        # then never push the body (that would be a positive feedback loop); the base drive does, and what holds
        # the body back (vegetation, a tree) also shortens the strides.
        # Per-leg arithmetic in Python floats: the same IEEE operations as on (2,)/(3,) numpy arrays, without their
        # per-call overhead (this runs 4 times per controller tick).
        gait_vel = [min(max(STRIDE_FRACTION * float(body_vel[k]), -abs(setpoint[k])), abs(setpoint[k]))
                    for k in range(3)]
        pose = None if offset is None else (offset.rotation(), (offset.x, offset.y, offset.z))
        targets = []
        for leg in LEGS:
            foot_x, foot_y = self.foot_body_xy[leg]
            # foot velocity relative to the ground = body velocity + w x r
            stride_x = (gait_vel[0] - gait_vel[2] * foot_y) * stance_time
            stride_y = (gait_vel[1] + gait_vel[2] * foot_x) * stance_time
            n = float(np.hypot(stride_x, stride_y))
            if n > prm.max_stride_m:
                stride_x *= prm.max_stride_m / n
                stride_y *= prm.max_stride_m / n
            leg_phase = (self.phase + (0.0 if leg in ("fl", "hr") else 0.5)) % 1.0
            if leg_phase < 0.5:
                t = leg_phase / 0.5
                offset = 0.5 - t
                lift = 0.0
            else:
                t = (leg_phase - 0.5) / 0.5
                smooth = t * t * (3.0 - 2.0 * t)
                offset = -0.5 + smooth
                lift = prm.swing_height_m * math.sin(math.pi * t)
            nominal = self.nominal_xyz[leg]
            foot = (nominal[0] + self.amplitude * (stride_x * offset),
                    nominal[1] + self.amplitude * (stride_y * offset),
                    nominal[2] + self.amplitude * lift)
            if pose is not None:
                foot = _foot_in_offset_body(foot, self.hips_xyz[leg], pose)
            targets.extend(spot_model.leg_ik(leg, foot))
        new_targets = np.array(targets)
        # Feed-forward joint velocity: pybullet's position motor also servoes velocity (to 0 by default), which
        # would make every stance foot brake against the ground.
        velocities = (new_targets - self.targets) / dt
        self.targets = new_targets
        self.apply(self.targets, velocities)
        return self.targets

    def apply(self, targets: np.ndarray, velocities: np.ndarray | None = None) -> None:
        if velocities is None:
            velocities = np.zeros(NUM_JOINTS)
        p.setJointMotorControlArray(self.robot, self.joint_indices, p.POSITION_CONTROL,
                                    targetPositions=targets.tolist(), targetVelocities=velocities.tolist(),
                                    forces=self.forces,
                                    positionGains=[self.params.position_gain] * NUM_JOINTS,
                                    velocityGains=[self.params.velocity_gain] * NUM_JOINTS,
                                    physicsClientId=self.client)
