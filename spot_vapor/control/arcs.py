"""Constant-velocity arcs in the body frame and the grid look-ups the planner and DWA make along them.

Shared by the planner's admissible-velocity filter (control/admissible.py) and the DWA baseline (scorers/dwa.py).
Grid convention (perception/costmaps.py): cell (row, col) = (floor(x / beta) + n/2, floor(y / beta) + n/2), body
frame x forward, y left; the robot stands at the corner shared by cells (n/2 - 1 .. n/2, n/2 - 1 .. n/2).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt


def rollout(candidates: np.ndarray, horizon_s: float, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame poses along constant-velocity arcs.

    candidates (K, 3) vx, vy, wz -> (xy (K, T, 2) m, yaw (K, T) rad) at t = dt, 2 dt, ..., T dt = horizon,
    integrated with the mid-step heading (exact enough at 20 Hz).
    """
    c = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
    steps = max(1, int(round(horizon_s * rate_hz)))
    dt = horizon_s / steps
    t = np.arange(1, steps + 1) * dt
    yaw = c[:, 2:3] * t[None, :]
    mid = yaw - 0.5 * c[:, 2:3] * dt
    cos, sin = np.cos(mid), np.sin(mid)
    dx = (c[:, 0:1] * cos - c[:, 1:2] * sin) * dt
    dy = (c[:, 0:1] * sin + c[:, 1:2] * cos) * dt
    return np.stack([np.cumsum(dx, axis=1), np.cumsum(dy, axis=1)], axis=-1), yaw


def obstacle_distance(obstacle: np.ndarray, cell_size_m: float) -> np.ndarray:
    """(n, n) distance (m) from each cell centre to the nearest obstacle cell's edge (``obstacle`` (n, n) bool);
    inf without obstacles."""
    obstacle = np.asarray(obstacle, dtype=bool)
    if not obstacle.any():
        return np.full(obstacle.shape, np.inf)
    return np.maximum(distance_transform_edt(~obstacle) * cell_size_m - 0.5 * cell_size_m, 0.0)


def lookup(grid: np.ndarray, xy: np.ndarray, cell_size_m: float, outside=np.inf) -> np.ndarray:
    """``grid`` (n, n) at body-frame points xy (..., 2) m; points off the map read ``outside``."""
    n = grid.shape[0]
    rows = np.floor(xy[..., 0] / cell_size_m).astype(np.intp) + n // 2
    cols = np.floor(xy[..., 1] / cell_size_m).astype(np.intp) + n // 2
    inside = (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
    out = np.full(xy.shape[:-1], outside, dtype=np.float64)
    out[inside] = grid[rows[inside], cols[inside]]
    return out
