"""LiDAR ray casting against the scene's upright convex prisms in numpy, reproducing Bullet's triangle ray test.

Everything the LiDAR sees besides the ground plane z = 0 is an upright prism over a convex polygon, a static
triangle mesh made by ``sim.scene.polygon_prism``: tree and rock prisms and wall boxes (sim/scene.solid_mesh, with
a bottom cap) and the ray-only grass/vine stems and bush foliage prisms (sim/vegetation.VegetationField, without).
``PrismSet.cast`` returns, for every ray, what ``rayTestBatch`` reports for those meshes -- the closest triangle
the ray crosses, its body and its face normal -- without a pybullet call; ``Lidar.set_prisms`` uses it.

What Bullet does (btTriangleRaycastCallback::processTriangle, bullet3 src/BulletCollision/NarrowPhaseCollision/
btRaycastCallback.cpp): a triangle is hit when the ray segment crosses its plane (either side: a ray starting
inside a bush's foliage prism hits the wall from behind) at a point p with cross(v_i - p, v_j - p) . n >=
-1e-4 |n|^2 for its three edges, n = (v1 - v0) x (v2 - v0). That tolerance lets p lie up to 1e-4 x (the
triangle's height over the edge) outside each edge, so every mesh face is a little larger than its polygon: a side
wall (two triangles of base w and height H) reaches 1e-4 H above its top edge (0.15 mm for a 1.5 m bush) and 1e-4 w
past its vertical edges; the top cap (a fan from corner 0) reaches past each polygon edge by 1e-4 x the fan
triangle's height over it. Rays grazing a top edge are common enough (~1 in 10^4 of a scan) that this matters for
exact agreement, so it is reproduced here per face (``EDGE_TOLERANCE``). (The grown triangles' corners, ~1e-8 m^2,
are not.)

How: per face a ray crosses (side walls, top cap, bottom cap if the mesh has one), the crossing distance and the
test above in closed form; the closest crossing over all faces of all prisms wins, and the ground plane (computed
by the caller) if it is closer still. Prisms holding the sensor (inside bush foliage) come first: from inside, the
first face crossed is where the ray leaves (a slab exit, exact), which bounds every ray's hit. The other pairs
(ray, prism) are generated per ring by azimuth (a prism's footprint subtends an azimuth window; a ring's columns
step evenly in azimuth, so the window is a column range), pruned by height, and processed in stages of the prism's
distance, so rays that already hit something nearer skip the prisms behind it.

Units: metres, radians, world frame. Arrays float64 unless noted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

# Bullet's edge tolerance factor (btRaycastCallback.cpp: edge_tolerance = -0.0001 |n|^2).
EDGE_TOLERANCE = 1e-4
# Padding of the candidate search (relative on a prism's circumradius, absolute on azimuth windows): it only
# selects candidate pairs, the face tests decide, so it is grown well past float rounding.
RADIUS_PAD = 1e-6
AZIMUTH_PAD_RAD = 1e-6
# Below this |d_xy| a ray counts as vertical: PrismSet.cast refuses such sweeps (a 16-ring LiDAR never has them
# short of a flipped robot; the caller casts with pybullet instead).
STEEP_HORIZ = 1e-3
# Windows are processed in stages by their prism's nearest horizontal distance from the sensor (m, stage upper
# bounds): a ray that hit something in an earlier stage nearer than a prism skips it.
STAGES_M = (0.3, 0.6, 1.0, 1.5, 2.5, 4.0, 7.0, 12.0, math.inf)
# Consecutive stages of one group are tested together until they hold this many candidate pairs: a batch costs
# ~0.1 ms of numpy calls whatever its size, more than the pruning saves on a few hundred pairs.
MIN_BATCH_PAIRS = 2048


@dataclass(frozen=True)
class Prism:
    """One upright convex prism mesh: ``ring`` (n, 2) polygon corners counter-clockwise (world x, y), from ``z0``
    to ``z1``; ``bottom``: whether the mesh has a bottom cap; ``body``: the pybullet body holding it."""

    ring: np.ndarray
    z0: float
    z1: float
    bottom: bool
    body: int


def prism_of_mesh(verts: np.ndarray, bottom: bool, body: int) -> Prism:
    """The Prism of a ``sim.scene.polygon_prism`` mesh (vertices (2n, 3): bottom ring, then top ring).

    The triangulation must be polygon_prism's (side quads (i, j, n+j), (i, n+j, n+i); caps fanned from corner 0):
    the edge tolerances depend on it."""
    verts = np.asarray(verts, dtype=np.float64)
    n = len(verts) // 2
    return Prism(verts[:n, :2].copy(), float(verts[0, 2]), float(verts[n, 2]), bool(bottom), int(body))


@dataclass(frozen=True)
class PrismHits:
    """Closest prism hit per ray (R,): ``distance`` (m along the ray; inf: none), ``body`` (-1: none), ``normal``
    (R, 3) unit normal of the face hit (sign arbitrary, zero where none), ``ambiguous`` (R,) bool: the hit is a bottom
    cap, which lies on the ground plane: the two bodies tie and Bullet's choice is not reproduced (cast such rays)."""

    distance: np.ndarray
    body: np.ndarray
    normal: np.ndarray
    ambiguous: np.ndarray


