"""Recovery from being stuck (Nav2's recovery behaviours, one of them): back away and remember why.

A robot pressed into a bush's edge with a 0.7 rad/s turn commanded trots in place, and while it still gets more
than the entrapment outcome's 10 % of the way (outcome.EntrapmentDetector) the trial neither progresses nor ends,
and the critic, seeing the same maps, asks for the same command (scenario 1 and 3 runs sat like that for 70 s). When the StuckDetector (progress.py) fires:

1. the cells just ahead of the body in the direction it was pushing (``mark_depth_m`` deep, Spot's width wide) are
   where it got stuck: the loop marks them in the terrain memory, so the route planner stops leading there (what
   this run measured, not a cost set for a kind of vegetation), and the route replans at once;
2. for ``backup_s`` the loop sends a straight move away from that direction (``backup_speed_m_s``): back, or
   sideways if backing is not admissible (V_a), or nothing.

Then the planner decides again. ``update`` returns the Rescue to send instead of the planner's command while
recovering; recovery itself writes nothing into perception or the route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spot_vapor.config.control import RecoveryConfig
from spot_vapor.control.progress import StuckDetector


@dataclass
class Rescue:
    """This tick's recovery command (3,) vx, vy, wz, and on the tick the robot was found stuck, ``stuck_at``: (K, 2)
    odom points of the strip ahead of the body where it got stuck (None on the ticks after)."""

    command: np.ndarray
    stuck_at: np.ndarray | None = None


class Recovery:
    def __init__(self, config: RecoveryConfig, dt_s: float, robot_box):
        """``robot_box``: perception's RobotBoxConfig, the body's extent (its x_max / y_max bound the strip)."""
        self.config = config
        self.half_length_m, self.half_width_m = float(robot_box.x_max), float(robot_box.y_max)
        self.detector = StuckDetector(config.stuck_window_s, config.stuck_fraction, dt_s)
        self.reset()

    def reset(self) -> None:
        self.detector.reset()
        self.until_s = -math.inf
        self.command = np.zeros(3)
        self.count = 0

    def update(self, now_s: float, state, last_command, obs, planner) -> Rescue | None:
        """The recovery for this tick, or None to let the planner drive. ``last_command`` is what the robot has
        been executing (the command sent last tick)."""
        if not self.config.enabled:
            return None
        if now_s < self.until_s:
            return Rescue(self.command.copy())
        if not self.detector.update(state.x, state.y, state.yaw, last_command):
            return None
        c = self.config
        push = np.asarray(last_command[:2], dtype=np.float64)
        heading = push / np.linalg.norm(push) if np.linalg.norm(push) > 1e-6 else np.array([1.0, 0.0])
        stuck_at = self._ahead_points(state, heading)
        away = -heading * c.backup_speed_m_s
        side = np.array([-heading[1], heading[0]]) * c.backup_speed_m_s
        self.command = np.zeros(3)
        for vx, vy in (away, side, -side):
            candidate = np.array([vx, vy, 0.0])
            if planner is None or planner.is_admissible(obs, candidate):
                self.command = candidate
                break
        self.until_s = now_s + c.backup_s
        self.detector.reset()
        self.count += 1
        return Rescue(self.command.copy(), stuck_at)

    def _ahead_points(self, state, heading: np.ndarray) -> np.ndarray:
        """(K, 2) odom points covering the strip ahead of the body in body-frame direction ``heading``."""
        depth = np.arange(0.0, self.config.mark_depth_m + 1e-9, 0.1)
        width = np.arange(-self.half_width_m, self.half_width_m + 1e-9, 0.1)
        reach = self.half_length_m if abs(heading[0]) >= abs(heading[1]) else self.half_width_m
        d, w = np.meshgrid(reach + depth, width, indexing="ij")
        bx = d * heading[0] - w * heading[1]
        by = d * heading[1] + w * heading[0]
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        return np.stack([state.x + c * bx.ravel() - s * by.ravel(), state.y + s * bx.ravel() + c * by.ravel()], 1)
