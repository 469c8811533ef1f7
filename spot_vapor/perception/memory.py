"""Terrain memory: what the LiDAR has shown during this run, kept in the odom frame.

The robot-centric maps (costmaps.py) hold one scan. Two things need more than one scan:

- Low solids. A fallen branch 0.15 m high drops below the VLP-16's lowest ring (-15 degrees) about 1.7 m ahead of
  Spot, exactly when it starts to matter; the admissible velocities (control/admissible.py) must keep avoiding what
  they can no longer see. So every bright return close to the ground is remembered as solid.
- Dead ends. A thicket's far wall is seen from afar, and a local planner that only looks 5 m ahead drives into
  its mouth; the route planner (control/route.py) plans over everything seen so far.

Per odom-frame cell (``cell_size_m``, the perception maps' beta) over a box around the start and the goal
(``margin_m`` on every side; returns outside it are not kept):

- ``bright_low_hits``: returns at most ``low_max_m`` above the ground with intensity >= ``solid_intensity`` x i_m,
  counted over the run. In the simulator's materials (world-format.md) such returns come from trees and walls only:
  grass (0.25), bushes (0.55) and vines (0.65) never reach 0.72 x 255 near the ground (measured on scenario 4's
  branches: docs/control.md).
- ``elevated_intensity``: mean intensity of the returns higher than ``low_max_m`` in the LAST scan that had such
  returns in the cell (vegetation moves and gets pushed down: the latest look wins).
- ``ground_seen``: the cell had a return at most ``low_min_m`` above the ground (a ray reached the ground there).
- ``shadow``: the cell lies up to ``shadow_m`` behind a dense return, seen from where the robot stood. The LiDAR only
  sees a thicket's face; without this a route planner takes the unseen inside of a bush wall for open ground.

A cell is **solid** when it has ``min_solid_hits`` bright low returns, or its elevated mean intensity is
>= ``solid_intensity`` x i_m (a trunk); **dense** (bush, vine) when its elevated mean intensity is >=
``dense_intensity`` x i_m, or it is in a dense return's shadow and was never seen otherwise. Unseen cells are
neither. Cells where the robot got stuck (``mark_dense``, control/recovery.py) are dense too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spot_vapor.perception.config import MemoryConfig, RobotBoxConfig
from spot_vapor.perception.costmaps import INTENSITY_MAX, cell_centers, on_robot_mask


@dataclass(frozen=True)
class GridFrame:
    """An axis-aligned odom-frame grid: cell (j, i) covers x in [x0 + i c, x0 + (i+1) c), y in [y0 + j c, ...).
    Rows j run along y, columns i along x (like an image of the ground seen from above)."""

    x0: float
    y0: float
    cell: float
    ny: int
    nx: int

    def index(self, x, y):
        """(j, i) int arrays of odom points and a bool array: inside the grid."""
        i = np.floor((np.asarray(x, dtype=np.float64) - self.x0) / self.cell).astype(np.intp)
        j = np.floor((np.asarray(y, dtype=np.float64) - self.y0) / self.cell).astype(np.intp)
        inside = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
        return j, i, inside

    def center(self, j, i):
        """Odom (x, y) of cell centres."""
        return self.x0 + (np.asarray(i) + 0.5) * self.cell, self.y0 + (np.asarray(j) + 0.5) * self.cell


def odom_points(points: np.ndarray, x: float, y: float, yaw: float, robot_box: RobotBoxConfig):
    """Body-frame LiDAR points (N, 4) -> odom x (K,), y (K,), body z (K,), intensity (K,) of the finite points
    outside the robot's own box (the same points the cost maps use)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 4)
    px, py, pz, pi = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    # Column by column: a row-wise all() over (N, 3) and a 2-D boolean index made this 1.8 ms, now 0.4 ms
    # for a 28,800-point scan.
    keep = np.isfinite(px) & np.isfinite(py) & np.isfinite(pz) & ~on_robot_mask(px, py, pz, robot_box)
    px, py = px[keep], py[keep]
    c, s = math.cos(yaw), math.sin(yaw)
    return x + c * px - s * py, y + s * px + c * py, pz[keep], pi[keep]