@dataclass(frozen=True)
class _Group:
    """The P prisms with S sides each, as arrays (P, S) per side / (P,) per prism."""

    corner: np.ndarray      # (P, S, 2) corner i; side i runs from corner i to corner i+1
    along: np.ndarray       # (P, S, 2) unit direction of side i
    width: np.ndarray       # (P, S) length of side i
    normal: np.ndarray      # (P, S, 2) outward unit normal of side i
    offset: np.ndarray      # (P, S) inside is normal . x <= offset
    side_pad: np.ndarray    # (P, S) tolerance past side i's vertical edges (m, along it)
    cap_pad: np.ndarray     # (P, S) tolerance of the caps past polygon edge i (m, outward)
    z0: np.ndarray          # (P,)
    z1: np.ndarray          # (P,)
    height_pad: np.ndarray  # (P,) tolerance of the side walls past the top and bottom edges (m)
    bottom: np.ndarray      # (P,) bool
    body: np.ndarray        # (P,) int64
    center: np.ndarray      # (P, 2) centroid of the corners
    reach: np.ndarray       # (P,) radius round the centre holding every face, tolerances included
    nx: np.ndarray          # (P, S) normal x, contiguous
    ny: np.ndarray          # (P, S) normal y, contiguous
    u_lo: np.ndarray        # (P, S) -side_pad: where side i's face begins, along it from corner i (m)
    u_hi: np.ndarray        # (P, S) width + side_pad: where it ends
    regular: np.ndarray     # (P,) bool: a regular polygon (corners on a circle at equal angle steps)
    theta0: np.ndarray      # (P,) angle of corner 0 seen from the centre (rad)
    circum2: np.ndarray     # (P,) squared circumradius (m^2) of a regular prism
    # Per sweep (``_at``): offset - normal . o (> 0: the sensor inside side i's half-plane) and where along side i
    # the foot of the sensor's projection lies, (o - corner) . along; both (P, S).
    room: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    u0: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    # (P, S, 4) room, u0, u_lo, u_hi side by side: one gather fetches what a wall test needs besides the normal
    face_data: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 4)))
    rel_x: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (P,) centre - sensor, x (m)
    rel_y: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (P,) centre - sensor, y (m)


