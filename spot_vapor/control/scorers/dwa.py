"""The classical Dynamic Window Approach baseline scorer (Fox et al. 1997; weights after the BARN challenge's DWA).

Each candidate (vx, vy, wz) is held constant over ``horizon_s`` (2 s) and forward-simulated at ``sim_rate_hz``
(20 Hz) in the body frame. Obstacles are height-map cells whose height exceeds ``obstacle_height_m`` — what a 2D
LiDAR at knee height sees, so tall grass is an obstacle to DWA exactly as in the paper's comparison; intensity is
ignored. Score (higher is better), every term normalised to [0, 1] (speed to [vx_min/vx_max, 1]):

    0.75 * heading + 1.0 * clearance + 0.1 * speed

- heading = 1 - |angle(goal direction from the arc's end, direction of travel at the end)| / pi; the direction of
  travel is where the candidate moves (backing away from the goal points away from it; standing or turning in
  place: the body heading), so creeping backwards into free space never looks like progress;
- clearance = Fox et al.'s dist(v, w): the path length the arc (traced along its curvature, beyond the time
  horizon) runs before the robot circle (``robot_radius_m``) touches an obstacle cell, capped at
  ``clearance_max_m`` and at half a turn of the arc (pi r), divided by clearance_max_m (standing or turning in place: the free path straight ahead of the heading it ends with);
- speed = vx / vx_max (forward progress).

An arc whose contact comes within the 2 s horizon scores COLLISION_SCORE + (fraction of the horizon before
contact), so it loses to every free arc and later contact beats earlier contact. When the robot already
stands within its radius of an obstacle, only arcs that get closer than it already is count as colliding, so it can
back out instead of freezing. Vectorised over candidates: one distance transform per tick, then table look-ups.
"""

from __future__ import annotations

import numpy as np

from spot_vapor.control.arcs import lookup, obstacle_distance, rollout
from spot_vapor.control.scorers.base import Scorer

COLLISION_SCORE = -1.0e6


class DwaScorer(Scorer):
    name = "dwa"

    def __init__(self, config):
        self.config = config
        self.dwa = config.control.dwa
        self.limits = config.control.limits
        self.n = config.perception.map_size
        self.beta = config.perception.cell_size_m
        self.planning_mode = self.dwa.mode
        # Height map value (0..100) above which a cell is an obstacle.
        self.height_threshold = 100.0 * self.dwa.obstacle_height_m / config.perception.height_full_scale_m
        self.arc_step_m = 0.05

    def info(self) -> dict:
        return {"scorer": self.name, "obstacle_height_m": self.dwa.obstacle_height_m,
                "weights": [self.dwa.heading_weight, self.dwa.clearance_weight, self.dwa.speed_weight]}

    def _lookup(self, dist: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Distance field at body-frame points (..., 2); points off the map are free."""
        return lookup(dist, xy, self.beta)

    def free_distance(self, dist: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """(K,) path length (m) each candidate's arc runs before the robot circle touches an obstacle, capped at
        clearance_max_m (Fox et al.'s dist(v, w), traced along the arc's curvature beyond the time horizon)."""
        d = self.dwa
        c = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
        speed = np.hypot(c[:, 0], c[:, 1])
        moving = speed > 1e-6
        unit = c / np.maximum(speed, 1e-6)[:, None]                                 # per metre of path
        # Standing or turning in place sweeps nothing; it is scored by the free path straight ahead of the heading
        # it ends the horizon with, so stopping in front of an obstacle is not "full clearance".
        facing = c[:, 2] * d.horizon_s
        unit = np.where(moving[:, None], unit, np.stack([np.cos(facing), np.sin(facing), 0 * facing], axis=1))
        xy, _ = rollout(unit, d.clearance_max_m, 1.0 / self.arc_step_m)
        margin = self._lookup(dist, xy) - d.robot_radius_m                        # (K, S)
        margin_now = float(self._lookup(dist, np.zeros((1, 2)))[0]) - d.robot_radius_m
        # Already within the radius of something: only getting closer than now counts as contact.
        hit = margin < min(0.0, margin_now) - 1e-6
        steps = hit.shape[1]
        first = np.where(hit.any(axis=1), hit.argmax(axis=1), steps)
        # An arc is traced at most half a turn (pi r): a tight slow circle never meets anything yet goes nowhere,
        # and must not earn full clearance (it made the baseline creep in circles in front of trees).
        curvature = np.where(moving, np.abs(c[:, 2]) / np.maximum(speed, 1e-6), 0.0)
        half_turn = np.where(curvature > 1e-9, np.pi / np.maximum(curvature, 1e-9), np.inf)
        return np.minimum(np.minimum(first * self.arc_step_m, half_turn), d.clearance_max_m)

    def score(self, obs, candidates: np.ndarray) -> np.ndarray:
        d = self.dwa
        c = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
        dist = obstacle_distance(np.asarray(obs.maps[1]) > self.height_threshold, self.beta)
        free = self.free_distance(dist, c)
        travel = np.hypot(c[:, 0], c[:, 1]) * d.horizon_s
        collides = (travel > 0) & (free < travel - 1e-9)          # contact within the 2 s horizon
        clearance = free / d.clearance_max_m

        xy, yaw = rollout(c, d.horizon_s, d.sim_rate_hz)
        goal = np.asarray(obs.goal_body, dtype=np.float64).reshape(2)
        end = xy[:, -1, :]
        bearing = np.arctan2(goal[1] - end[:, 1], goal[0] - end[:, 0])
        moving = np.hypot(c[:, 0], c[:, 1]) > 1e-6
        direction = yaw[:, -1] + np.where(moving, np.arctan2(c[:, 1], c[:, 0]), 0.0)
        heading = 1.0 - np.abs(np.angle(np.exp(1j * (bearing - direction)))) / np.pi
        speed = c[:, 0] / self.limits.vx_max

        total = d.heading_weight * heading + d.clearance_weight * clearance + d.speed_weight * speed
        time_to_contact = np.where(travel > 0, free / np.maximum(travel, 1e-9), 1.0)
        return np.where(collides, COLLISION_SCORE + time_to_contact, total)