class TerrainMemory:
    """``reset(start_xy, goal_xy)`` then ``update(state, scan)`` every tick; ``solid`` / ``dense`` (ny, nx) bool
    grids in ``frame``; ``solid_in_body(x, y, yaw, n, beta)`` resamples the solid cells into a robot-centric grid."""

    def __init__(self, config: MemoryConfig, robot_box: RobotBoxConfig, ground_z_m: float, cell_size_m: float):
        self.config, self.robot_box, self.ground_z = config, robot_box, float(ground_z_m)
        self.cell = float(cell_size_m)
        self.frame: GridFrame | None = None
        self.last_scan_time = math.nan

    def reset(self, start_xy, goal_xy) -> None:
        m, c = self.config.margin_m, self.cell
        (sx, sy), (gx, gy) = (float(v) for v in start_xy), (float(v) for v in goal_xy)
        x0, y0 = min(sx, gx) - m, min(sy, gy) - m
        nx = int(math.ceil((max(sx, gx) + m - x0) / c))
        ny = int(math.ceil((max(sy, gy) + m - y0) / c))
        self.frame = GridFrame(x0, y0, c, ny, nx)
        self.bright_low_hits = np.zeros((ny, nx), dtype=np.int32)
        self.elevated_intensity = np.full((ny, nx), np.nan, dtype=np.float32)
        self.ground_seen = np.zeros((ny, nx), dtype=bool)
        self.shadow = np.zeros((ny, nx), dtype=bool)
        self.marked = np.zeros((ny, nx), dtype=bool)
        self.last_scan_time = math.nan

    def update(self, state, scan) -> None:
        """Add one scan taken at ``state``'s pose (once per scan: a scan seen again is skipped)."""
        if self.frame is None:
            raise RuntimeError("TerrainMemory.update called before reset(start_xy, goal_xy)")
        if scan is None or not state.is_finite() or scan.time_s == self.last_scan_time:
            return
        self.last_scan_time = scan.time_s
        cfg, f = self.config, self.frame
        x, y, z, intensity = odom_points(scan.points, state.x, state.y, state.yaw, self.robot_box)
        j, i, inside = f.index(x, y)
        above = z - self.ground_z
        with np.errstate(invalid="ignore"):
            bright = intensity >= cfg.solid_intensity * INTENSITY_MAX     # NaN intensity: never bright
        low = above <= cfg.low_max_m
        flat = j * f.nx + i
        size = f.ny * f.nx
        hits = inside & low & bright & (above >= cfg.low_min_m)
        self.bright_low_hits += np.bincount(flat[hits], minlength=size).reshape(f.ny, f.nx).astype(np.int32)
        elevated = inside & ~low & np.isfinite(intensity)
        counts = np.bincount(flat[elevated], minlength=size)
        sums = np.bincount(flat[elevated], weights=intensity[elevated], minlength=size)
        seen = counts > 0
        self.elevated_intensity.reshape(-1)[seen] = (sums[seen] / counts[seen]).astype(np.float32)
        self.ground_seen.reshape(-1)[flat[inside & (above < cfg.low_min_m)]] = True
        with np.errstate(invalid="ignore"):
            dense = elevated & (intensity >= cfg.dense_intensity * INTENSITY_MAX)
        if dense.any() and cfg.shadow_m > 0:
            xd, yd = x[dense], y[dense]
            dx, dy = xd - state.x, yd - state.y
            r = np.maximum(np.hypot(dx, dy), 1e-6)
            steps = np.arange(f.cell, cfg.shadow_m + 1e-9, f.cell)        # one cell at a time behind the face
            sj, si, s_in = f.index(xd[:, None] + (dx / r)[:, None] * steps, yd[:, None] + (dy / r)[:, None] * steps)
            self.shadow[sj[s_in], si[s_in]] = True

    def mark_dense(self, xy: np.ndarray) -> None:
        """Mark the cells under odom points (K, 2) as dense (what the robot got stuck in: control/recovery.py)."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        j, i, inside = self.frame.index(pts[:, 0], pts[:, 1])
        self.marked[j[inside], i[inside]] = True

    @property
    def solid(self) -> np.ndarray:
        """(ny, nx) bool: remembered solid cells."""
        cfg = self.config
        with np.errstate(invalid="ignore"):
            trunk = self.elevated_intensity >= cfg.solid_intensity * INTENSITY_MAX
        return (self.bright_low_hits >= cfg.min_solid_hits) | trunk

    @property
    def dense(self) -> np.ndarray:
        """(ny, nx) bool: remembered dense vegetation (bushes, vines) that is not solid."""
        with np.errstate(invalid="ignore"):
            dense = self.elevated_intensity >= self.config.dense_intensity * INTENSITY_MAX
        unseen = np.isnan(self.elevated_intensity) & ~self.ground_seen
        return (dense | self.marked | (self.shadow & unseen)) & ~self.solid

    def solid_in_body(self, x: float, y: float, yaw: float, n: int, beta: float) -> np.ndarray:
        """(n, n) bool robot-centric grid (costmaps.py layout) of the remembered solid cells, for a robot at odom
        pose (x, y, yaw): each body cell takes the memory cell under its centre."""
        out = np.zeros((n, n), dtype=bool)
        if self.frame is None:
            return out
        xs, ys = cell_centers(n, beta)
        bx, by = np.meshgrid(xs, ys, indexing="ij")          # (n, n): rows along body x, columns along body y
        c, s = math.cos(yaw), math.sin(yaw)
        j, i, inside = self.frame.index(x + c * bx - s * by, y + s * bx + c * by)
        solid = self.solid
        out[inside] = solid[j[inside], i[inside]]
        return out