def _group_of(prisms: list[Prism]) -> _Group:
    corner = np.stack([np.asarray(pr.ring, dtype=np.float64) for pr in prisms])       # (P, S, 2)
    sides = corner.shape[1]
    edge = np.roll(corner, -1, axis=1) - corner
    width = np.hypot(edge[..., 0], edge[..., 1])
    if np.any(width <= 0):
        raise ValueError("PrismSet: a prism ring has a repeated corner")
    along = edge / width[..., None]
    normal = np.stack([along[..., 1], -along[..., 0]], axis=-1)                       # outward for CCW rings
    offset = np.einsum("psk,psk->ps", normal, corner)
    depth = offset[:, :, None] - np.einsum("psk,pqk->psq", normal, corner)           # (P, S, S) corner q inside side s
    if np.any(depth < -1e-9 * (1.0 + np.abs(offset[:, :, None]))):
        raise ValueError("PrismSet: a prism ring is not convex and counter-clockwise")
    # Cap fan triangles (0, k, k+1), k = 1..S-2: polygon edge k lies in triangle k (opposite corner 0); edge 0 in
    # triangle 1 (opposite corner 2); edge S-1 in triangle S-2 (opposite corner S-2).
    opposite = np.zeros(sides, dtype=np.int64)
    opposite[0] = 2 % sides
    opposite[sides - 1] = sides - 2
    cap_height = depth[:, np.arange(sides), opposite]                                 # (P, S)
    z0 = np.array([pr.z0 for pr in prisms])
    z1 = np.array([pr.z1 for pr in prisms])
    if np.any(z1 <= z0):
        raise ValueError("PrismSet: a prism's top is not above its bottom")
    center = corner.mean(axis=1)
    side_pad = EDGE_TOLERANCE * width          # both side triangles' heights over their vertical edges are w
    cap_pad = EDGE_TOLERANCE * cap_height
    spoke = corner - center[:, None, :]
    corner_dist = np.hypot(spoke[..., 0], spoke[..., 1]).max(axis=1)
    corner_angle = np.arctan2(spoke[..., 1], spoke[..., 0])                           # (P, S)
    step = (np.diff(corner_angle, axis=1, append=corner_angle[:, :1]) - 2 * math.pi / sides) % (2 * math.pi)
    regular = ((np.hypot(spoke[..., 0], spoke[..., 1]).min(axis=1) > corner_dist * (1 - 1e-9))
               & np.all(np.minimum(step, 2 * math.pi - step) < 1e-9, axis=1))
    pad = np.maximum(side_pad.max(axis=1), cap_pad.max(axis=1))
    return _Group(corner=corner, along=along, width=width, normal=normal, offset=offset, side_pad=side_pad,
                  cap_pad=cap_pad, z0=z0, z1=z1, height_pad=EDGE_TOLERANCE * (z1 - z0),
                  bottom=np.array([pr.bottom for pr in prisms]), body=np.array([pr.body for pr in prisms]),
                  center=center, reach=(corner_dist + 2 * pad) * (1 + RADIUS_PAD) + 1e-9,
                  nx=np.ascontiguousarray(normal[..., 0]), ny=np.ascontiguousarray(normal[..., 1]),
                  u_lo=-side_pad, u_hi=width + side_pad, regular=regular, theta0=corner_angle[:, 0],
                  circum2=corner_dist ** 2)


def _at(group: _Group, origin: np.ndarray) -> _Group:
    """The group with its per-sweep arrays for a sensor at ``origin`` (3,)."""
    room = group.offset - group.normal @ origin[:2]
    u0 = ((origin[:2] - group.corner) * group.along).sum(axis=-1)
    return replace(group, room=room, u0=u0, face_data=np.stack([room, u0, group.u_lo, group.u_hi], axis=-1),
                   rel_x=group.center[:, 0] - origin[0], rel_y=group.center[:, 1] - origin[1])


class PrismSet:
    """All ray-visible prisms of a scene, grouped by side count, with ``cast`` for a LiDAR sweep."""

    def __init__(self, prisms: Sequence[Prism]):
        self.count = len(prisms)
        by_sides: dict[int, list[Prism]] = {}
        for prism in prisms:
            ring = np.asarray(prism.ring)
            if ring.ndim != 2 or ring.shape[1] != 2 or len(ring) < 3:
                raise ValueError(f"PrismSet: a prism ring must be (n >= 3, 2), got {ring.shape}")
            by_sides.setdefault(len(ring), []).append(prism)
        self.groups = [_group_of(by_sides[s]) for s in sorted(by_sides)]

    def cast(self, origin: np.ndarray, dirs: np.ndarray, max_range_m: float, rings: int) -> PrismHits:
        """Closest prism hit of each ray from ``origin`` (3,) along unit ``dirs`` (R, 3) within ``max_range_m``.

        ``rings``: rays come in azimuth-major columns of this many (the LiDAR's layout; it only makes the pair
        search fast). Raises ValueError for a (near-)vertical ray (|d_xy| < STEEP_HORIZ)."""
        origin = np.asarray(origin, dtype=np.float64)
        dirs = np.asarray(dirs, dtype=np.float64)
        n = len(dirs)
        hits = PrismHits(np.full(n, np.inf), np.full(n, -1, dtype=np.int64), np.zeros((n, 3)), np.zeros(n, bool))
        if n == 0 or self.count == 0:
            return hits
        sweep = _Sweep(origin, dirs, rings if n % rings == 0 else 1)
        groups = [_at(group, origin) for group in self.groups]
        # Prisms round the sensor first (inside foliage): their exits bound every ray's first hit, so the prisms
        # beyond them need no look.
        inside = [_inside(group, origin) for group in groups]
        # Nearest walls first: a prism's exits are at least its clearance away (the distance from the sensor to
        # its nearest wall, top or bottom), so rays that already hit something nearer skip it.
        around = [(min(float(group.room[k].min()), group.z1[k] - origin[2], origin[2] - group.z0[k]), g, k)
                  for g, (group, inside_g) in enumerate(zip(groups, inside)) for k in np.flatnonzero(inside_g)]
        for clearance, g, k in sorted(around):
            rays = np.flatnonzero(hits.distance > clearance)
            if len(rays):
                _exit_hits(groups[g], int(k), origin, dirs, rays, max_range_m, hits)
        # how far (horizontally) each ring's rays can still go before their hit so far
        ring_reach = (hits.distance * sweep.horiz).reshape(sweep.columns, sweep.rings).max(axis=0)   # (rings,)
        # Windows in stages of their prism's nearest distance; each batch of stages expands its windows into pairs
        # only for rays not yet hit nearer than the prism, then tests them.
        staged = []
        for group, enclosing in zip(groups, inside):
            window = sweep.windows(group, ~enclosing, ring_reach, max_range_m)
            stage = np.searchsorted(np.array(STAGES_M), window.near, side="right")
            order = np.argsort(stage, kind="stable")
            sizes = (window.stop - window.start).sum(axis=0)[order]           # (K,) rays per entry
            entry_ends = np.cumsum(np.bincount(stage, minlength=len(STAGES_M)))     # (stages,) into the order
            pair_ends = np.concatenate([[0], np.cumsum(sizes)])[entry_ends]
            staged.append((group, window.take(order), entry_ends, _batch_ends(pair_ends)))
        for k in range(len(STAGES_M)):
            for group, window, entry_ends, batches in staged:
                if k not in batches:
                    continue
                first_stage, last_stage = batches[k]
                begin = entry_ends[first_stage - 1] if first_stage else 0
                pair_prism, pair_ray, quick = sweep.pairs(group, window.take(np.arange(begin, entry_ends[last_stage])),
                                                          hits.distance)
                if len(pair_ray):
                    _face_hits(group, sweep, dirs, pair_prism, pair_ray, quick, max_range_m, hits)
        return hits


