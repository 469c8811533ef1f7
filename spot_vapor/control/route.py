"""The route planner: a sub-goal for the local planner, from a grid search over the terrain memory.

VAPOR scores what its 10 m maps show; a wall or a row of trunks whose gap lies beyond them draws every local method
into a dead end. Field stacks pair the local controller with a global planner over an accumulated map (Nav2: a
global costmap and planner, DWB following its path); this is that layer, kept small, and it knows only what is
solid. Whether to go through or around grass, bushes and vines, and in which motion mode, is the critic's and the
context switch's to decide (paper eqs. 11-12); the route sets no cost for any kind of vegetation.

- Cost per metre of each memory cell (perception/memory.py): 1 everywhere (open ground, vegetation, unseen);
  ``blocked_cost`` within ``clearance_m`` of a solid (trunks, walls, rocks, and everything outside the geofence:
  perception/geofence.py) and on the cells where this run got stuck (control/recovery.py). Finite, so a robot
  already too close can still leave.
- Every ``replan_period_s``: Dijkstra (scipy) from the goal over the 8-connected grid gives every cell's cost-to-go;
  the cells of the path followed last time cost ``hysteresis`` less, so two routes of equal cost (the two sides of
  a tree) do not take turns.
- The sub-goal is the farthest point, at most ``lookahead_m`` along the descent of the cost-to-go from the robot's
  cell, that the robot can see in a straight line past solids and stuck cells; never nearer than
  ``min_lookahead_m`` along the route. The goal itself when the route reaches it within that and it is in sight
  (a goal behind a trunk 1 m ahead is not: the critic would rather stand still than drive at the trunk). A
  sub-goal nearer than ``subgoal_distance_m`` then moves out on its bearing as far as it stays in sight. The goal
  map is drawn to it; the critic, V_a and the end checks are unchanged.

Without a memory, or with the robot outside the memory's box, the sub-goal is the goal.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from spot_vapor.config.control import RouteConfig

NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def grid_graph(cost: np.ndarray, cell_m: float):
    """8-connected graph over a (ny, nx) cost-per-metre grid: an edge costs its length times the mean cost of its two
    cells. Returns a CSR matrix over flat indices j * nx + i."""
    ny, nx = cost.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    flat = cost.ravel()
    rows, cols, weights = [], [], []
    for dj, di in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a_cols = slice(0, nx - di) if di >= 0 else slice(-di, nx)
        b_cols = slice(di, nx) if di >= 0 else slice(0, nx + di)
        a, b = idx[0:ny - dj, a_cols].ravel(), idx[dj:ny, b_cols].ravel()
        w = 0.5 * (flat[a] + flat[b]) * cell_m * math.hypot(dj, di)
        rows += [a, b]
        cols += [b, a]
        weights += [w, w]
    n = ny * nx
    return coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()


def cost_to_go(graph, shape: tuple[int, int], j: int, i: int) -> np.ndarray:
    """(ny, nx) cost of the cheapest path from every cell to cell (j, i)."""
    ny, nx = shape
    return dijkstra(graph, directed=False, indices=int(j * nx + i)).reshape(ny, nx)


def descend(ctg: np.ndarray, j: int, i: int, max_cells: int) -> list[tuple[int, int]]:
    """Cells visited from (j, i) stepping to the neighbour of lowest cost-to-go while it decreases (at most
    ``max_cells`` steps); the first element is (j, i)."""
    ny, nx = ctg.shape
    path = [(j, i)]
    for _ in range(max_cells):
        best, here = None, ctg[j, i]
        for dj, di in NEIGHBOURS:
            jj, ii = j + dj, i + di
            if 0 <= jj < ny and 0 <= ii < nx and ctg[jj, ii] < here:
                best, here = (jj, ii), ctg[jj, ii]
        if best is None:
            break
        j, i = best
        path.append(best)
    return path


def blocked_cells(solid: np.ndarray, stuck: np.ndarray, cell_m: float, config: RouteConfig) -> np.ndarray:
    """(ny, nx) bool: the cells within ``clearance_m`` of a solid (metres from cell centre to a solid cell's
    centre), and the stuck cells. The route pays ``blocked_cost`` there, and a straight line to the sub-goal must
    not cross them."""
    blocked = stuck.copy()
    if solid.any():
        blocked |= distance_transform_edt(~solid) * cell_m <= config.clearance_m
    return blocked


def route_cost(blocked: np.ndarray, config: RouteConfig) -> np.ndarray:
    """(ny, nx) cost per metre (module docstring): 1, or ``blocked_cost`` on the blocked cells."""
    return np.where(blocked, config.blocked_cost, 1.0)


class RoutePlanner:
    """``subgoal(memory, x, y, goal_xy, now_s) -> (x, y)`` in odom, once per tick; replans every
    ``replan_period_s``. ``path`` holds the last route (odom (P, 2) cell centres) for telemetry and plots."""

    def __init__(self, config: RouteConfig):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._ctg = None
        self._blockers = None
        self._next_plan_s = -math.inf
        self._last_path_cells: list[tuple[int, int]] = []
        self.path = np.empty((0, 2))
        self.replans = 0

    def replan_now(self) -> None:
        """Replan at the next ``subgoal`` call (the memory changed: control/recovery.py)."""
        self._next_plan_s = -math.inf

    def subgoal(self, memory, x: float, y: float, goal_xy, now_s: float) -> tuple[float, float]:
        goal = (float(goal_xy[0]), float(goal_xy[1]))
        if not self.config.enabled or memory is None or memory.frame is None:
            return goal
        frame = memory.frame
        (rj, ri, r_in), (gj, gi, g_in) = frame.index(x, y), frame.index(*goal)
        if not (r_in and g_in):
            return goal
        rj, ri, gj, gi = int(rj), int(ri), int(gj), int(gi)
        if self._ctg is None or now_s >= self._next_plan_s:
            self._blockers = blocked_cells(memory.solid, memory.stuck, frame.cell, self.config)
            cost = route_cost(self._blockers, self.config)
            for j, i in self._last_path_cells:
                cost[j, i] *= 1.0 - self.config.hysteresis
            self._ctg = cost_to_go(grid_graph(cost, frame.cell), cost.shape, gj, gi)
            self._next_plan_s = now_s + self.config.replan_period_s
            self.replans += 1
            self._last_path_cells = descend(self._ctg, rj, ri, frame.ny * frame.nx)
            px, py = frame.center(*np.array(self._last_path_cells).T)
            self.path = np.stack([px, py], axis=1)
        steps = descend(self._ctg, rj, ri, int(math.ceil(self.config.lookahead_m / frame.cell)) * 2)
        target, travelled, (j0, i0) = steps[0], 0.0, steps[0]
        for j, i in steps[1:]:
            travelled += frame.cell * math.hypot(j - j0, i - i0)
            j0, i0 = j, i
            if travelled > self.config.lookahead_m:
                break
            if travelled <= self.config.min_lookahead_m or self._in_sight(frame, x, y, j, i):
                target = (j, i)
            else:
                break
        if target == (gj, gi) and self._in_sight(frame, x, y, gj, gi, goal):
            return goal
        sx, sy = frame.center(*target)
        reach = self.config.subgoal_distance_m
        d = math.hypot(sx - x, sy - y)
        if 1e-6 < d < reach and math.hypot(goal[0] - x, goal[1] - y) > reach:
            # The critic was trained on goals metres away: a carrot 1 m off gives it little to go by. Keep the
            # bearing and move the point out, as far as it stays in sight, up to subgoal_distance_m.
            ux, uy = (sx - x) / d, (sy - y) / d
            for dist in np.arange(d + frame.cell, reach + 1e-9, frame.cell):
                px, py = x + ux * dist, y + uy * dist
                pj, pi, inside = frame.index(px, py)
                if not (inside and self._in_sight(frame, x, y, int(pj), int(pi), (px, py))):
                    break
                sx, sy = px, py
        return float(sx), float(sy)

    def _in_sight(self, frame, x: float, y: float, j: int, i: int, point=None) -> bool:
        """Whether the segment from (x, y) to cell (j, i) (or to ``point`` in it) crosses no sight blocker (beyond
        the first 0.5 m, where the robot may already stand in a bush's edge)."""
        cx, cy = frame.center(j, i) if point is None else point
        length = math.hypot(cx - x, cy - y)
        along = np.arange(0.5, length, frame.cell / 2)
        if along.size == 0:
            return True
        sj, si, inside = frame.index(x + (cx - x) * along / length, y + (cy - y) * along / length)
        if not inside.all():
            return False
        return not bool(self._blockers[sj, si].any())
