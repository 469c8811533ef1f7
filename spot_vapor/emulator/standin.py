"""A kinematic stand-in for the simulator with the SimBackend methods, for emulator tests that need no physics.

Holonomic point robot: body velocity commands are held until their duration runs out (then the robot stops, as
Spot does), accelerations limited; (x, y, yaw) is its footprint, the body sits at the stand height on it with the
commanded body offset (sim/body_pose.py, reached at the same rates as the simulator's) and stances are taken at
once; the LiDAR sees a 16 x 900 sweep of a cylinder of radius ``wall_radius_m``
around the world origin with intensity 128. Time advances only in ``sleep`` (like the simulator).
"""

from __future__ import annotations

import math

import numpy as np

from spot_vapor.core.types import NUM_JOINTS, RobotState, Scan
from spot_vapor.sim.body_pose import BodyOffset, BodyOffsetServo


class KinematicStandIn:
    name = "kinematic-stand-in"

    def __init__(self, wall_radius_m: float = 12.0, max_speed: float = 1.0, mount_z_m: float = 0.2,
                 scan_period_s: float = 0.1, stand_height_m: float = 0.5):
        self.t = 0.0
        self.stand_height_m = stand_height_m
        self.body_offset = BodyOffsetServo()
        self.x = self.y = self.yaw = 0.0
        self.v = np.zeros(3)
        self.cmd = np.zeros(3)
        self.cmd_until = 0.0
        self.max_speed = max_speed
        self.wall_radius_m = wall_radius_m
        self.mount_z_m = mount_z_m
        self.scan_period_s = scan_period_s
        self._scan: Scan | None = None
        self._next_scan = 0.0
        self.stood = False

    def connect(self):
        self._make_scan()

    def stand(self):
        self.stood = True

    def send_velocity(self, vx, vy, wz, duration_s):
        self.cmd = np.clip([vx, vy, wz], -self.max_speed, self.max_speed)
        self.cmd_until = self.t + duration_s

    def stop(self):
        self.cmd = np.zeros(3)
        self.cmd_until = self.t

    def now(self):
        return self.t

    def sleep(self, duration_s):
        steps = max(1, int(round(duration_s / 0.01)))
        dt = duration_s / steps
        for _ in range(steps):
            target = self.cmd if self.t < self.cmd_until else np.zeros(3)
            self.v += np.clip(target - self.v, -2.0 * dt, 2.0 * dt)
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            self.x += (c * self.v[0] - s * self.v[1]) * dt
            self.y += (s * self.v[0] + c * self.v[1]) * dt
            self.yaw = (self.yaw + self.v[2] * dt + math.pi) % (2 * math.pi) - math.pi
            self.t += dt
            self.body_offset.step(dt)
            if self.t >= self._next_scan:
                self._make_scan()

    def _make_scan(self):
        self._next_scan = self.t + self.scan_period_s
        az = np.arange(900) * (2 * math.pi / 900)
        el = np.radians(np.arange(-15, 16, 2))
        A, E = np.meshgrid(az, el, indexing="ij")
        # Ray from the sensor (world position p, heading yaw+az) to the cylinder x^2+y^2=R^2: solve |p + t d| = R.
        px, py = self.x, self.y
        dx, dy = np.cos(A + self.yaw), np.sin(A + self.yaw)
        b = px * dx + py * dy
        t_h = -b + np.sqrt(np.maximum(b * b - (px * px + py * py - self.wall_radius_m ** 2), 0.0))
        r = t_h / np.cos(E)
        pts = np.stack([r * np.cos(E) * np.cos(A), r * np.cos(E) * np.sin(A), r * np.sin(E) + self.mount_z_m,
                        np.full(A.shape, 128.0)], -1).reshape(-1, 4)
        self._scan = Scan(points=pts, time_s=self.t, source="stand-in")

    def read_state(self):
        return RobotState(time_s=self.t, x=self.x, y=self.y, yaw=self.yaw, vx=float(self.v[0]), vy=float(self.v[1]),
                          wz=float(self.v[2]), joint_position=np.linspace(-0.5, 0.5, NUM_JOINTS),
                          joint_velocity=np.zeros(NUM_JOINTS), joint_load=np.full(NUM_JOINTS, 1.5),
                          foot_contact=np.ones(4, bool), battery_current_a=5.0 + 10 * float(np.abs(self.v).sum()),
                          battery_voltage_v=58.0)

    def set_body_offset(self, offset: BodyOffset) -> None:
        self.body_offset.set(offset)

    def applied_body_offset(self) -> BodyOffset:
        return self.body_offset.applied

    def body_pose(self):
        """World position and (x, y, z, w) orientation of the body: the footprint composed with the offset."""
        off = self.body_offset.applied
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        qx, qy, qz, qw = off.quaternion_xyzw()
        hz, hw = math.sin(self.yaw / 2), math.cos(self.yaw / 2)      # footprint yaw, then the offset rotation
        quat = (hw * qx - hz * qy, hw * qy + hz * qx, hw * qz + hz * qw, hw * qw - hz * qz)
        return ((self.x + c * off.x - s * off.y, self.y + s * off.x + c * off.y, self.stand_height_m + off.z), quat)

    def set_stance(self, feet_xy) -> None:
        self.stance = dict(feet_xy)

    def stance_settled(self) -> bool:
        return True

    def read_scan(self):
        return self._scan

    def close(self):
        pass
