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
from scipy.ndimage import maximum_filter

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

    def overlap(self, solid: np.ndarray, candidates: np.ndarray) -> tuple[np.ndarray, float]:
        """((K,) deepest overlap (m, >= 0) of the footprint with a solid along each candidate's stopping arc, the
        overlap now). ``solid`` (n, n) bool: the solid cells, each a disc of a quarter cell around its centre.

        The overlap is (disc radius + footprint radius) - (distance from a footprint circle's centre to the
        nearest solid centre), where positive. Exact point distances rather than a distance transform, so it keeps
        growing as the footprint moves into a solid it already overlaps (a distance transform reads 0 everywhere
        inside). An arc on which a footprint circle's centre enters a solid cell it did not start in overlaps by
        +inf: disc distances alone would let a circle cross a thick block of solid cells (the distance to the
        nearest cell centre does not grow with depth)."""
        c = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
        grid = np.asarray(solid, dtype=bool)
        xy, yaw = rollout(c, self.stopping_horizon(c), TRACE_RATE_HZ)                    # (K, T, 2), (K, T)
        ox = self.offsets[None, None, :]
        centres = np.stack([xy[..., 0:1] + ox * np.cos(yaw)[..., None],
                            xy[..., 1:2] + ox * np.sin(yaw)[..., None]], axis=-1)     # (K, T, C, 2)
        here = np.stack([self.offsets, np.zeros_like(self.offsets)], axis=-1)           # (C, 2)
        # One search over the traced points and the footprint now (the padded grid is built once).
        overlaps = self._overlap_at(grid, np.concatenate([centres.reshape(-1, 2), here]))
        along = overlaps[:-len(here)].reshape(centres.shape[:-1]).max(axis=(1, 2))
        now = float(overlaps[-len(here):].max())
        solid_f = grid.astype(np.float64)
        inside_now = lookup(solid_f, here, self.cell_size_m, outside=0.0) > 0                          # (C,)
        enters = (lookup(solid_f, centres, self.cell_size_m, outside=0.0) > 0) & ~inside_now
        return np.where(enters.any(axis=(1, 2)), np.inf, along), now

    def _overlap_at(self, grid: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(P,) overlap of a footprint circle centred at each body-frame point (P, 2) with the solid discs.

        Only the solid cells near a point's own cell can reach it: a cell k cells away has its centre at least
        (k - 1/2) cells away, so the cells within k_max = ceil(reach / cell + 1/2) - 1 of it are searched (k_max = 1
        by default: 9 cells) instead of every solid cell (which cost 90 ms a tick once the terrain memory held a few
        hundred)."""
        beta, n = self.cell_size_m, grid.shape[0]
        # A solid cell counts as a disc of a quarter cell around its centre: its returns lie on the object's
        # surface somewhere in the cell, so the centre is within half a cell of them either way; a full half-cell
        # disc on top of the footprint's margin made a 1.1 m gap between two trunks impassable.
        reach = SOLID_CELL_RADIUS * beta + self.config.footprint_radius_m
        k_max = int(np.ceil(reach / beta + 0.5)) - 1
        # The grid padded by k_max empty cells, so that points just off the map still see its edge cells and no
        # neighbour index leaves the array (np.clip lands it on padding, which is never solid).
        padded = np.pad(grid, k_max)
        size = padded.shape[0]
        rows = np.floor(points[:, 0] / beta).astype(np.intp) + n // 2 + k_max
        cols = np.floor(points[:, 1] / beta).astype(np.intp) + n // 2 + k_max
        # Points with no solid cell among their neighbours overlap nothing: test only the others.
        near = maximum_filter(padded, size=2 * k_max + 1, mode="constant", cval=False)
        test = np.flatnonzero((rows >= 0) & (rows < size) & (cols >= 0) & (cols < size))
        test = test[near[rows[test], cols[test]]]
        distance = np.full(len(points), np.inf)
        if len(test):
            xs, ys = cell_centers(size, beta)            # the same centres as the unpadded grid's, shifted by k_max
            ks = np.arange(-k_max, k_max + 1)
            r = np.clip(rows[test, None] + ks, 0, size - 1)                                  # (P', k)
            q = np.clip(cols[test, None] + ks, 0, size - 1)
            squared = (points[test, 0, None] - xs[r])[:, :, None] ** 2 + \
                (points[test, 1, None] - ys[q])[:, None, :] ** 2                              # (P', k, k)
            solid_there = padded[r[:, :, None], q[:, None, :]]
            distance[test] = np.sqrt(np.where(solid_there, squared, np.inf).reshape(len(test), -1).min(axis=1))
        return np.maximum(reach - distance, 0.0)

    def mask(self, obs, candidates: np.ndarray) -> np.ndarray:
        c = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
        keep = np.ones(len(c), dtype=bool)
        if not self.config.enabled or len(c) == 0:
            return keep
        solid = solid_cells(obs.mean_intensity, self.config.solid_intensity * self.intensity_max)
        if obs.remembered_solid is not None:   # what the scan no longer shows (a branch under the lowest ring)
            solid = solid | obs.remembered_solid
        if not solid.any():
            return keep
        along, now = self.overlap(solid, c)
        keep = along <= now + (GRAZE_TOLERANCE_M if now > 0.0 else 0.0) + 1e-9
        keep |= np.all(np.abs(c) < 1e-9, axis=1)       # standing still is always allowed
        return keep
