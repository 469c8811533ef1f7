"""Terrain memory: what the LiDAR has shown during this run, kept in the odom frame.

The robot-centric maps (costmaps.py) hold one scan. Two things need more than one scan:

- Low solids. A fallen branch 0.15 m high drops below the VLP-16's lowest ring (-15 degrees) about 1.7 m ahead of
  Spot, exactly when it starts to matter; the admissible velocities (control/admissible.py) must keep avoiding what
  they can no longer see. So every bright return close to the ground is remembered as solid.
- Dead ends. A thicket's far wall is seen from afar, and a local planner that only looks 5 m ahead drives into
  its mouth; the route planner (control/route.py) plans over everything seen so far.

Per odom-frame cell (``cell_size_m``, the perception maps' beta) over a box around the start and the goal
(``margin_m`` on every side; returns outside it are not kept). The box is at most ``max_size_m`` per side, whatever
the goal's distance: toward a goal farther than that it covers the start and the first part of the straight way to
the goal (the route planner then hands the goal itself to the local planner, control/route.py):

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
neither. Cells where the robot got stuck (``mark_stuck``, control/recovery.py) are kept apart, in ``stuck``.

With a geofence (perception/geofence.py, in odom), every cell outside it is solid too, on and off the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from spot_vapor.config.perception import MemoryConfig, RobotBoxConfig
from spot_vapor.perception.costmaps import INTENSITY_MAX, cell_centers, robot_box_bounds
from spot_vapor.perception.geofence import Geofence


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

    def as_array(self) -> np.ndarray:
        """[x0, y0, cell, ny, nx] float64, as the kernels below take the frame."""
        return np.array([self.x0, self.y0, self.cell, self.ny, self.nx], dtype=np.float64)

    def center(self, j, i):
        """Odom (x, y) of cell centres."""
        return self.x0 + (np.asarray(i) + 0.5) * self.cell, self.y0 + (np.asarray(j) + 0.5) * self.cell


class TerrainMemory:
    """``reset(start_xy, goal_xy[, geofence])`` then ``update(state, scan)`` every tick; ``solid`` / ``dense`` /
    ``stuck`` (ny, nx) bool grids in ``frame``; ``solid_in_body(x, y, yaw, n, beta)`` resamples the solid cells into
    a robot-centric grid."""

    def __init__(self, config: MemoryConfig, robot_box: RobotBoxConfig, ground_z_m: float, cell_size_m: float):
        self.config, self.ground_z = config, float(ground_z_m)
        self._box = robot_box_bounds(robot_box)
        self.cell = float(cell_size_m)
        self.frame: GridFrame | None = None
        self.geofence: Geofence | None = None
        self.last_scan_time = math.nan
        _compile_kernel()

    def reset(self, start_xy, goal_xy, geofence: Geofence | None = None) -> None:
        """A new run from ``start_xy`` to ``goal_xy`` (odom); ``geofence`` in odom, or None for no fence."""
        m, c = self.config.margin_m, self.cell
        (sx, sy), (gx, gy) = (float(v) for v in start_xy), (float(v) for v in goal_xy)
        reach = max(abs(gx - sx), abs(gy - sy))
        if reach > self.config.max_size_m - 2 * m:      # bounded memory: cover the way toward a far goal
            shrink = (self.config.max_size_m - 2 * m) / reach
            gx, gy = sx + (gx - sx) * shrink, sy + (gy - sy) * shrink
        x0, y0 = min(sx, gx) - m, min(sy, gy) - m
        nx = int(math.ceil((max(sx, gx) + m - x0) / c))
        ny = int(math.ceil((max(sy, gy) + m - y0) / c))
        self.frame = GridFrame(x0, y0, c, ny, nx)
        self.bright_low_hits = np.zeros((ny, nx), dtype=np.int32)
        self.elevated_intensity = np.full((ny, nx), np.nan, dtype=np.float32)
        self.ground_seen = np.zeros((ny, nx), dtype=bool)
        self.shadow = np.zeros((ny, nx), dtype=bool)
        self.marked = np.zeros((ny, nx), dtype=bool)
        self.geofence = geofence
        if geofence is None:
            self.outside = np.zeros((ny, nx), dtype=bool)
        else:
            cx, cy = self.frame.center(*np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij"))
            self.outside = ~geofence.inside(cx, cy)
        self.last_scan_time = math.nan

    def update(self, state, scan) -> None:
        """Add one scan taken at ``state``'s pose (once per scan: a scan seen again is skipped)."""
        if self.frame is None:
            raise RuntimeError("TerrainMemory.update called before reset(start_xy, goal_xy)")
        if scan is None or not state.is_finite() or scan.time_s == self.last_scan_time:
            return
        self.last_scan_time = scan.time_s
        cfg, f = self.config, self.frame
        steps = np.arange(f.cell, cfg.shadow_m + 1e-9, f.cell) if cfg.shadow_m > 0 else np.zeros(0)
        _accumulate_scan(
            np.ascontiguousarray(np.asarray(scan.points, dtype=np.float32).reshape(-1, 4)),
            np.array([state.x, state.y, math.cos(state.yaw), math.sin(state.yaw)]), self._box, f.as_array(),
            np.array([self.ground_z, cfg.low_min_m, cfg.low_max_m, cfg.solid_intensity * INTENSITY_MAX,
                      cfg.dense_intensity * INTENSITY_MAX], dtype=np.float64),
            steps, self.bright_low_hits.reshape(-1), self.elevated_intensity.reshape(-1),
            self.ground_seen.reshape(-1), self.shadow.reshape(-1))

    def mark_stuck(self, xy: np.ndarray) -> None:
        """Mark the cells under odom points (K, 2) as where the robot got stuck (control/recovery.py)."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        j, i, inside = self.frame.index(pts[:, 0], pts[:, 1])
        self.marked[j[inside], i[inside]] = True

    @property
    def solid(self) -> np.ndarray:
        """(ny, nx) bool: remembered solid cells."""
        cfg = self.config
        with np.errstate(invalid="ignore"):
            trunk = self.elevated_intensity >= cfg.solid_intensity * INTENSITY_MAX
        return (self.bright_low_hits >= cfg.min_solid_hits) | trunk | self.outside

    @property
    def dense(self) -> np.ndarray:
        """(ny, nx) bool: remembered dense vegetation (bushes, vines) that is not solid."""
        with np.errstate(invalid="ignore"):
            dense = self.elevated_intensity >= self.config.dense_intensity * INTENSITY_MAX
        unseen = np.isnan(self.elevated_intensity) & ~self.ground_seen
        return (dense | (self.shadow & unseen)) & ~self.solid

    @property
    def stuck(self) -> np.ndarray:
        """(ny, nx) bool: where the robot got stuck during this run (``mark_stuck``)."""
        return self.marked

    def solid_in_body(self, x: float, y: float, yaw: float, n: int, beta: float) -> np.ndarray:
        """(n, n) bool robot-centric grid (costmaps.py layout) of the remembered solid cells, for a robot at odom
        pose (x, y, yaw): each body cell takes the memory cell under its centre."""
        if self.frame is None:
            return np.zeros((n, n), dtype=bool)
        xs, ys = cell_centers(n, beta)
        solid = _resample_solid(xs, ys, np.array([x, y, math.cos(yaw), math.sin(yaw)]), self.frame.as_array(),
                                self.solid)
        if self.geofence is not None:      # off the memory's grid too: the fence is known everywhere
            solid |= self.geofence.outside_in_body(x, y, yaw, n, beta)
        return solid


@njit(cache=True, nogil=True)
def _resample_solid(xs, ys, pose, frame, solid):
    """TerrainMemory.solid_in_body's loop: (n, n) body cells (centres xs along body x, ys along body y), each
    taking the ``solid`` (ny, nx) memory cell under its centre (GridFrame.index's arithmetic); cells off the
    memory's grid are not solid."""
    rx, ry, c, s = pose[0], pose[1], pose[2], pose[3]
    x0, y0, cell, ny, nx = frame[0], frame[1], frame[2], int(frame[3]), int(frame[4])
    out = np.zeros((xs.shape[0], ys.shape[0]), dtype=np.bool_)
    for row in range(xs.shape[0]):
        for col in range(ys.shape[0]):
            i = np.floor((rx + c * xs[row] - s * ys[col] - x0) / cell)
            j = np.floor((ry + s * xs[row] + c * ys[col] - y0) / cell)
            if 0 <= i < nx and 0 <= j < ny:
                out[row, col] = solid[int(j), int(i)]
    return out


def _compile_kernel() -> None:
    """Compile the scan kernels now (about a second once per process, less from numba's disk cache), not at the
    first scan of a run, where the robot would wait on it. Later calls cost microseconds."""
    f64 = np.zeros(5)
    _accumulate_scan(np.zeros((0, 4), dtype=np.float32), np.zeros(4), np.zeros(6, dtype=np.float32), f64, f64,
                     np.zeros(0), np.zeros(1, dtype=np.int32), np.zeros(1, dtype=np.float32), np.zeros(1, dtype=bool),
                     np.zeros(1, dtype=bool))
    _resample_solid(np.zeros(1), np.zeros(1), np.zeros(4), np.ones(5), np.zeros((1, 1), dtype=bool))


@njit(cache=True, nogil=True)
def _accumulate_scan(points, pose, box, frame, thresholds, steps, bright_low_hits, elevated_intensity, ground_seen,
                     shadow):
    """One scan into the memory, in one pass over the points (the numpy version took 2-3 ms a scan in some 60
    whole-array operations; this one about 1 ms, with bit-identical grids).

    points (N, 4) float32 body-frame x, y, z, intensity; pose [x, y, cos yaw, sin yaw] (odom); box the robot's
    own box [x_min, x_max, y_min, y_max, z_min, z_max] float32 (compared in the points' precision, as the cost
    maps do); frame [x0, y0, cell, ny, nx]; thresholds [ground_z, low_min, low_max, bright, dense] (m, m, m,
    0..255, 0..255); steps (S,) the shadow's distances behind a dense return (m). The grids are the flat (ny * nx)
    views of TerrainMemory's."""
    rx, ry, c, s = pose[0], pose[1], pose[2], pose[3]
    x0, y0, cell, ny, nx = frame[0], frame[1], frame[2], int(frame[3]), int(frame[4])
    ground_z, low_min, low_max, bright, dense = thresholds[0], thresholds[1], thresholds[2], thresholds[3], \
        thresholds[4]
    step_cells = steps / cell
    sums = np.zeros(ny * nx)                       # this scan's elevated returns per cell
    counts = np.zeros(ny * nx, dtype=np.int64)
    for k in range(points.shape[0]):
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        if not np.isfinite(px + py + pz):          # NaN or inf in any coordinate makes the sum non-finite
            continue
        if box[0] <= px <= box[1] and box[2] <= py <= box[3] and box[4] <= pz <= box[5]:
            continue                               # the robot's own body and legs
        bx, by = np.float64(px), np.float64(py)    # float64 from here: odom coordinates far from the origin
        x = rx + c * bx - s * by
        y = ry + s * bx + c * by
        col_f, row_f = (x - x0) / cell, (y - y0) / cell    # position in cells
        col, row = np.floor(col_f), np.floor(row_f)
        if not (0 <= col < nx and 0 <= row < ny):
            continue                               # outside the start-goal box: not kept
        cell_index = int(row) * nx + int(col)
        above = np.float64(pz) - ground_z
        intensity = np.float64(points[k, 3])       # NaN (no intensity) is never bright, dense or elevated
        low = above <= low_max
        if low and intensity >= bright and above >= low_min:
            bright_low_hits[cell_index] += 1
        if above < low_min:
            ground_seen[cell_index] = True
        if low or not np.isfinite(intensity):
            continue
        sums[cell_index] += intensity              # elevated returns: this scan's mean intensity per cell
        counts[cell_index] += 1
        if intensity >= dense:                     # shadow: the cells behind, along the ray from the robot
            dx, dy = x - rx, y - ry
            r = max(math.hypot(dx, dy), 1e-6)
            ux, uy = dx / r, dy / r
            for step in step_cells:                # stepped in cells: no division per step (1.3x faster)
                shadow_col = np.floor(col_f + step * ux)
                shadow_row = np.floor(row_f + step * uy)
                if 0 <= shadow_col < nx and 0 <= shadow_row < ny:
                    shadow[int(shadow_row) * nx + int(shadow_col)] = True
    for cell_index in range(sums.shape[0]):
        if counts[cell_index] > 0:                 # the latest look wins
            elevated_intensity[cell_index] = np.float32(sums[cell_index] / counts[cell_index])
