"""Admissible velocities (Fox et al. 1997, the V_a of the dynamic window): the planner drops candidates that would
carry Spot into a SOLID obstacle before it could stop.

VAPOR's premise (paper section III.C) is that LiDAR intensity tells pliable vegetation from solid obstacles: grass
(reflectivity ~0.25), bushes (~0.55) and vines (~0.65) return less than tree trunks, walls and rocks (0.8-0.9).
The context switch (eq. 11) calls intensities in [0.5, 0.75] i_m vegetation; here a map cell is SOLID when its mean
return intensity (``Observation.mean_intensity``) is at least ``solid_intensity`` x i_m (default 0.75: above the
vegetation band). Height is not used: at close range the VLP-16's +15 degree top ring sees a trunk no higher than a
bush (0.2 m mount + tan 15 deg x 1.5 m = 1.0 m at 1.5 m), so the height map cannot tell them apart.

A candidate (vx, vy, wz) is admissible when Spot's footprint stays clear of every solid cell while it holds the
candidate for one command period (``control.window.dt_s``) and then for the time it needs to brake
(|v| / linear_accel, |wz| / angular_accel), traced at constant velocity (an over-estimate of the braking path,
so the test errs on the safe side). The footprint is ``footprint_circles`` circles of ``footprint_radius_m`` along
the body's x axis (default three: centres -0.35, 0, +0.35 m, radius 0.28 m, covering Spot's 1.1 m x 0.5 m body
and a 3 cm margin); a solid cell is a disc of a quarter cell around its centre, and no footprint circle's centre
may enter a solid cell. When the footprint already overlaps a solid (noise, or a trunk seen late), a candidate is
admissible when it comes no more than GRAZE_TOLERANCE_M closer, so the robot can always back away or glide along.
Zero velocity is always admissible. The scorer then picks among what is left (eq. 12 argmax over V_r ∩ V_a).

A low log closer than ~1.7 m is below the VLP-16's lowest ring: the solid cells also include the terrain memory's
(``Observation.remembered_solid``, perception/memory.py), which keeps a branch seen from further away.
"""

from __future__ import annotations

import numpy as np

from spot_vapor.control.arcs import lookup, rollout
from spot_vapor.control.config import ControlConfig
from spot_vapor.perception.costmaps import cell_centers

TRACE_RATE_HZ = 20.0     # footprint checks per second along an arc (0.035 m apart at 0.7 m/s)
SOLID_CELL_RADIUS = 0.25  # a solid cell is a disc of this many cells around its centre
GRAZE_TOLERANCE_M = 0.02  # overlapping already: a candidate may come this much closer (gliding along a trunk)


def solid_cells(mean_intensity: np.ndarray, threshold: float) -> np.ndarray:
    """(n, n) bool: cells whose mean return intensity (0..255, NaN = no return) is >= threshold."""
    mi = np.asarray(mean_intensity, dtype=np.float64)
    return np.isfinite(mi) & (mi >= threshold)


def footprint_offsets(config) -> np.ndarray:
    """(C,) body-x offsets (m) of the footprint circles' centres."""
    c = config.footprint_circles
    return np.linspace(-config.footprint_half_length_m, config.footprint_half_length_m, c) if c > 1 else np.zeros(1)


