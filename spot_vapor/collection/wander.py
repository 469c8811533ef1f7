"""A teleoperator-like command generator for data collection (the paper's "random trajectories" of teleoperation).

Nothing here is goal-directed in the dataset's sense: the logs must look like an operator wandering through
vegetation, so that goal relabelling (datasets/dataset.py) finds many 8-20 m segments through grass, bushes, vines
and past trees. The wanderer switches between phases of exponential length (mean ``mode_mean_s``):

- wander: each axis follows an Ornstein-Uhlenbeck process dx = theta (mu - x) dt + sigma sqrt(dt) N(0, 1) around a
  forward cruise speed, so commands are smooth, mostly forward, with turning and some strafing;
- seek: the OU means are pulled toward a random waypoint 4-15 m away (forward speed falls with the heading error,
  yaw rate proportional to it), which is what carries the robot through patches and near, sometimes into, trees;
- strafe: mostly sideways motion with a little forward drift;
- recover: when the body moved (or turned) far less than commanded over ``stuck_window_s`` (caught in a bush or
  vines), or on touching a solid object, back up or step sideways without turning (turning in vines makes it worse)
  for ``recovery_s``, then head away;
- near the world's edge, a seek toward a waypoint back inside.

Commands stay inside the planner's velocity box (control.limits), so dataset actions and planner candidates share a
range. Deterministic for a given ``rng``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from spot_vapor.config.control import VelocityLimits
from spot_vapor.control.progress import StuckDetector, wrap_angle as _wrap
from spot_vapor.core.types import RobotState
from spot_vapor.config.learning import WanderConfig


class Wanderer:
    """``command(state) -> (vx, vy, wz)`` once per control tick of ``dt_s`` seconds.

    Args:
        config: WanderConfig.
        limits: the velocity box commands are clipped to.
        bounds: (xmin, ymin, xmax, ymax) of the world in the odom frame, or None (no edge handling).
        rng: the one source of randomness.
        dt_s: control period (s).
    """

    def __init__(self, config: WanderConfig, limits: VelocityLimits, bounds, rng: np.random.Generator,
                 dt_s: float = 0.1, route=None):
        self.cfg, self.limits, self.rng, self.dt = config, limits, rng, float(dt_s)
        self.bounds = None if bounds is None else tuple(float(b) for b in bounds)
        # ((x0, y0), (x1, y1)): the world's start -> goal segment, where generated worlds put their vegetation.
        self.route = None if route is None else tuple(tuple(float(v) for v in pt) for pt in route)
        self._escape_heading: float | None = None
        self._recovery_dir: float | None = None     # body-frame direction of the last recovery (rad)
        self._recent_recoveries: deque = deque()      # times (s) of recent recoveries
        self.cmd = np.zeros(3)
        self._ou = np.zeros(3)     # the raw Ornstein-Uhlenbeck state; cmd is its low-passed version
        self.mode = "wander"
        self.mode_left_s = 0.0
        self.waypoint: tuple[float, float] | None = None
        self.strafe_sign = 1.0
        self._stuck = False
        self._stuck_detector = StuckDetector(config.stuck_window_s, config.stuck_fraction, self.dt)
        self.recoveries = 0
        self.near_misses = 0       # never aims at a trunk (the operator's counter; both go in the log footer)
        self.mode_time_s: dict[str, float] = {}

    # --- phases -------------------------------------------------------------------------------------------------
    def _draw_waypoint(self, state: RobotState) -> tuple[float, float]:
        c = self.cfg
        escape, self._escape_heading = self._escape_heading, None
        for _ in range(20):
            if escape is not None:
                # Just bounced off something solid: head away from it, as an operator would.
                a = escape + self.rng.uniform(-0.6 * math.pi, 0.6 * math.pi)
            elif self.route is not None and self.rng.uniform() < c.route_fraction:
                (x0, y0), (x1, y1) = self.route
                u = self.rng.uniform(-0.1, 1.1)
                x = x0 + u * (x1 - x0) + self.rng.normal(0.0, 2.0)
                y = y0 + u * (y1 - y0) + self.rng.normal(0.0, 2.0)
                if self._inside(x, y, c.bounds_margin_m) and math.hypot(x - state.x, y - state.y) >= c.waypoint_min_m:
                    return x, y
                continue
            else:
                a = self.rng.uniform(-math.pi, math.pi)
            r = self.rng.uniform(c.waypoint_min_m, c.waypoint_max_m)
            x, y = state.x + r * math.cos(a), state.y + r * math.sin(a)
            if self._inside(x, y, c.bounds_margin_m):
                return x, y
        return self._centre(state)

    def _centre(self, state: RobotState) -> tuple[float, float]:
        if self.bounds is None:
            return state.x, state.y
        xmin, ymin, xmax, ymax = self.bounds
        # A point around the middle, jittered so returns do not all follow one line.
        return (0.5 * (xmin + xmax) + self.rng.uniform(-0.25, 0.25) * (xmax - xmin),
                0.5 * (ymin + ymax) + self.rng.uniform(-0.25, 0.25) * (ymax - ymin))

    def _inside(self, x: float, y: float, margin: float) -> bool:
        if self.bounds is None:
            return True
        xmin, ymin, xmax, ymax = self.bounds
        return xmin + margin <= x <= xmax - margin and ymin + margin <= y <= ymax - margin

    def _new_phase(self, state: RobotState) -> None:
        c = self.cfg
        self.mode_left_s = float(self.rng.exponential(c.mode_mean_s))
        u = self.rng.uniform()
        if u < c.seek_fraction:
            self.mode, self.waypoint = "seek", self._draw_waypoint(state)
        elif u < c.seek_fraction + c.strafe_prob * (1 - c.seek_fraction):
            self.mode, self.strafe_sign = "strafe", float(self.rng.choice([-1.0, 1.0]))
            self.mode_left_s = min(self.mode_left_s, 3.0)
        else:
            self.mode = "wander"

    def _start_recovery(self, state: RobotState) -> None:
        """Move away from whatever holds the robot, translating only (turning in vines makes it worse).

        The push direction is what the robot was commanded to do when it got caught: recover opposite to it. If the
        previous recovery just ended and the robot is still caught, that way is blocked too: try 90 degrees off it.
        """
        speed = 0.4
        again = self.mode == "recover"
        if again and self._recovery_dir is not None:
            angle = self._recovery_dir + float(self.rng.choice([-0.5 * math.pi, 0.5 * math.pi]))
        elif math.hypot(self.cmd[0], self.cmd[1]) > 0.05:
            angle = math.atan2(self.cmd[1], self.cmd[0]) + math.pi
        else:  # caught while turning in place: back up or step sideways
            angle = float(self.rng.choice([math.pi, 0.5 * math.pi, -0.5 * math.pi]))
        angle = _wrap(angle)
        self._recovery_dir = angle
        self._recovery_cmd = np.array([speed * math.cos(angle), speed * math.sin(angle), 0.0])
        # Afterwards, seek on in the direction the recovery took the robot (away from the obstacle).
        self._escape_heading = _wrap(state.yaw + angle)
        # Caught again and again (vines): make each way out longer, up to 3x, like an operator who finally walks
        # straight out instead of wiggling.
        while self._recent_recoveries and state.time_s - self._recent_recoveries[0] > 20.0:
            self._recent_recoveries.popleft()
        self._recent_recoveries.append(state.time_s)
        duration = self.cfg.recovery_s * min(len(self._recent_recoveries), 3)
        self.mode, self.mode_left_s = "recover", duration
        self.recoveries += 1
        self._stuck_detector.reset()

    # --- one tick -------------------------------------------------------------------------------------------------
    def command(self, state: RobotState) -> tuple[float, float, float]:
        c, dt = self.cfg, self.dt
        # Judged on the command of the previous tick, the one the robot has been executing.
        self._stuck = self._stuck_detector.update(state.x, state.y, state.yaw, self.cmd)
        if self.mode != "recover":
            if state.solid_contact is not None or self._stuck:
                self._start_recovery(state)
            elif not self._inside(state.x, state.y, c.bounds_margin_m) and self.mode != "return":
                self.mode, self.waypoint, self.mode_left_s = "return", self._centre(state), 30.0
            elif self.mode_left_s <= 0:
                self._new_phase(state)
        self.mode_left_s -= dt
        self.mode_time_s[self.mode] = self.mode_time_s.get(self.mode, 0.0) + dt

        if self.mode == "recover" and self.mode_left_s <= 0:
            if state.solid_contact is not None:
                self._start_recovery(state)          # still touching: try another way out
            else:
                self._stuck = False
                self.mode, self.waypoint = "seek", self._draw_waypoint(state)
                self.mode_left_s = float(self.rng.exponential(self.cfg.mode_mean_s))
        if self.mode == "recover":
            self.cmd = self._recovery_cmd.copy()
            self._ou = self.cmd.copy()
        else:
            mu = self._ou_mean(state)
            noise = self.rng.standard_normal(3) * np.asarray(c.ou_sigma) * math.sqrt(dt)
            if self.mode in ("seek", "return"):
                noise *= 0.5      # an operator heading somewhere wobbles less
            self._ou = self._ou + c.ou_theta * (mu - self._ou) * dt + noise
            # A joystick is not white noise: low-pass the OU state so commands glide from tick to tick.
            self.cmd = self.cmd + min(1.0, dt / c.smoothing_s) * (self._ou - self.cmd)
        lim = self.limits
        self.cmd = np.array([np.clip(self.cmd[0], lim.vx_min, lim.vx_max), np.clip(self.cmd[1], -lim.vy_max, lim.vy_max),
                             np.clip(self.cmd[2], -lim.wz_max, lim.wz_max)])
        return float(self.cmd[0]), float(self.cmd[1]), float(self.cmd[2])

    def _ou_mean(self, state: RobotState) -> np.ndarray:
        c = self.cfg
        if self.mode in ("seek", "return") and self.waypoint is not None:
            dx, dy = self.waypoint[0] - state.x, self.waypoint[1] - state.y
            if math.hypot(dx, dy) < c.waypoint_reached_m:
                self.mode_left_s = 0.0          # waypoint reached: a new phase starts next tick
            err = _wrap(math.atan2(dy, dx) - state.yaw)
            wz = float(np.clip(c.seek_gain * err, -self.limits.wz_max, self.limits.wz_max))
            return np.array([c.cruise_vx * max(math.cos(err), 0.0) + 0.05, 0.0, wz])
        if self.mode == "strafe":
            return np.array([0.1, 0.35 * self.strafe_sign, 0.0])
        return np.array([c.cruise_vx, 0.0, 0.0])