def _batch_ends(ends: np.ndarray) -> dict[int, tuple[int, int]]:
    """Batches of consecutive stages from the stages' cumulative (candidate) pair counts ``ends`` (stages,): {last
    stage of a batch: (first stage, last stage)}, each batch holding at least MIN_BATCH_PAIRS except the last."""
    batches, begin, first = {}, 0, 0
    for k, end in enumerate(ends.tolist()):
        if end - begin >= MIN_BATCH_PAIRS or (k == len(ends) - 1 and end > begin):
            batches[k] = (first, k)
            begin, first = end, k + 1
        elif end == begin:
            first = k + 1        # nothing in this stage: a batch starts later
    return batches


@dataclass(frozen=True)
class _Windows:
    """Candidate (ring, prism) entries (K,) of one group: ray ranges [start, stop) into the sweep's flat order
    (ring r's columns at r C .. r C + C - 1; two ranges where a window wraps past the ring's last column)."""

    prism: np.ndarray      # (K,)
    start: np.ndarray      # (2, K)
    stop: np.ndarray       # (2, K)
    near: np.ndarray       # (K,) m, the prism's nearest horizontal distance from the sensor (reach circle)

    def take(self, rows: np.ndarray) -> "_Windows":
        return _Windows(self.prism[rows], self.start[:, rows], self.stop[:, rows], self.near[rows])


