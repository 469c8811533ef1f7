"""Which LiDAR rays can only hit the flat ground (or nothing): an occupancy height grid and a conservative ray cull.

The simulated scene is a flat ground plane at world z = 0 plus upright prisms standing on it (tree, rock and
vegetation stalk meshes, wall boxes; sim/scene.py, sim/vegetation.py). A ray from a sensor above the ground meets
something other than the ground only where its horizontal path crosses the footprint of a prism while the ray is
still below the prism's top. ``OccupancyGrid`` stores, per world cell, the highest top of any footprint that
touches the cell after growing every footprint by ``margin_m``; ``plan_cull`` samples that grid along each ray's
horizontal path and returns, per ray, whether it must be cast at all and the one segment of it that can hold a hit.
Every other ray's return is analytic: the ground hit (if the ray goes down within range) or no return.

Why it is exact (never misses a hit), for a ray with horizontal direction u, slope t = d_z / |d_xy| from the sensor
at height z0 (z(s) = z0 + t s at horizontal distance s):
- Rays of one azimuth column share one reference line (direction u_c) sampled at s_j = j ds. A point of the ray at
  distance s <= s_end lies within ds/2 + s_end |u - u_c| of a sample; when that is <= margin_m (checked per ray;
  otherwise the ray is cast in full), a prism footprint containing the point, grown by the margin, contains the
  sample, so the sample's cell holds a top >= the prism's.
- Between samples j and j+1 the ray is lowest at one end (z is linear in s); the interval can hold a hit only if
  that lowest z is <= max(top_j, top_j+1). The ray needs casting iff some interval before its end does.
- A prefix maximum of the per-interval "slope needed to pass" turns the per-ray test into one look-up; the segment
  to cast starts at the first interval that can hold a hit (binary search on that monotone prefix maximum) and ends
  after the last occupied block of PROFILE_BLOCK intervals (upward rays: before the first block where the ray is
  above everything still ahead).
- ``blocked_within``: with the sensor inside a bush foliage prism (``OccupancyGrid.enclosures``), rays that must
  cross the prism's boundary or the ground closer than the minimum range give no return whatever they meet.
Units: metres, world frame. Arrays: float64. The Lidar (sim/lidar.py) casts the planned segments in stages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

# Plants seen as thin stems (collision radius floored at sim.vegetation.stem_min_radius_m).
STEM_TYPES = ("grass", "vine")
# Sides of the ray-only bush foliage prism (sim/vegetation.VegetationField._build_static_meshes).
FOLIAGE_SIDES = 10
# Intervals per block of the coarse profile that bounds where a cast segment ends.
PROFILE_BLOCK = 16
# Allowance (m) for float rounding of sample positions (float32 profile arithmetic: < 0.1 mm at 3 km).
POSITION_SLACK_M = 1e-3
# Azimuth columns planned together (work arrays of samples x columns stay in cache).
PLAN_CHUNK_COLUMNS = 128


@dataclass(frozen=True)
class OccupancyGrid:
    """Max top height (m) of ray-visible geometry per cell, footprints grown by ``margin_m``.

    ``top[ix, iy]`` covers x in [x0 + ix cell_m, x0 + (ix + 1) cell_m), likewise y; -inf where nothing is. The grid
    has at least one empty cell on every side, so look-ups clipped to the grid see nothing outside it.
    """

    x0: float
    y0: float
    cell_m: float
    margin_m: float
    top: np.ndarray   # (nx, ny) float64
    # (N, 5) x, y, inscribed radius, circumradius, height: closed upright prisms (side walls and top cap; the ground
    # closes the bottom). A ray starting inside one meets its boundary within a known distance (see plan_cull).
    enclosures: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))

    @property
    def shape(self) -> tuple[int, int]:
        return self.top.shape

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the grid in the world frame (m)."""
        nx, ny = self.top.shape
        return self.x0, self.y0, self.x0 + nx * self.cell_m, self.y0 + ny * self.cell_m

    def top_at(self, x: float, y: float) -> float:
        """Top (m) of the cell holding world point (x, y); -inf outside the grid or where nothing is."""
        ix = int(math.floor((x - self.x0) / self.cell_m))
        iy = int(math.floor((y - self.y0) / self.cell_m))
        if 0 <= ix < self.top.shape[0] and 0 <= iy < self.top.shape[1]:
            return float(self.top[ix, iy])
        return -math.inf

    @property
    def any_occupied(self) -> bool:
        return bool(np.isfinite(self.top).any())

    def occupied_fraction(self) -> float:
        return float(np.mean(np.isfinite(self.top)))

    @classmethod
    def from_columns(cls, x: np.ndarray, y: np.ndarray, radius: np.ndarray, height: np.ndarray,
                     cell_m: float = 0.1, margin_m: float = 0.1, height_margin_m: float = 0.01) -> "OccupancyGrid":
        """Grid of upright cylinders (N,) standing on z = 0: centre x, y, radius (covering the footprint), height.

        ``height_margin_m`` is added to every top (float rounding of mesh vertices and hit tests).
        """
        if cell_m <= 0 or margin_m <= 0 or height_margin_m < 0:
            raise ValueError(f"OccupancyGrid: need cell_m > 0, margin_m > 0, height_margin_m >= 0 "
                             f"(got {cell_m}, {margin_m}, {height_margin_m})")
        x, y, radius, height = (np.asarray(a, dtype=np.float64).ravel() for a in (x, y, radius, height))
        if not (len(x) == len(y) == len(radius) == len(height)):
            raise ValueError("OccupancyGrid.from_columns: x, y, radius and height must have the same length")
        if len(x) and (np.any(radius < 0) or np.any(height < 0) or not np.all(np.isfinite([x, y, radius, height]))):
            raise ValueError("OccupancyGrid.from_columns: radius and height must be finite and >= 0")
        reach = radius + margin_m
        if len(x) == 0:
            x0, y0, nx, ny = 0.0, 0.0, 3, 3
        else:
            # Two empty cells of border: clipped look-ups land on empty cells.
            x0 = float(np.min(x - reach)) - 2 * cell_m
            y0 = float(np.min(y - reach)) - 2 * cell_m
            nx = int(math.ceil((float(np.max(x + reach)) - x0) / cell_m)) + 2
            ny = int(math.ceil((float(np.max(y + reach)) - y0) / cell_m)) + 2
        top = np.full((nx, ny), -np.inf)
        if len(x):
            ix_lo = np.floor((x - reach - x0) / cell_m).astype(np.int64)
            ix_hi = np.floor((x + reach - x0) / cell_m).astype(np.int64)
            iy_lo = np.floor((y - reach - y0) / cell_m).astype(np.int64)
            iy_hi = np.floor((y + reach - y0) / cell_m).astype(np.int64)
            width = np.maximum(ix_hi - ix_lo, iy_hi - iy_lo) + 1
            tops = height + height_margin_m
            for w in np.unique(width):      # one pass per window size: a few large objects do not slow the many
                sel = np.flatnonzero(width == w)
                for a in range(int(w)):
                    for b in range(int(w)):
                        ix, iy = ix_lo[sel] + a, iy_lo[sel] + b
                        # distance from the centre to the cell's rectangle: the cell touches the grown disc
                        dx = np.maximum(np.maximum(x0 + ix * cell_m - x[sel], x[sel] - (x0 + (ix + 1) * cell_m)), 0)
                        dy = np.maximum(np.maximum(y0 + iy * cell_m - y[sel], y[sel] - (y0 + (iy + 1) * cell_m)), 0)
                        hit = (ix <= ix_hi[sel]) & (iy <= iy_hi[sel]) & (dx * dx + dy * dy <= (reach[sel] + 1e-9) ** 2)
                        np.maximum.at(top, (ix[hit], iy[hit]), tops[sel][hit])
        return cls(x0=x0, y0=y0, cell_m=float(cell_m), margin_m=float(margin_m), top=top)

    @classmethod
    def from_plants(cls, plants: Sequence, vegetation_config=None, cell_m: float = 0.1,
                    margin_m: float = 0.1) -> "OccupancyGrid":
        """The grid of a world's expanded plant list (sim/world.expand_world), covering what rays see of it.

        Mirrors the scene builder: solids (sim/scene.solid_mesh: tree and rock prisms of circumradius ``radius``;
        walls, boxes covered by a chain of discs) and the ray-only vegetation meshes (sim/vegetation.VegetationField:
        a bush is one prism of the bush's radius and height, a grass or vine stem one prism of circumradius
        max(radius, ``stem_min_radius_m``)). The dynamic stalks near the robot are invisible to rays (the static
        mesh stands for them), so nothing the LiDAR sees ever moves and no bending reach is needed.
        If the scene builder changes its geometry this must follow: tests/integration/test_lidar.py compares culled and full
        scans of scenes built by SimBackend.
        """
        from spot_vapor.config.sim import VegetationConfig

        config = vegetation_config if vegetation_config is not None else VegetationConfig()
        xs, ys, rs, hs = [], [], [], []
        for plant in plants:
            if plant.type == "wall":
                # n pieces of length a <= thickness, each inside a disc of radius hypot(a/2, thickness/2)
                n = max(1, int(math.ceil(plant.length / max(plant.thickness, 1e-3))))
                a = plant.length / n
                c, s_ = math.cos(plant.yaw), math.sin(plant.yaw)
                for k in range(n):
                    along = -plant.length / 2 + (k + 0.5) * a
                    xs.append(plant.x + c * along)
                    ys.append(plant.y + s_ * along)
                    rs.append(math.hypot(a / 2, plant.thickness / 2))
                    hs.append(plant.height)
                continue
            radius = plant.radius
            if plant.type in STEM_TYPES:
                radius = max(plant.radius, config.stem_min_radius_m)
            xs.append(plant.x)
            ys.append(plant.y)
            rs.append(radius)
            hs.append(plant.height)
        grid = cls.from_columns(np.array(xs), np.array(ys), np.array(rs), np.array(hs), cell_m, margin_m)
        # Bush foliage: one closed FOLIAGE_SIDES-gon prism of circumradius radius (VegetationField).
        bushes = [(pl.x, pl.y, pl.radius * math.cos(math.pi / FOLIAGE_SIDES), pl.radius, pl.height)
                  for pl in plants if pl.type == "bush" and pl.radius > 0 and pl.height > 0]
        if bushes:
            grid = replace(grid, enclosures=np.array(bushes, dtype=np.float64))
        return grid


