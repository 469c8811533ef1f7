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

import math

import numpy as np
from numba import njit

from spot_vapor.control.arcs import rollout
from spot_vapor.config.control import ControlConfig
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
        # Compile the search kernels now (a few seconds once per process, less from numba's disk cache), not in
        # the first tick of a run.
        self.overlap(np.zeros((2, 2), dtype=bool), np.zeros((1, 3)))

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
        beta, n = self.cell_size_m, grid.shape[0]
        # A solid cell counts as a disc of a quarter cell around its centre: its returns lie on the object's
        # surface somewhere in the cell, so the centre is within half a cell of them either way; a full half-cell
        # disc on top of the footprint's margin made a 1.1 m gap between two trunks impassable.
        reach = SOLID_CELL_RADIUS * beta + self.config.footprint_radius_m
        # Only the solid cells near a point's own cell can reach it: a cell k cells away has its centre at least
        # (k - 1/2) cells away, so the cells within k_max = ceil(reach / cell + 1/2) - 1 of it are searched (k_max
        # = 1 by default: 9 cells) instead of every solid cell (which cost 90 ms a tick once the terrain memory held
        # a few hundred). The grid is padded by k_max empty cells, so that points just off the map still see its
        # edge cells and no neighbour index leaves the array.
        k_max = int(np.ceil(reach / beta + 0.5)) - 1
        padded = np.pad(grid, k_max)
        xs, ys = cell_centers(padded.shape[0], beta)    # the same centres as the unpadded grid's, shifted by k_max
        # One pass over the traced footprint circles, after the footprint now.
        along, now, enters = _arc_overlaps(np.ascontiguousarray(xy), np.cos(yaw), np.sin(yaw), self.offsets, padded,
                                           xs, ys, beta, n // 2 + k_max, k_max, reach)
        return np.where(enters, np.inf, along), now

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


@njit(cache=True, nogil=True)
def _arc_overlaps(xy, cos_yaw, sin_yaw, offsets, padded, xs, ys, beta, centre, k_max, reach):
    """The footprint's overlaps along K arcs: the C circles (body-x ``offsets``) at the origin (now) and at each of
    the K x T poses (xy (K, T, 2), cos / sin of yaw (K, T)), each against the solid discs of ``padded`` (cell
    centres xs, ys; ``centre`` the padded index of the cell whose corner is the body origin, n/2 + k_max).

    Returns (K,) the deepest overlap along each arc (m, >= 0), the deepest now, and (K,) whether a circle's centre
    enters a solid cell it does not start in (off the map: never). A circle's overlap is reach - the distance to
    the nearest solid centre among the cells within k_max of its own, where positive. The numpy version built
    (P, 3, 3) arrays, 1.1 ms a tick for 226 candidates; this one skips the points with no solid cell near (most of
    them), with identical results."""
    arcs, steps = cos_yaw.shape
    circles, size = offsets.shape[0], padded.shape[0]
    near = _near_solid(padded, k_max)
    start_in_solid = np.zeros(circles, dtype=np.bool_)
    now = 0.0
    along = np.zeros(arcs)
    enters = np.zeros(arcs, dtype=np.bool_)
    for k in range(-1, arcs):                              # k = -1: the footprint now, at the origin
        for t in range(steps if k >= 0 else 1):
            for i in range(circles):
                if k < 0:
                    x, y = offsets[i], 0.0
                else:
                    x = xy[k, t, 0] + offsets[i] * cos_yaw[k, t]
                    y = xy[k, t, 1] + offsets[i] * sin_yaw[k, t]
                row, col = int(np.floor(x / beta)) + centre, int(np.floor(y / beta)) + centre
                if not (0 <= row < size and 0 <= col < size) or not near[row, col]:
                    continue                               # no solid cell within reach
                nearest = math.inf                         # squared distance to the nearest solid centre
                for r in range(max(row - k_max, 0), min(row + k_max, size - 1) + 1):
                    for q in range(max(col - k_max, 0), min(col + k_max, size - 1) + 1):
                        if padded[r, q]:
                            nearest = min(nearest, (x - xs[r]) ** 2 + (y - ys[q]) ** 2)
                overlap = max(reach - math.sqrt(nearest), 0.0)
                if k < 0:
                    now = max(now, overlap)
                    start_in_solid[i] = padded[row, col]
                else:
                    along[k] = max(along[k], overlap)
                    if padded[row, col] and not start_in_solid[i]:
                        enters[k] = True
    return along, now, enters


@njit(cache=True, nogil=True)
def _near_solid(padded, k_max):
    """(size, size) bool: a solid cell lies within k_max cells (the cells whose neighbourhood search can find one;
    elsewhere it is skipped, which is most of an arc's points)."""
    size = padded.shape[0]
    near = np.zeros_like(padded)
    for r in range(size):
        for q in range(size):
            if padded[r, q]:
                near[max(r - k_max, 0):min(r + k_max, size - 1) + 1,
                     max(q - k_max, 0):min(q + k_max, size - 1) + 1] = True
    return near