class _Sweep:
    """The rays of one sweep by ring, with each ring's azimuth layout and range of slopes.

    Ray (column j, ring r) points at world azimuth base_r + j 2 pi / C + e, |e| <= spread_r: the columns step
    evenly counter-clockwise in the body frame, and a level-ish sensor keeps them nearly even in the world
    (spread_r is ~1e-15 level, a few hundredths of a degree tilted by 1 deg). Rays whose azimuth lies in a window
    are then found by arithmetic on column indices, padded by the spread."""

    def __init__(self, origin: np.ndarray, dirs: np.ndarray, rings: int):
        n = len(dirs)
        columns = n // rings
        self.dx, self.dy, self.dz = (np.ascontiguousarray(dirs[:, i]) for i in range(3))   # (R,) each
        self.horiz = np.hypot(self.dx, self.dy)                             # (R,) |d_xy| per ray
        if np.any(self.horiz < STEEP_HORIZ):
            raise ValueError("PrismSet.cast: a ray is (nearly) vertical")
        self.ux, self.uy = self.dx / self.horiz, self.dy / self.horiz       # (R,) horizontal unit direction
        self.slope = self.dz / self.horiz                                   # (R,) dz / |d_xy|
        # (rings, C) views of per-ray arrays: ray index = column * rings + ring
        azimuth = np.arctan2(self.dy, self.dx).reshape(columns, rings).T
        self.step = 2 * math.pi / columns
        self.base = azimuth[:, 0].copy()                                    # (rings,)
        drift = (azimuth - self.base[:, None] - np.arange(columns) * self.step + math.pi) % (2 * math.pi) - math.pi
        self.spread = np.abs(drift).max(axis=1) + 1e-9                      # (rings,) rad
        self.flat_ray = np.arange(n).reshape(columns, rings).T.ravel()      # flat position r C + j -> ray index
        slope = self.slope.reshape(columns, rings)
        self.slope_lo = slope.min(axis=0)                                   # (rings,)
        self.slope_hi = slope.max(axis=0)
        self.horiz_max = float(self.horiz.max())
        self.origin, self.rings, self.columns = origin, rings, columns

    def windows(self, group: _Group, candidate: np.ndarray, ring_reach: np.ndarray, max_range_m: float) -> _Windows:
        """(ring, prism) entries of the ``candidate`` (P,) bool prisms whose rays can reach the prism: the ray's
        horizontal path within ``reach`` of the prism's centre (an azimuth window) while the ring's height range
        there meets the prism's, and the prism not beyond every hit the ring already has (``ring_reach`` (rings,),
        the largest horizontal distance of a ring's hits so far). A superset of the pairs that can hit."""
        o = self.origin
        rel = group.center - o[:2]
        dist = np.hypot(rel[:, 0], rel[:, 1])                               # (P,)
        near = np.maximum(dist - group.reach, 0.0)
        far = dist + group.reach
        centre_az = np.arctan2(rel[:, 1], rel[:, 0])
        # Azimuth window [centre_az + lo, centre_az + hi]: the reach circle's, or for a sensor within it the
        # polygon's own angular extent (< pi from outside it), widened by what the edge tolerance adds.
        with np.errstate(divide="ignore", invalid="ignore"):
            half = np.arcsin(np.minimum(group.reach / dist, 1.0)) + AZIMUTH_PAD_RAD
        lo, hi = -half, half.copy()
        close = np.flatnonzero((dist <= group.reach) & candidate)
        if len(close):
            lo[close], hi[close] = _polygon_extent(group, close, o, centre_az[close])
        # z(s) = z_o + t s over s in [near, far], t in the ring's slope range, must meet [z0, z1] (+ tolerance)
        t_lo, t_hi = self.slope_lo[:, None], self.slope_hi[:, None]           # (rings, 1)
        z_min = o[2] + np.minimum(t_lo * near, t_lo * far)
        z_max = o[2] + np.maximum(t_hi * near, t_hi * far)
        keep = ((z_min <= group.z1 + group.height_pad) & (z_max >= group.z0 - group.height_pad)
                & (near <= max_range_m * self.horiz_max) & (near <= ring_reach[:, None] * (1 + 1e-9)) & candidate)
        ring_k, prism_k = np.nonzero(keep)                                  # (K,) each
        # Columns of ring r whose azimuth can lie in [a0, a1]: j step in [a0 - base_r - spread_r, a1 - base_r +
        # spread_r] (mod 2 pi), rounded outwards; as a main range within the ring and the part that wrapped past
        # its last column.
        a0 = centre_az[prism_k] + lo[prism_k] - self.base[ring_k] - self.spread[ring_k]
        a1 = centre_az[prism_k] + hi[prism_k] - self.base[ring_k] + self.spread[ring_k]
        c = self.columns
        first = np.floor(a0 / self.step).astype(np.int64)
        span = np.ceil(a1 / self.step).astype(np.int64) - first + 1         # columns first .. last
        whole = (span >= c) | (self.spread[ring_k] > math.pi / 8)
        span = np.where(whole, c, span)
        first = np.where(whole, 0, first % c)
        ring_start = ring_k * c
        main_start = ring_start + first
        main_stop = ring_start + np.minimum(first + span, c)
        wrap_start = ring_start
        wrap_stop = ring_start + np.maximum(first + span - c, 0)
        return _Windows(prism=prism_k, start=np.stack([main_start, wrap_start]), stop=np.stack([main_stop, wrap_stop]),
                        near=near[prism_k])

    def pairs(self, group: _Group, window: _Windows, best: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The (prism, ray) pairs (M,) of the windows that can meet, short of the ray's hit so far (``best`` (R,),
        m along each ray): the ray's horizontal path enters the prism's ``reach`` circle, within the prism's height,
        before the hit so far. Per pair also whether the side-wall shortcut applies (``_regular_side_hits``): a
        regular prism, the sensor outside its reach circle, the ray strictly between bottom and top all across it."""
        starts = window.start.T.ravel()
        counts = window.stop.T.ravel() - starts
        total = int(counts.sum())
        if total == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool)
        # flat positions start .. stop - 1 of every range, without a Python loop
        position = np.arange(total) + np.repeat(starts - (np.cumsum(counts) - counts), counts)
        ray = self.flat_ray[position]
        # a hit at distance b along a ray lies b |d_xy| from the sensor horizontally: drop rays hit nearer than the
        # prism's nearest point before anything else
        reach_so_far = best[ray] * self.horiz[ray]
        open_ray = np.flatnonzero(reach_so_far >= np.repeat(np.repeat(window.near, 2), counts) * (1 - 1e-9))
        ray, reach_so_far = ray[open_ray], reach_so_far[open_ray]
        k = np.repeat(np.repeat(window.prism, 2), counts)[open_ray]
        o = self.origin
        rel_x, rel_y = group.rel_x[k], group.rel_y[k]
        rel2 = rel_x * rel_x + rel_y * rel_y
        proj = rel_x * self.ux[ray] + rel_y * self.uy[ray]                  # along the horizontal path
        reach2 = group.reach[k] ** 2
        chord2 = reach2 - (rel2 - proj * proj)
        half = np.sqrt(np.maximum(chord2, 0.0))
        s_in = np.maximum(proj - half, 0.0)
        s_out = proj + half
        slope = self.slope[ray]
        z_a, z_b = o[2] + slope * s_in, o[2] + slope * s_out
        pad = group.height_pad[k]
        z_lo, z_hi = np.minimum(z_a, z_b), np.maximum(z_a, z_b)
        keep = np.flatnonzero((chord2 >= 0) & (s_out >= 0) & (z_lo <= group.z1[k] + pad)
                              & (z_hi >= group.z0[k] - pad) & (reach_so_far >= s_in * (1 - 1e-9)))
        k, ray = k[keep], ray[keep]
        quick = (group.regular[k] & (rel2[keep] > reach2[keep])
                 & (z_lo[keep] > group.z0[k] + pad[keep]) & (z_hi[keep] < group.z1[k] - pad[keep]))
        return k, ray, quick


def _polygon_extent(group: _Group, rows: np.ndarray, origin: np.ndarray, centre_az: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth window (lo, hi) (K,), relative to ``centre_az``, holding prisms ``rows`` (K,) of the group as seen
    from ``origin``, tolerances included; (-pi, pi) where the sensor is inside the footprint or too close to it.

    From outside a convex polygon its corners span its angular extent (< pi, the centre's direction inside it);
    a face grown by the tolerance pad stays within pad of the polygon, so within asin(pad / gap) of that extent,
    gap being a lower bound of the sensor's distance to the polygon (the largest half-plane violation)."""
    rel = group.corner[rows] - origin[:2]                                  # (K, S, 2)
    angle = np.arctan2(rel[..., 1], rel[..., 0]) - centre_az[:, None]
    angle = (angle + math.pi) % (2 * math.pi) - math.pi
    gap = (-group.room[rows]).max(axis=1)
    pad = 2.0 * np.maximum(group.side_pad[rows].max(axis=1), group.cap_pad[rows].max(axis=1))
    far_enough = gap > 4.0 * pad
    with np.errstate(divide="ignore", invalid="ignore"):
        widen = np.arcsin(np.minimum(pad / gap, 1.0)) + AZIMUTH_PAD_RAD
    lo = np.where(far_enough, angle.min(axis=1) - widen, -math.pi)
    hi = np.where(far_enough, angle.max(axis=1) + widen, math.pi)
    return lo, hi