class AdmissibleFilter:
    """``mask(obs, candidates) -> (K,) bool``: which candidates Spot can execute and still stop short of a solid."""

    def __init__(self, config: ControlConfig, cell_size_m: float):
        self.config = config.admissible
        self.window = config.window
        self.intensity_max = config.context.intensity_max
        self.cell_size_m = cell_size_m
        self.offsets = footprint_offsets(self.config)

    def stopping_horizon(self, candidates: np.ndarray) -> float:
        """Seconds every candidate is traced for: one command period, then the braking time of the fastest."""
        win = self.window
        speed = np.hypot(candidates[:, 0], candidates[:, 1])
        return win.dt_s + max(float(np.max(speed, initial=0.0)) / win.linear_accel,
                              float(np.max(np.abs(candidates[:, 2]), initial=0.0)) / win.angular_accel)

    def clearance(self, solid_xy: np.ndarray, candidates: np.ndarray,
                  solid: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """((K,) smallest footprint clearance (m) along each candidate's stopping arc, clearance now).

        With the (n, n) ``solid`` grid, an arc on which a footprint circle's centre enters a solid cell it did not
        start in gets clearance -inf: disc distances alone would let a circle cross a thick block of solid cells
        (the distance to the nearest cell centre does not grow with depth).

        ``solid_xy`` (S, 2): body-frame centres (m) of the solid cells, each taken as a disc of a quarter cell. Exact
        point distances rather than a distance transform, so clearance keeps falling as the footprint moves into
        a solid it already overlaps (a distance transform reads 0 everywhere inside)."""
        cfg = self.config
        c = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
        xy, yaw = rollout(c, self.stopping_horizon(c), TRACE_RATE_HZ)                                   # (K, T, 2), (K, T)
        ox = self.offsets[None, None, :]
        centres = np.stack([xy[..., 0:1] + ox * np.cos(yaw)[..., None],
                            xy[..., 1:2] + ox * np.sin(yaw)[..., None]], axis=-1)     # (K, T, C, 2)
        # A solid cell counts as a disc of a quarter cell around its centre: its returns lie on the object's
        # surface somewhere in the cell, so the centre is within half a cell of them either way; a full half-cell
        # disc on top of the footprint's margin made a 1.1 m gap between two trunks impassable.
        reach = SOLID_CELL_RADIUS * self.cell_size_m + cfg.footprint_radius_m
        gap = np.sqrt(((centres[..., None, :] - solid_xy) ** 2).sum(-1)).min(-1) - reach   # (K, T, C)
        here = np.stack([self.offsets, np.zeros_like(self.offsets)], axis=-1)
        now = float(np.sqrt(((here[:, None, :] - solid_xy) ** 2).sum(-1)).min()) - reach
        along = gap.min(axis=(1, 2))
        if solid is not None:
            grid = np.asarray(solid, dtype=np.float64)
            inside_now = lookup(grid, here, self.cell_size_m, outside=0.0) > 0          # (C,)
            enters = (lookup(grid, centres, self.cell_size_m, outside=0.0) > 0) & ~inside_now
            along = np.where(enters.any(axis=(1, 2)), -np.inf, along)
        return along, now

    def mask(self, obs, candidates: np.ndarray) -> np.ndarray:
        c = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
        keep = np.ones(len(c), dtype=bool)
        if not self.config.enabled or len(c) == 0:
            return keep
        solid = solid_cells(obs.mean_intensity, self.config.solid_intensity * self.intensity_max)
        if obs.remembered_solid is not None:   # what the scan no longer shows (a branch under the lowest ring)
            solid = solid | obs.remembered_solid
        rows, cols = np.nonzero(solid)
        xs, ys = cell_centers(solid.shape[0], self.cell_size_m)
        solid_xy = np.stack([xs[rows], ys[cols]], axis=1)
        # Only solids the footprint could reach this tick matter: the fastest arc's traced path plus the body,
        # with 1 m of slack.
        travel = float(np.hypot(c[:, 0], c[:, 1]).max()) * self.stopping_horizon(c)
        reach = travel + self.offsets.max() + self.config.footprint_radius_m + self.cell_size_m
        solid_xy = solid_xy[np.hypot(solid_xy[:, 0], solid_xy[:, 1]) <= reach + 1.0]
        if len(solid_xy) == 0:
            return keep
        along, now = self.clearance(solid_xy, c, solid)
        keep = along >= (0.0 if now >= 0.0 else now - GRAZE_TOLERANCE_M) - 1e-9
        keep |= np.all(np.abs(c) < 1e-9, axis=1)       # standing still is always allowed
        return keep
