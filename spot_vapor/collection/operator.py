"""A skilled teleoperator for data collection: drives to random waypoints the way a field operator would, with noise.

The paper's dataset was driven by a person who sees the trees, threads the gaps between them, pushes through grass,
goes around bushes when that is cheap, and does not spin inside vines. The Wanderer (collection/wander.py) only
wanders; most of its episodes end against a trunk, so the critic rarely sees a gap being used. This operator knows
the world (privileged, like the person's eyes) and plans on it; what reaches the log is only what any log holds:
state, command and the LiDAR maps. Nothing privileged enters the dataset.

- Cost grid over the world (``cell_m``): solid objects (trees, walls, rocks) grown by ``clearance_m`` cost
  ``blocked_cost`` per metre (finite, so a robot that is already too close can still get out), bushes
  ``bush_cost``, vines ``vine_cost``, grass ``grass_cost``, open ground 1.
- Waypoints 8-20 m away, drawn near the world's start-goal route ``route_fraction`` of the time. Per waypoint, one
  Dijkstra run (scipy) gives the cost-to-go of every cell.
- Each tick: the direction of lowest cost-to-go on a circle of ``lookahead_m`` around the robot is the bearing to
  follow. Outside vines: turn toward it (``turn_gain``), slower the larger the error. Inside a vine patch: step
  holonomically (vx, vy, no turn), which is what keeps Spot from winding vines around its legs.
- Noise, so the log holds contrasts and not only good actions: Ornstein-Uhlenbeck noise on every axis, and
  "explore" spells (``explore_rate_per_s``, ``explore_s``) of random commands from the velocity box.
- Stuck (control/progress.py: moved < 25% of the commanded distance over 3 s) or touching a solid: back up, with
  a random sideways component, for ``recovery_s``.
- Near misses (``near_miss_rate_per_s``, off by default): head straight for a tree or rock 1-4 m ahead at a
  random speed, then at a random gap swerve away from it (turn, strafe, both, or back off) for 1-2 s, or now and
  then (``near_miss_contact_fraction``) keep going and touch it. The operator's own driving passes trunks with
  0.6 m to spare and almost never touches one (38 contacts in 120 minutes), so without these the log has no
  state with a trunk close ahead in which both kinds of action were tried.

``command(state) -> (vx, vy, wz)``; ``recoveries`` and ``mode_time_s`` as the Wanderer has them.
"""

from __future__ import annotations

import math

import numpy as np
from spot_vapor.config.control import VelocityLimits
from spot_vapor.control.progress import StuckDetector, wrap_angle
from spot_vapor.control.route import cost_to_go, grid_graph
from spot_vapor.config.learning import OperatorConfig
from spot_vapor.sim.world import footprint_distance_window

LOOKAHEAD_BEARINGS = 32
FRONT_REACH_M = 0.45     # body centre to the front feet while trotting: the near-miss gap is measured from here
NEAR_MISS_RANGE_M = (1.0, 4.0)         # a near miss picks a trunk surface this far from the front ...
NEAR_MISS_CONE_RAD = math.radians(60)  # ... within this angle of the heading
NEAR_MISS_TIMEOUT_S = 10.0


class CostGrid:
    """Per-cell traversal cost of a world (rows = y, columns = x, like an image), and its grid graph."""

    def __init__(self, world, plants, config: OperatorConfig):
        b, cell = world.bounds, config.cell_m
        self.xmin, self.ymin, self.cell = b.xmin, b.ymin, cell
        self.nx, self.ny = int(math.ceil(b.width / cell)), int(math.ceil(b.height / cell))
        xs = b.xmin + (np.arange(self.nx) + 0.5) * cell
        ys = b.ymin + (np.arange(self.ny) + 0.5) * cell
        cost = np.ones((self.ny, self.nx))
        self.vine = np.zeros((self.ny, self.nx), dtype=bool)
        extra = {"bush": config.bush_cost, "vine": config.vine_cost, "grass": config.grass_cost}
        for p in plants:
            solid = p.solid
            grow = config.clearance_m if solid else 0.1
            window = footprint_distance_window(p, xs, ys, grow)
            if window is None:
                continue
            (j0, j1, i0, i1), dist = window
            inside = dist < grow
            cells = cost[j0:j1, i0:i1]
            if solid:
                cells[inside] = config.blocked_cost
            else:
                cells[inside] = np.maximum(cells[inside], 1.0 + extra.get(p.type, 0.0))
                if p.type == "vine":
                    self.vine[j0:j1, i0:i1] |= inside
        self.cost = cost
        self.graph = grid_graph(cost, cell)

    def index(self, x, y):
        """(row, col) of world points, clipped to the grid."""
        i = np.clip(np.floor((np.asarray(x) - self.xmin) / self.cell).astype(int), 0, self.nx - 1)
        j = np.clip(np.floor((np.asarray(y) - self.ymin) / self.cell).astype(int), 0, self.ny - 1)
        return j, i

    def cost_to_go(self, x: float, y: float) -> np.ndarray:
        """(ny, nx) cost of the cheapest path from every cell to (x, y)."""
        j, i = self.index(x, y)
        return cost_to_go(self.graph, (self.ny, self.nx), int(j), int(i))


