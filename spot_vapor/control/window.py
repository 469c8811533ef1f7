"""The velocity space V_s, the reachable window V_r and the candidate grid (paper section III.E).

V_s = {vx_min <= vx <= vx_max, |vy| <= vy_max, |wz| <= wz_max} (the official code's asymmetric vx limits).
V_r = [c - a dt, c + a dt] per axis around the current command c, with a = linear or angular acceleration limit.
Candidates are a regular grid over V_s ∩ V_r in the plane the context switch chose (eq. 11):
holonomic -> (vx, vy, 0), non-holonomic -> (vx, 0, wz); the omitted axis is set to zero, which the default limits
always make reachable within dt (vy_max 0.5 <= 1.0 * 0.5; wz_max 0.7 <= 3.2 * 0.5). Zero velocity is always a
candidate, so a scorer can always choose to stop.
"""

from __future__ import annotations

import numpy as np

from spot_vapor.control.admissible import AdmissibleFilter
from spot_vapor.config.control import ControlConfig


def reachable_interval(current: float, lo: float, hi: float, accel: float, dt: float) -> tuple[float, float]:
    """[current - accel dt, current + accel dt] ∩ [lo, hi]. A current value outside [lo, hi] (an external
    command) is first projected into it, so the interval is never empty."""
    c = min(max(current, lo), hi)
    return max(lo, c - accel * dt), min(hi, c + accel * dt)


def clip_to_limits(command, config: ControlConfig) -> np.ndarray:
    """Clamp (3,) vx, vy, wz to V_s."""
    lim = config.limits
    v = np.asarray(command, dtype=np.float64).reshape(3)
    return np.array([np.clip(v[0], lim.vx_min, lim.vx_max),
                     np.clip(v[1], -lim.vy_max, lim.vy_max),
                     np.clip(v[2], -lim.wz_max, lim.wz_max)])


class Planner:
    """Candidate generator. ``plan(obs, current_command, holonomic) -> (K, 3) float32`` vx, vy, wz.

    ``cell_size_m``: the maps' cell size, needed for the admissibility cut; None plans the bare grid."""

    def __init__(self, config: ControlConfig, cell_size_m: float | None = None):
        self.config = config
        self.admissible = AdmissibleFilter(config, cell_size_m) if cell_size_m is not None else None

    def intervals(self, current_command, holonomic: bool) -> dict[str, tuple[float, float]]:
        """The reachable interval of each free axis (the fixed axis is pinned at 0)."""
        lim, win = self.config.limits, self.config.window
        c = np.asarray(current_command, dtype=np.float64).reshape(3)
        out = {"vx": reachable_interval(c[0], lim.vx_min, lim.vx_max, win.linear_accel, win.dt_s)}
        if holonomic:
            out["vy"] = reachable_interval(c[1], -lim.vy_max, lim.vy_max, win.linear_accel, win.dt_s)
        else:
            out["wz"] = reachable_interval(c[2], -lim.wz_max, lim.wz_max, win.angular_accel, win.dt_s)
        return out

    def is_admissible(self, obs, command) -> bool:
        """Whether one (3,) command is still in V_a for this observation (always, without the cut)."""
        if self.admissible is None or obs is None:
            return True
        return bool(self.admissible.mask(obs, np.asarray(command, dtype=np.float64).reshape(1, 3))[0])

    def plan(self, obs, current_command, holonomic: bool) -> np.ndarray:
        """Grid over V_s ∩ V_r, cut to V_a when there is an observation (and a cell size)."""
        win = self.config.window
        iv = self.intervals(current_command, holonomic)
        vx = np.linspace(*iv["vx"], win.samples_vx)
        if holonomic:
            second = np.linspace(*iv["vy"], win.samples_vy)
            gx, gs = np.meshgrid(vx, second, indexing="ij")
            grid = np.stack([gx.ravel(), gs.ravel(), np.zeros(gx.size)], axis=1)
        else:
            second = np.linspace(*iv["wz"], win.samples_wz)
            gx, gs = np.meshgrid(vx, second, indexing="ij")
            grid = np.stack([gx.ravel(), np.zeros(gx.size), gs.ravel()], axis=1)
        grid = np.unique(np.round(grid, 6), axis=0)
        if not np.any(np.all(np.abs(grid) < 1e-9, axis=1)):
            grid = np.vstack([grid, np.zeros((1, 3))])
        if obs is not None and self.admissible is not None:
            grid = grid[self.admissible.mask(obs, grid)]
        return grid.astype(np.float32)