def _inside(group: _Group, origin: np.ndarray) -> np.ndarray:
    """(P,) bool: the sensor is strictly inside the prism (inside every side wall, between bottom and top)."""
    return np.all(group.room > 0, axis=1) & (group.z0 < origin[2]) & (origin[2] < group.z1)


def _exit_hits(group: _Group, k: int, origin: np.ndarray, dirs: np.ndarray, rays: np.ndarray, max_range_m: float,
               hits: PrismHits) -> None:
    """Hits of the rays ``rays`` (index array) on prism ``k`` of the group, which holds the sensor (``_inside``):
    where they leave it. From inside a convex prism the first face crossed is the nearest wall or cap plane the ray
    heads for (a slab exit); Bullet's edge tolerance cannot make another face nearer (at an edge the faces'
    crossings coincide). Leaving through an open bottom meets the ground, not the prism."""
    normal = group.normal[k]                                               # (S, 2)
    room = group.room[k]                                                   # (S,) > 0 inside
    d = dirs[rays]
    den = d[:, :2] @ normal.T                                              # (n, S)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(den > 0, room / den, np.inf)
        j = t.argmin(axis=1)
        t_side = t[np.arange(len(rays)), j]
        dz = d[:, 2]
        t_top = np.where(dz > 0, (group.z1[k] - origin[2]) / dz, np.inf)
        t_bottom = np.where(dz < 0, (group.z0[k] - origin[2]) / dz, np.inf)
    t_cap = np.minimum(t_top, t_bottom)
    on_cap = t_cap < t_side
    t_hit = np.minimum(t_side, t_cap)
    through_bottom = on_cap & (t_bottom < t_top)
    valid = np.flatnonzero((t_hit < max_range_m) & (t_hit < hits.distance[rays])
                           & ~(through_bottom & ~group.bottom[k]))
    ray = rays[valid]
    hits.distance[ray] = t_hit[valid]
    hits.body[ray] = group.body[k]
    cap = on_cap[valid]
    hits.normal[ray, 0] = np.where(cap, 0.0, normal[j[valid], 0])
    hits.normal[ray, 1] = np.where(cap, 0.0, normal[j[valid], 1])
    hits.normal[ray, 2] = np.where(cap, 1.0, 0.0)
    hits.ambiguous[ray] = through_bottom[valid]