@dataclass
class CullPlan:
    """Per ray (R,): whether to cast it, the segment [from_m, to_m] (m along the ray) to cast, the analytic ground
    hit distance (m along the ray; inf: the ray does not reach the ground within range)."""

    cast: np.ndarray        # (R,) bool
    from_m: np.ndarray      # (R,) float64
    to_m: np.ndarray        # (R,) float64
    ground_m: np.ndarray    # (R,) float64


def ground_distance(origin: np.ndarray, dirs: np.ndarray, max_range_m: float) -> np.ndarray:
    """(R,) distance along each unit ray from ``origin`` to the plane z = 0; inf if it is not reached in range."""
    dz = dirs[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = np.where(dz < 0, origin[2] / -dz, np.inf)
    return np.where((dist <= max_range_m) & (origin[2] > 0), dist, np.inf)


def blocked_within(grid: OccupancyGrid, origin: np.ndarray, dirs: np.ndarray, distance_m: float) -> np.ndarray:
    """(R,) bool: rays (unit ``dirs`` (R, 3) from ``origin``) whose first hit is certainly closer than ``distance_m``.

    A sensor strictly inside one of ``grid.enclosures`` (within its inscribed circle, below its top) sees every
    ray leave through a side wall (no later than it leaves the circumscribed circle), the top cap, or meet the
    ground: each is a hit (Bullet reports triangles hit from behind). Used with the minimum range: such rays give
    no return, so they need no casting (the sensor inside bush foliage).
    """
    origin = np.asarray(origin, dtype=np.float64)
    blocked = np.zeros(len(dirs), dtype=bool)
    enc = grid.enclosures
    z0 = float(origin[2])
    if len(enc) == 0 or z0 <= 0:
        return blocked
    dx, dy = origin[0] - enc[:, 0], origin[1] - enc[:, 1]
    inside = np.flatnonzero((dx * dx + dy * dy < (enc[:, 2] * (1 - 1e-9)) ** 2) & (z0 < enc[:, 4]))
    if len(inside) == 0:
        return blocked
    a = dirs[:, 0] ** 2 + dirs[:, 1] ** 2
    dz = dirs[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ground = np.where(dz < 0, z0 / -dz, np.inf)
        for k in inside.tolist():
            ox, oy, r_out, height = dx[k], dy[k], enc[k, 3], enc[k, 4]
            b = ox * dirs[:, 0] + oy * dirs[:, 1]
            c = ox * ox + oy * oy - r_out * r_out           # < 0: inside the circumscribed circle
            side = np.where(a > 0, (-b + np.sqrt(np.maximum(b * b - a * c, 0.0))) / np.where(a > 0, a, 1.0),
                            np.inf)
            top = np.where(dz > 0, (height - z0) / dz, np.inf)
            blocked |= np.minimum(np.minimum(side, top), ground) < distance_m * (1 - 1e-9)
    return blocked


def plan_cull(grid: OccupancyGrid, origin: np.ndarray, dirs: np.ndarray, max_range_m: float,
              rings: int, sample_step_m: float | None = None) -> CullPlan:
    """Which of the rays ``dirs`` (R, 3) unit, world frame, azimuth-major columns of ``rings`` rays, from ``origin``
    (3,) must be cast, and over which segment (see the module docstring). ``sample_step_m`` (default: the grid's
    margin) must leave room for the lateral drift within the margin: rays with ds/2 + drift > margin are cast whole."""
    origin = np.asarray(origin, dtype=np.float64)
    n = len(dirs)
    ground_m = ground_distance(origin, dirs, max_range_m)
    full = CullPlan(np.ones(n, bool), np.zeros(n), np.full(n, float(max_range_m)), ground_m)
    z0 = float(origin[2])
    if z0 <= 0 or n % rings:
        return full
    if not grid.any_occupied:
        return CullPlan(np.zeros(n, bool), full.from_m, full.to_m, ground_m)
    if grid.top_at(origin[0], origin[1]) >= z0:
        # The sensor stands in a cell with something at least as high: every ray may meet it at once (inside
        # foliage); the segment ends would only trim the few rays that get past the first metres of it.
        return full
    ds = float(sample_step_m) if sample_step_m is not None else grid.margin_m
    if not 0 < ds < 2 * grid.margin_m:
        raise ValueError(f"plan_cull: sample_step_m must be in (0, 2 margin_m) (got {ds})")
    columns = n // rings
    horiz = np.hypot(dirs[:, 0], dirs[:, 1])                        # |d_xy|
    steep = horiz < 1e-6
    u = dirs[:, :2] / np.where(steep, 1.0, horiz)[:, None]            # (R, 2) horizontal unit direction
    slope = dirs[:, 2] / np.where(steep, 1.0, horiz)                  # t = dz / |d_xy|
    s_end = np.where(np.isfinite(ground_m), ground_m, max_range_m) * horiz   # horizontal extent of each ray

    ref = u.reshape(columns, rings, 2).sum(axis=1)
    ref_norm = np.hypot(ref[:, 0], ref[:, 1])
    ref = ref / np.where(ref_norm > 0, ref_norm, 1.0)[:, None]        # (C, 2) reference line per column
    column = np.repeat(np.arange(columns), rings)
    lateral = np.hypot(*(u - ref[column]).T)                          # |u - u_c|: lateral drift per metre
    eligible = ~steep & (ds / 2 + s_end * lateral + POSITION_SLACK_M <= grid.margin_m)

    # Profile length: up to where the reference line leaves the grid (beyond it nothing is), or the rays end;
    # a whole number of blocks (block-level maxima bound the segment ends cheaply).
    xmin, ymin, xmax, ymax = grid.bounds
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.maximum((xmin - origin[0]) / ref[:, 0], (xmax - origin[0]) / ref[:, 0])
        ty = np.maximum((ymin - origin[1]) / ref[:, 1], (ymax - origin[1]) / ref[:, 1])
    exit_s = np.maximum(np.nan_to_num(np.minimum(tx, ty), nan=np.inf, posinf=np.inf), 0.0)
    column_reach = np.minimum(exit_s, s_end.reshape(columns, rings).max(axis=1))      # (C,) m
    chunk_starts = np.arange(0, columns, PLAN_CHUNK_COLUMNS)
    chunk_reach = np.maximum.reduceat(column_reach, chunk_starts)
    chunk_blocks = np.ceil((np.ceil(chunk_reach / ds) + 2) / PROFILE_BLOCK).astype(np.int64)
    blocks = int(chunk_blocks.max())
    samples = blocks * PROFILE_BLOCK
    s = np.arange(samples) * ds                                       # (S,)

    # Profiles per column, in chunks of neighbouring columns (similar directions, so similar lengths): the
    # (S, chunk) work arrays stay in cache and their memory is reused (one pass over all 900 columns at once costs
    # several times more, mostly in page faults). Rows beyond a chunk's own length stay unset and are never read.
    prefix = np.empty((samples - 1, columns))
    block_ahead = np.empty((blocks, columns))
    block_last = np.empty((blocks, columns), dtype=np.int64)
    column_samples = np.empty(columns, dtype=np.int64)
    for c0, nb in zip(chunk_starts.tolist(), chunk_blocks.tolist()):
        c1 = min(c0 + PLAN_CHUNK_COLUMNS, columns)
        n_s = nb * PROFILE_BLOCK
        column_samples[c0:c1] = n_s
        _profile_columns(grid, origin, ref[c0:c1], s[:n_s], prefix[:n_s - 1, c0:c1], block_ahead[:nb, c0:c1],
                         block_last[:nb, c0:c1])
    prefix, block_ahead, block_last = prefix.ravel(), block_ahead.ravel(), block_last.ravel()

    rays = np.flatnonzero(eligible)
    c, t = column[rays], slope[rays]
    last = np.clip(np.ceil(s_end[rays] / ds).astype(np.int64) - 1, 0, column_samples[c] - 2)
    flagged = prefix[last * columns + c] >= t
    # first interval that can hold a hit: binary search on the monotone prefix maximum in [0, last]
    lo, hi = np.zeros(len(rays), np.int64), last.copy()
    while np.any(lo < hi):
        mid = (lo + hi) // 2
        ok = prefix[mid * columns + c] >= t
        hi = np.where(ok, mid, hi)
        lo = np.where(ok | (lo >= hi), lo, mid + 1)
    first = lo
    # last interval that can hold one: within the last occupied block before the ray's end; for upward rays also
    # before the first block whose start is above everything in the blocks ahead (z grows, that maximum falls)
    end_block = block_last[(last // PROFILE_BLOCK) * columns + c]
    lo, hi = first // PROFILE_BLOCK, last // PROFILE_BLOCK + 1
    while np.any(lo < hi):
        mid = np.minimum((lo + hi) // 2, blocks - 1)      # rows already done (lo == hi == blocks) stay put
        above = z0 + t * s[mid * PROFILE_BLOCK] > block_ahead[mid * columns + c]
        hi = np.where(above, mid, hi)
        lo = np.where(above | (lo >= hi), lo, mid + 1)
    end_block = np.where(t >= 0, np.minimum(end_block, lo - 1), end_block)
    end = np.clip((end_block + 1) * PROFILE_BLOCK - 1, first, last)

    cast = full.cast.copy()
    from_m, to_m = full.from_m.copy(), full.to_m.copy()
    h = horiz[rays]
    cast[rays] = flagged
    from_m[rays] = np.where(flagged, s[first] / h, 0.0)
    to_m[rays] = np.where(flagged, np.minimum(np.minimum(s[end + 1], s_end[rays]) / h, max_range_m), max_range_m)
    return CullPlan(cast, from_m, to_m, ground_m)


def _profile_columns(grid: OccupancyGrid, origin: np.ndarray, ref: np.ndarray, s: np.ndarray,
                     prefix: np.ndarray, block_ahead: np.ndarray, block_last: np.ndarray) -> None:
    """Fill, for the reference lines ``ref`` (C, 2) sampled at ``s`` (S,): ``prefix`` (S-1, C), the running
    maximum over intervals <= j of the slope a ray needs to meet something in interval j; ``block_ahead`` (B, C),
    the highest top in blocks >= b; ``block_last`` (B, C), the last occupied block <= b (-1: none)."""
    columns = len(ref)
    samples = len(s)
    blocks = samples // PROFILE_BLOCK
    z0 = float(origin[2])
    # Heights along each reference line, laid out (S, C) so the running maximum runs over contiguous rows.
    # Cell indices by truncation after clamping to the grid (equal to floor-then-clip; float -> int32 is fast).
    nx, ny = grid.top.shape
    inv_cell = 1.0 / grid.cell_m
    fx = np.multiply.outer(s, ref[:, 0] * inv_cell)
    fx += (origin[0] - grid.x0) * inv_cell
    fy = np.multiply.outer(s, ref[:, 1] * inv_cell)
    fy += (origin[1] - grid.y0) * inv_cell
    np.clip(fx, 0.0, nx - 1, out=fx)
    np.clip(fy, 0.0, ny - 1, out=fy)
    cell = fx.astype(np.int32)
    cell *= np.int32(ny)
    cell += fy.astype(np.int32)
    top = grid.top.ravel()[cell]                                        # (S, C)
    top_interval = np.maximum(top[:-1], top[1:])                        # (S-1, C): highest top over interval j
    need = top_interval - z0
    # Slope a ray needs to be low enough somewhere in interval j: its lowest point there is the far end for
    # downward rays and the near end for upward ones. Dividing by the far end where need < 0 and by the near end
    # where need >= 0 gives the larger of the two, which loses nothing: a top below the sensor (need < 0) cannot
    # stop an upward ray, a top above it (need >= 0) stops every downward ray.
    with np.errstate(divide="ignore", invalid="ignore"):
        pass_slope = need / np.where(need < 0, s[1:, None], s[:-1, None])
    pass_slope[0] = np.where(need[0] >= 0, np.inf, pass_slope[0])
    np.maximum.accumulate(pass_slope, axis=0, out=prefix)

    # Block level (PROFILE_BLOCK intervals per block; the last block has one interval less).
    block_top = np.empty((blocks, columns))
    block_top[:-1] = top_interval[:(blocks - 1) * PROFILE_BLOCK].reshape(blocks - 1, PROFILE_BLOCK, columns).max(1)
    block_top[-1] = top_interval[(blocks - 1) * PROFILE_BLOCK:].max(axis=0)
    block_ahead[:] = np.maximum.accumulate(block_top[::-1], axis=0)[::-1]
    np.maximum.accumulate(np.where(np.isfinite(block_top), np.arange(blocks)[:, None], -1), axis=0, out=block_last)
