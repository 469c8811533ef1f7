"""What the emulated body controller does between RPCs: SE2 trajectories, body-offset trajectories, the battery.

Poses here are planar (x, y, yaw) in the odom frame (the simulator's world: its odometry is perfect, and vision is
the same frame), times are robot-clock seconds.

``Se2Goal`` is a received SE2 trajectory: its points in odom with absolute times, the footprint pose it started from
and its end time. ``track(goal, footprint, now, limits)`` is the controller the physics thread runs every tick: a
braking-distance speed profile towards the trajectory's pose at ``now`` (the points interpolated linearly from the
start pose), clipped to the locomotion limits; it returns the footprint-frame velocity to hold for the next tick and
sets the goal's feedback (GOING_TO_GOAL / NEAR_GOAL / AT_GOAL, moving or settled).

``BodyTrajectory`` interpolates body offsets (sim/body_pose.py) from the offset at receipt through its points.

``Battery`` integrates the simulated current into charge and energy, and the odometry into the metrics a robot
reports (distance walked, time powered, time moving).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from spot_vapor.sim.body_pose import BodyOffset

AT_GOAL_M, AT_GOAL_RAD = 0.02, 0.02          # within these the robot is at the goal
HOLD_M, HOLD_RAD = 0.01, 0.01                # ... and keeps closing in until within these
NEAR_GOAL_M, NEAR_GOAL_RAD = 0.25, 0.25      # within these it is doing its final positioning
SETTLED_M_S, SETTLED_RAD_S = 0.02, 0.02      # body speeds below which it has settled
BRAKING_MARGIN = 0.7                         # plan to brake with this fraction of the acceleration limit


def wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def compose(pose, rel):
    """pose * rel for planar poses (x, y, yaw)."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * rel[0] - s * rel[1], y + s * rel[0] + c * rel[1], wrap(yaw + rel[2]))


def relative(pose, other):
    """pose^-1 * other: ``other`` expressed in ``pose``'s frame."""
    dx, dy = other[0] - pose[0], other[1] - pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (c * dx + s * dy, -s * dx + c * dy, wrap(other[2] - pose[2]))


@dataclass
class Se2Goal:
    points: list[tuple[float, tuple[float, float, float]]]   # (robot time, odom pose), in time order
    start: tuple[float, float, float]                        # footprint pose at receipt (odom)
    start_time: float
    end_time: float
    status: str = "GOING_TO_GOAL"                            # GOING_TO_GOAL | NEAR_GOAL | AT_GOAL
    settled: bool = False
    timed_out: bool = False

    @property
    def final(self) -> tuple[float, float, float]:
        return self.points[-1][1]

    def pose_at(self, now: float) -> tuple[float, float, float]:
        prev_t, prev = self.start_time, self.start
        for t, pose in self.points:
            if now < t:
                f = (now - prev_t) / (t - prev_t) if t > prev_t else 1.0
                rel = relative(prev, pose)
                return compose(prev, (rel[0] * f, rel[1] * f, rel[2] * f))
            prev_t, prev = t, pose
        return prev


@dataclass(frozen=True)
class MotionLimits:
    max_vx: float
    max_vy: float
    max_wz: float
    max_linear_accel: float
    max_angular_accel: float


def _speed(error: float, vmax: float, accel: float, gain: float = 1.5) -> float:
    """Speed towards a goal ``error`` away: the lowest of the limit, the braking profile and a proportional term."""
    return min(vmax, math.sqrt(2.0 * BRAKING_MARGIN * accel * error), gain * error)


def track(goal: Se2Goal, footprint, body_velocity, now: float, limits: MotionLimits):
    """One controller tick: returns (vx, vy, wz) in the footprint frame and updates goal's feedback."""
    final = relative(footprint, goal.final)
    dist, dyaw = math.hypot(final[0], final[1]), abs(final[2])
    if dist < AT_GOAL_M and dyaw < AT_GOAL_RAD:
        goal.status = "AT_GOAL"
    elif dist < NEAR_GOAL_M and dyaw < NEAR_GOAL_RAD:
        goal.status = "NEAR_GOAL"
    elif goal.status != "AT_GOAL" or dist > 2 * AT_GOAL_M or dyaw > 2 * AT_GOAL_RAD:   # hysteresis at the goal
        goal.status = "GOING_TO_GOAL"
    vx, vy, wz = body_velocity
    goal.settled = (goal.status == "AT_GOAL" and math.hypot(vx, vy) < SETTLED_M_S and abs(wz) < SETTLED_RAD_S)
    if now >= goal.end_time and goal.status != "AT_GOAL":
        goal.timed_out = True
    if goal.timed_out or (dist < HOLD_M and dyaw < HOLD_RAD):
        return 0.0, 0.0, 0.0
    ex, ey, eyaw = relative(footprint, goal.pose_at(now))
    e = math.hypot(ex, ey)
    v = _speed(e, limits.max_vx, limits.max_linear_accel) if e > 1e-4 else 0.0
    ux, uy = (ex / e, ey / e) if e > 1e-4 else (0.0, 0.0)
    # Keep the lateral component within its own (lower) limit, scaling the whole vector to stay on the line.
    scale = min(1.0, limits.max_vy / max(abs(v * uy), 1e-9))
    w = math.copysign(_speed(abs(eyaw), limits.max_wz, limits.max_angular_accel), eyaw) if abs(eyaw) > 1e-4 else 0.0
    return v * ux * scale, v * uy * scale, w


@dataclass
class BodyTrajectory:
    points: list[tuple[float, BodyOffset]]     # (robot time, offset), in time order
    start: BodyOffset
    start_time: float

    def offset_at(self, now: float) -> BodyOffset:
        prev_t, prev = self.start_time, self.start
        for t, offset in self.points:
            if now < t:
                f = (now - prev_t) / (t - prev_t) if t > prev_t else 1.0
                return BodyOffset(**{k.name: getattr(prev, k.name) + f * (getattr(offset, k.name)
                                                                          - getattr(prev, k.name))
                                     for k in fields(BodyOffset)})
            prev_t, prev = t, offset
        return prev

    def done(self, now: float) -> bool:
        return not self.points or now >= self.points[-1][0]


@dataclass
class Battery:
    """Spot's battery: 564 Wh at the simulator's voltage; metrics as a robot reports them."""

    capacity_wh: float = 564.0
    energy_used_wh: float = 0.0
    distance_m: float = 0.0
    powered_s: float = 0.0
    moving_s: float = 0.0
    last_xy: tuple[float, float] | None = None

    @property
    def charge_percentage(self) -> float:
        return max(0.0, 100.0 * (1.0 - self.energy_used_wh / self.capacity_wh))

    def step(self, dt: float, current_a: float, voltage_v: float, xy, speed: float, powered: bool) -> None:
        self.energy_used_wh += max(current_a, 0.0) * voltage_v * dt / 3600.0
        if self.last_xy is not None:
            self.distance_m += math.hypot(xy[0] - self.last_xy[0], xy[1] - self.last_xy[1])
        self.last_xy = (xy[0], xy[1])
        if powered:
            self.powered_s += dt
        if speed > SETTLED_M_S:
            self.moving_s += dt

    def runtime_left_s(self, current_a: float, voltage_v: float) -> float:
        power_w = max(current_a * voltage_v, 1.0)
        return (self.capacity_wh - self.energy_used_wh) * 3600.0 / power_w