def _face_hits(group: _Group, sweep: "_Sweep", dirs: np.ndarray, pair_prism: np.ndarray, pair_ray: np.ndarray,
               quick: np.ndarray, max_range_m: float, hits: PrismHits) -> None:
    """Bullet's triangle test (module docstring) for the pairs (M,); updates ``hits`` in place where a pair's
    closest crossing is nearer than the ray's hit so far. ``quick`` (M,) pairs take ``_regular_side_hits``."""
    parts = []
    fast = np.flatnonzero(quick)
    if len(fast):
        parts.append((fast, *_regular_side_hits(group, sweep, dirs, pair_prism[fast], pair_ray[fast], max_range_m)))
    slow = np.flatnonzero(~quick) if len(fast) else np.arange(len(pair_ray))
    if len(slow):
        parts.append((slow, *_all_face_hits(group, sweep.origin, dirs, pair_prism[slow], pair_ray[slow],
                                            max_range_m)))
    for rows, t_best, normal_x, normal_y, on_cap, on_bottom in parts:
        found = np.flatnonzero(t_best < hits.distance[pair_ray[rows]])
        if len(found) == 0:
            continue
        ray, t_found = pair_ray[rows[found]], t_best[found]
        # Closest pair per ray: the per-ray minimum, then the pairs that attain it (one of them where several
        # do: fancy assignment keeps the last, the same one for every field).
        nearest = hits.distance.copy()
        np.minimum.at(nearest, ray, t_found)
        win = np.flatnonzero(t_found == nearest[ray])
        ray, found = ray[win], found[win]
        hits.distance[ray] = t_found[win]
        hits.body[ray] = group.body[pair_prism[rows[found]]]
        cap = on_cap[found]
        hits.normal[ray, 0] = np.where(cap, 0.0, normal_x[found])
        hits.normal[ray, 1] = np.where(cap, 0.0, normal_y[found])
        hits.normal[ray, 2] = np.where(cap, 1.0, 0.0)
        hits.ambiguous[ray] = on_bottom[found]