class Operator:
    """``command(state) -> (vx, vy, wz)`` once per control tick of ``dt_s`` seconds (world frame = odom frame)."""

    def __init__(self, config: OperatorConfig, limits: VelocityLimits, world, plants, rng: np.random.Generator,
                 dt_s: float = 0.1):
        self.cfg, self.limits, self.rng, self.dt = config, limits, rng, float(dt_s)
        self.world = world
        self.grid = CostGrid(world, plants, config)
        self.route = ((world.start.x, world.start.y), (world.goal.x, world.goal.y))
        self.recoveries = 0
        self.mode_time_s: dict[str, float] = {}
        self.mode, self.mode_left_s = "drive", 0.0
        self.noise = np.zeros(3)
        self.recovery_cmd = np.zeros(3)
        self.explore_cmd = np.zeros(3)
        self.waypoint = None
        self.ctg = None
        self.waypoint_age_s = 0.0
        self._stuck_detector = StuckDetector(config.stuck_window_s, config.stuck_fraction, self.dt)
        self._last_cmd = np.zeros(3)
        # Round solids (x, y, radius) for near misses; walls have no single point to head for.
        self.trunks = np.array([(p.x, p.y, p.radius) for p in plants if p.type in ("tree", "rock")],
                               dtype=float).reshape(-1, 3)
        self.near_misses = 0
        self.near_miss_target = None     # (x, y, radius) of the trunk being approached
        self.near_miss_gap = 0.0         # swerve when the front is this close to its surface (-inf: never)
        self.near_miss_vx = 0.0
        self.swerve_cmd = np.zeros(3)

    # -- waypoints -----------------------------------------------------------------------------------------
    def _new_waypoint(self, x: float, y: float) -> None:
        c, b = self.cfg, self.world.bounds
        for _ in range(50):
            if self.rng.random() < c.route_fraction:
                (x0, y0), (x1, y1) = self.route
                u = self.rng.random()
                px, py = x0 + u * (x1 - x0), y0 + u * (y1 - y0)
                px, py = px + self.rng.normal(0, 2.0), py + self.rng.normal(0, 2.0)
            else:
                px, py = self.rng.uniform(b.xmin + 1, b.xmax - 1), self.rng.uniform(b.ymin + 1, b.ymax - 1)
            px, py = float(np.clip(px, b.xmin + 1, b.xmax - 1)), float(np.clip(py, b.ymin + 1, b.ymax - 1))
            j, i = self.grid.index(px, py)
            if c.waypoint_min_m <= math.hypot(px - x, py - y) <= c.waypoint_max_m and \
                    self.grid.cost[j, i] < c.blocked_cost:
                break
        self.waypoint = (px, py)
        self.ctg = self.grid.cost_to_go(px, py)
        self.waypoint_age_s = 0.0

    # -- the driving itself ------------------------------------------------------------------------------------
    def _follow(self, state) -> np.ndarray:
        c, lim = self.cfg, self.limits
        bearings = np.linspace(-np.pi, np.pi, LOOKAHEAD_BEARINGS, endpoint=False)
        px = state.x + c.lookahead_m * np.cos(state.yaw + bearings)
        py = state.y + c.lookahead_m * np.sin(state.yaw + bearings)
        j, i = self.grid.index(px, py)
        score = self.ctg[j, i] + c.turn_penalty * np.abs(bearings)
        err = float(bearings[int(np.argmin(score))])
        rj, ri = self.grid.index(state.x, state.y)
        if self.grid.vine[rj, ri]:
            speed = c.cruise_vx
            return np.array([speed * math.cos(err), np.clip(speed * math.sin(err), -lim.vy_max, lim.vy_max), 0.0])
        wz = float(np.clip(c.turn_gain * err, -lim.wz_max, lim.wz_max))
        vx = c.cruise_vx * max(0.0, math.cos(err)) ** 2 if abs(err) < 1.2 else 0.0
        return np.array([vx, 0.0, wz])

    def command(self, state) -> tuple[float, float, float]:
        c, lim, dt = self.cfg, self.limits, self.dt
        if self.waypoint is None or math.hypot(state.x - self.waypoint[0], state.y - self.waypoint[1]) < 1.0 \
                or self.waypoint_age_s > c.waypoint_timeout_s:
            self._new_waypoint(state.x, state.y)
        self.waypoint_age_s += dt
        self.mode_left_s -= dt
        stuck = self._stuck_detector.update(state.x, state.y, state.yaw, self._last_cmd)
        if self.mode == "drive":
            if state.solid_contact is not None or stuck:
                self._start_recovery()
            elif not self._start_near_miss(state) and self.rng.random() < c.explore_rate_per_s * dt:
                self.mode, self.mode_left_s = "explore", self.rng.uniform(0.5, c.explore_s)
        elif self.mode in ("approach", "swerve") and state.solid_contact is not None:
            self._start_recovery()
        elif self.mode_left_s <= 0:
            self.mode = "drive"
            self._stuck_detector.reset()
        if self.mode == "recover":
            cmd = self.recovery_cmd.copy()
        elif self.mode == "explore":
            if self.rng.random() < dt / 0.5:        # a new random command about every 0.5 s
                self.explore_cmd = np.array([self.rng.uniform(lim.vx_min, lim.vx_max),
                                             self.rng.uniform(-lim.vy_max, lim.vy_max) * (self.rng.random() < 0.3),
                                             self.rng.uniform(-lim.wz_max, lim.wz_max)])
            cmd = self.explore_cmd.copy()
        elif self.mode == "approach":
            cmd = self._approach(state)
        elif self.mode == "swerve":
            cmd = self.swerve_cmd.copy()
        else:
            cmd = self._follow(state)
        # OU noise on every axis while driving (the operator's hand is not steady).
        self.noise += -c.noise_theta * self.noise * dt + np.asarray(c.noise_sigma) * math.sqrt(dt) * \
            self.rng.normal(size=3)
        if self.mode == "drive":
            cmd = cmd + self.noise
        cmd = np.array([np.clip(cmd[0], lim.vx_min, lim.vx_max), np.clip(cmd[1], -lim.vy_max, lim.vy_max),
                        np.clip(cmd[2], -lim.wz_max, lim.wz_max)])
        self._last_cmd = cmd
        self.mode_time_s[self.mode] = self.mode_time_s.get(self.mode, 0.0) + dt
        return float(cmd[0]), float(cmd[1]), float(cmd[2])

    # -- near misses -------------------------------------------------------------------------------------------
    def _trunk_geometry(self, state, trunks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gap (m, front feet to surface) and bearing (rad, body frame) of each (x, y, radius) row."""
        dx, dy = trunks[:, 0] - state.x, trunks[:, 1] - state.y
        gap = np.hypot(dx, dy) - trunks[:, 2] - FRONT_REACH_M
        bearing = wrap_angle(np.arctan2(dy, dx) - state.yaw)
        return gap, bearing

    def _start_near_miss(self, state) -> bool:
        """At its rate, switch to approaching the nearest trunk ahead (a near miss or a touch); True if it did."""
        c = self.cfg
        if c.near_miss_rate_per_s <= 0 or not len(self.trunks):     # off: no random draw, the old streams hold
            return False
        if self.rng.random() >= c.near_miss_rate_per_s * self.dt:
            return False
        gap, bearing = self._trunk_geometry(state, self.trunks)
        ok = (gap >= NEAR_MISS_RANGE_M[0]) & (gap <= NEAR_MISS_RANGE_M[1]) & (np.abs(bearing) < NEAR_MISS_CONE_RAD)
        if not ok.any():
            return False
        self.near_miss_target = self.trunks[np.flatnonzero(ok)[np.argmin(gap[ok])]]
        touch = self.rng.random() < c.near_miss_contact_fraction
        self.near_miss_gap = -math.inf if touch else self.rng.uniform(0.0, c.near_miss_max_gap_m)
        self.near_miss_vx = self.rng.uniform(0.3, self.limits.vx_max)
        self.mode, self.mode_left_s = "approach", NEAR_MISS_TIMEOUT_S
        self.near_misses += 1
        return True

    def _approach(self, state) -> np.ndarray:
        """Straight at the trunk's centre; at the chosen gap, switch to a swerve (and return its first command)."""
        gap, bearing = (float(v[0]) for v in self._trunk_geometry(state, self.near_miss_target[None]))
        if gap <= self.near_miss_gap:
            self._start_swerve(bearing)
            return self.swerve_cmd.copy()
        wz = float(np.clip(self.cfg.turn_gain * bearing, -self.limits.wz_max, self.limits.wz_max))
        return np.array([self.near_miss_vx, 0.0, wz])

    def _start_swerve(self, bearing: float) -> None:
        lim, rng = self.limits, self.rng
        away = -1.0 if bearing > 0 else 1.0          # trunk on the left (bearing > 0): go right
        kind = rng.integers(4)
        if kind == 0:       # turn away
            cmd = [rng.uniform(0.0, 0.4), 0.0, away * rng.uniform(0.5, 1.0) * lim.wz_max]
        elif kind == 1:     # step sideways
            cmd = [rng.uniform(0.0, 0.3), away * rng.uniform(0.6, 1.0) * lim.vy_max, 0.0]
        elif kind == 2:     # both
            cmd = [rng.uniform(0.0, 0.3), away * rng.uniform(0.4, 1.0) * lim.vy_max,
                   away * rng.uniform(0.4, 1.0) * lim.wz_max]
        else:               # back off
            cmd = [rng.uniform(lim.vx_min, -0.1), away * rng.uniform(0.0, 0.5) * lim.vy_max, 0.0]
        self.swerve_cmd = np.array(cmd, dtype=float)
        self.mode, self.mode_left_s = "swerve", rng.uniform(*self.cfg.near_miss_swerve_s)

    def _start_recovery(self) -> None:
        self.mode, self.mode_left_s = "recover", self.cfg.recovery_s
        self.recovery_cmd = np.array([-0.3, self.rng.choice([-1.0, 1.0]) * self.rng.uniform(0.0, 0.3), 0.0])
        self.recoveries += 1
        self._stuck_detector.reset()