def _regular_side_hits(group: _Group, sweep: "_Sweep", dirs: np.ndarray, pk: np.ndarray, pair_ray: np.ndarray,
                       max_range_m: float):
    """``_all_face_hits`` for pairs whose ray stays strictly between the prism's bottom and top while within its
    reach, from outside it, on a regular polygon: only side walls can be hit, and only the three round the
    sector where the ray's horizontal path first reaches the circumcircle (or, missing it, comes closest).

    Why three suffice: entering the circle over the cap beyond side k, the path can meet the polygon only through
    side k or within the tolerance of its end corners k, k+1, i.e. on sides k-1, k, k+1; a path missing the circle
    passes nearest to corner k or k+1."""
    sides = group.nx.shape[1]
    ux, uy = sweep.ux[pair_ray], sweep.uy[pair_ray]
    rel_x, rel_y = group.rel_x[pk], group.rel_y[pk]
    proj = rel_x * ux + rel_y * uy
    half = np.sqrt(np.maximum(group.circum2[pk] - (rel_x * rel_x + rel_y * rel_y - proj * proj), 0.0))
    s_first = proj - half                                                  # > 0: the sensor is outside the circle
    angle = np.arctan2(s_first * uy - rel_y, s_first * ux - rel_x) - group.theta0[pk]
    sector = np.floor(angle * (sides / (2 * math.pi))).astype(np.int64)
    face = (sector[:, None] + np.array([sides - 1, sides, sides + 1])) % sides + (pk * sides)[:, None]   # (M, 3)
    data = group.face_data.reshape(-1, 4)[face]                            # (M, 3, 4) room, u0, u_lo, u_hi
    nx, ny = group.nx.ravel()[face], group.ny.ravel()[face]
    dx, dy = sweep.dx[pair_ray][:, None], sweep.dy[pair_ray][:, None]
    den = nx * dx + ny * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = data[..., 0] / den
        u = data[..., 1] + t * (nx * dy - ny * dx)
    ok = (t > 0) & (t < max_range_m) & (u >= data[..., 2]) & (u <= data[..., 3])
    t_side = np.where(ok, t, np.inf)
    j = t_side.argmin(axis=1)[:, None]
    no = np.zeros(len(pk), dtype=bool)
    return (np.take_along_axis(t_side, j, 1)[:, 0], np.take_along_axis(nx, j, 1)[:, 0],
            np.take_along_axis(ny, j, 1)[:, 0], no, no)


def _all_face_hits(group: _Group, origin: np.ndarray, dirs: np.ndarray, pk: np.ndarray, pair_ray: np.ndarray,
                   max_range_m: float):
    """Bullet's test on every face of the pairs' prisms: per pair (M,) the closest crossing (inf: none), the face's
    normal x, y, whether it is a cap and whether the bottom cap."""
    dx, dy, dz = dirs[pair_ray, 0][:, None], dirs[pair_ray, 1][:, None], dirs[pair_ray, 2]
    oz = origin[2]
    # Side wall i: its plane normal . x = offset is crossed at t = room / den, room = offset - normal . o,
    # den = normal . d; there the point lies u = u0 + t (along . d) along the side from corner i, along = (-n_y, n_x).
    nx, ny = group.nx[pk], group.ny[pk]                                    # (M, S)
    den = nx * dx
    den += ny * dy
    slide = nx * dy
    slide -= ny * dx
    room = group.room[pk]
    with np.errstate(divide="ignore", invalid="ignore"):       # den = 0: parallel to the wall, t = +-inf or nan
        t = room / den
        u = t * slide
        u += group.u0[pk]
        # the crossing's height within the walls' (padded) z range, as a range of t per pair
        z_pad = group.height_pad[pk]
        t_a = (group.z0[pk] - z_pad - oz) / dz
        t_b = (group.z1[pk] + z_pad - oz) / dz
    flat = dz == 0
    level = (group.z0[pk] - z_pad <= oz) & (oz <= group.z1[pk] + z_pad)
    t_lo = np.where(flat, np.where(level, 0.0, np.inf), np.maximum(np.minimum(t_a, t_b), 0.0))
    t_hi = np.where(flat, max_range_m, np.minimum(np.maximum(t_a, t_b), max_range_m))
    ok = (t > t_lo[:, None]) & (t < t_hi[:, None]) & (u >= group.u_lo[pk]) & (u <= group.u_hi[pk])
    t_side = np.where(ok, t, np.inf)
    j = t_side.argmin(axis=1)
    rows = np.arange(len(pk))
    t_best = t_side[rows, j]
    # Caps: the plane z = z1 (z0) is crossed at t; the point is on the cap if within cap_pad of every edge's line:
    # normal . p - offset = t den - room.
    on_cap = np.zeros(len(pk), dtype=bool)
    on_bottom = np.zeros(len(pk), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for z_plane, is_bottom in ((group.z1, False), (group.z0, True)):
            t_cap = (z_plane[pk] - oz) / dz
            ok_cap = (t_cap > 0) & (t_cap < max_range_m) & (t_cap < t_best)
            if is_bottom:
                ok_cap &= group.bottom[pk]
            cand = np.flatnonzero(ok_cap)
            if len(cand) == 0:
                continue
            within = np.all(t_cap[cand, None] * den[cand] - room[cand] <= group.cap_pad[pk[cand]], axis=1)
            cand = cand[within]
            t_best[cand] = t_cap[cand]
            on_cap[cand] = True
            on_bottom[cand] = is_bottom
    return t_best, nx[rows, j], ny[rows, j], on_cap, on_bottom
