"""Simulated Velodyne VLP-16 with intensity, cast with PyBullet ray batches.

``Lidar(client_id, config, rng).scan(body_pos, body_quat, reflectivity_of, time_s) -> Scan``: one 360-degree sweep
of ``config.rings`` x ``config.azimuth_count`` rays from a sensor mounted level at (0, 0, mount_z_m) in the body
frame. Returns (N, 4) float32 points in the BODY frame (x forward, y left, z up) with intensity 0..255; rays that
hit nothing inside [min_range_m, max_range_m] are dropped, as a real VLP-16 reports no return for them.

Collision filtering (measured in pybullet 3.2.7, see docs/lidar.md): ``rayTestBatch(collisionFilterMask=M)`` tests
a ray as a broadphase proxy whose collision filter GROUP is 1 (Bullet's DefaultFilter) and whose mask is M. A body
is hit only when BOTH (body.group & M) != 0 AND (body.mask & 1) != 0. So every body the LiDAR must see needs
bit 1 (= collision_groups.STATIC) in its own collision MASK: a RAY_ONLY body with mask 0 is invisible to rays; give
it mask STATIC (it still collides with nothing as long as STATIC bodies leave RAY_ONLY out of their masks).
``ray_visible_mask`` adds that bit.

Intensity (VLP-16 scale, calibrated so the mean over a thin stalk within 5 m is 255 x reflectivity, +-10%):
    i = 255 * rho * f(theta) * g(r) + noise,  clipped to 0..255
    f(theta) = (a + (1 - a) cos theta) / (a + (1 - a) pi/4)   -- pi/4 is the mean cos(theta) of rays spread
                                                                 uniformly across a cylinder's silhouette
    g(r)     = 1 for r <= r0, (r0 / r)^k beyond                -- gentle fall-off of the return strength
with a = config.incidence_floor, r0 = config.falloff_start_m, k = config.falloff_exponent.

Culling (``Lidar.set_occupancy(OccupancyGrid, ground_body)``, sim/lidar_occupancy.py): rays that provably meet only
the flat ground z = 0 (or nothing) get the analytic ground return; the others are cast, in stages, over the one
segment that can hold a hit. The scan is the same as the full cast (same rng draws, same points); without a grid
every ray is cast.

Mesh helpers for the scene builder: rays against GEOM_MESH triangle meshes are much cheaper than against
GEOM_CYLINDER primitives (figures in docs/lidar.md); ``cylinder_mesh`` / ``mesh_cylinder_shape`` build one stalk,
``merged_mesh`` merges many stalks into one static body.
"""

from __future__ import annotations

import gc
import itertools
import math
from typing import Callable, Sequence

import numpy as np
import pybullet as p

from spot_vapor.core.types import Scan
from spot_vapor.sim.collision_groups import RAY_MASK, STATIC
from spot_vapor.config.sim import LidarConfig
from spot_vapor.sim.lidar_occupancy import OccupancyGrid, blocked_within, ground_distance, plan_cull
from spot_vapor.sim.ray_prisms import PrismSet

# pybullet refuses batches of MAX_RAY_INTERSECTION_BATCH_SIZE (16384) or more rays.
RAY_BATCH_LIMIT = 16383
# Chunk actually used: with results converted chunk by chunk, a 14,400-ray scan casts ~25% faster in chunks of 1024
# than in one batch of 14,400 (measured: the result tuples of a small chunk are still in cache when converted).
RAY_CHUNK = 1024
assert RAY_CHUNK <= RAY_BATCH_LIMIT
# Culled casts go in stages of these lengths (m from the start of the ray's segment), then the rest: see _cast_culled.
CAST_STAGES_M = (1.0, 4.0)
STAGE_OVERLAP_M = 1e-4
# Collision filter group pybullet gives a ray (Bullet's btBroadphaseProxy::DefaultFilter); a body is hit only if its
# own collision mask contains this bit.
RAY_FILTER_GROUP = 1
assert RAY_FILTER_GROUP == STATIC
# Mean cos(incidence) of parallel rays spread uniformly across the silhouette of a vertical cylinder
# (integral of cos^2 over integral of cos on [-pi/2, pi/2]); also holds for a regular-polygon prism.
MEAN_COS_THIN_STALK = math.pi / 4

ReflectivityOf = Callable[[int, int], float]


def ray_visible_mask(mask: int) -> int:
    """A body's collision mask with the bit rays need added (see the module docstring)."""
    return int(mask) | RAY_FILTER_GROUP


def ring_elevations_rad(config: LidarConfig) -> np.ndarray:
    """(rings,) elevation of each ring (rad), evenly spread over +-vertical_fov/2, lowest first."""
    half = math.radians(config.vertical_fov_deg) / 2.0
    if config.rings == 1:
        return np.zeros(1)
    return np.linspace(-half, half, config.rings)


def ray_directions(config: LidarConfig) -> np.ndarray:
    """(azimuth_count * rings, 3) unit ray directions in the sensor (= body) frame.

    Azimuth-major, like the VLP-16 firing order: all rings at azimuth 0, then all rings at the next azimuth.
    Azimuth 0 points along body +x and grows counter-clockwise (towards +y).
    """
    elevation = ring_elevations_rad(config)
    azimuth = np.arange(config.azimuth_count) * (2.0 * math.pi / config.azimuth_count)
    az, el = np.meshgrid(azimuth, elevation, indexing="ij")
    dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    return dirs.reshape(-1, 3)


def quat_to_matrix(quat_xyzw: Sequence[float]) -> np.ndarray:
    """(3, 3) rotation matrix (body -> world) of a pybullet xyzw quaternion (normalised here)."""
    x, y, z, w = np.asarray(quat_xyzw, dtype=np.float64) / np.linalg.norm(quat_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def incidence_gain(cos_incidence: np.ndarray, config: LidarConfig) -> np.ndarray:
    """f(theta): Lambert-like gain with a floor, normalised to mean 1 over a thin cylinder's silhouette."""
    a = config.incidence_floor
    return (a + (1.0 - a) * cos_incidence) / (a + (1.0 - a) * MEAN_COS_THIN_STALK)


def range_gain(range_m: np.ndarray, config: LidarConfig) -> np.ndarray:
    """g(r): 1 up to falloff_start_m, then (r0 / r)^k."""
    r0 = config.falloff_start_m
    return np.where(range_m <= r0, 1.0, (r0 / np.maximum(range_m, r0)) ** config.falloff_exponent)


class Lidar:
    """A VLP-16-like spinning LiDAR in one PyBullet client. Not thread-safe; one instance per client."""

    def __init__(self, client_id: int, config: LidarConfig, rng: np.random.Generator):
        problems = config.validate()
        if problems:
            field_name, problem = problems[0]
            raise ValueError(f"sim.lidar.{field_name}: {problem}")
        self.client_id = int(client_id)
        self.config = config
        self.rng = rng
        self.directions_body = ray_directions(config)          # (R, 3) unit vectors, body frame
        self.sensor_offset_body = np.array([0.0, 0.0, config.mount_z_m])
        self.ray_count = len(self.directions_body)
        self.azimuth_step_deg = 360.0 / config.azimuth_count
        self.occupancy: OccupancyGrid | None = None
        self.ground_body = -1
        self._plan_key = None      # pose the cached cull plan was made for
        self._plan = None
        self.prisms: PrismSet | None = None
        self.last_cast_count = self.ray_count      # rays handed to rayTestBatch by the last scan

    def set_occupancy(self, grid: OccupancyGrid | None, ground_body: int = -1) -> None:
        """Cast only rays that can hit something besides the ground (see sim/lidar_occupancy.py).

        ``grid`` must cover everything rays can see except the ground plane, which must be the flat plane z = 0 in
        the world with body id ``ground_body`` (its returns are then computed, not cast: hit point, normal (0, 0, 1),
        ``reflectivity_of(ground_body, -1)``). ``None`` casts every ray again.
        """
        if grid is not None and ground_body < 0:
            raise ValueError("Lidar.set_occupancy: need the ground plane's body id")
        self.occupancy = grid
        self.ground_body = int(ground_body)
        self._plan_key = None
        self._plan = None

    def set_prisms(self, prisms: PrismSet | None, ground_body: int = -1) -> None:
        """Compute every ray in numpy against ``prisms`` and the ground (sim/ray_prisms.py), casting none.

        ``prisms`` must hold everything rays can see except the ground plane, which must be the flat plane z = 0
        with body id ``ground_body`` (as for ``set_occupancy``). The scan is the same as a full cast. Sweeps the
        prisms cannot answer (sensor below the ground, a vertical ray) fall back to the occupancy cull if one is
        set, else to a full cast; rays whose answer ties between a bottom cap and the ground are cast. ``None``
        switches it off.
        """
        if prisms is not None and ground_body < 0:
            raise ValueError("Lidar.set_prisms: need the ground plane's body id")
        self.prisms = prisms
        if prisms is not None:
            self.ground_body = int(ground_body)

    def scan(self, body_pos: Sequence[float], body_quat: Sequence[float], reflectivity_of: ReflectivityOf,
             time_s: float) -> Scan:
        """One sweep from the body pose (world frame, pybullet xyzw quaternion).

        ``reflectivity_of(body_unique_id, link_index) -> 0..1`` is called once per distinct (body, link) hit.
        Draws a fixed number of noise samples from the rng per scan, so the rng stream does not depend on the scene.
        """
        cfg = self.config
        rotation = quat_to_matrix(body_quat)
        origin = np.asarray(body_pos, dtype=np.float64) + rotation @ self.sensor_offset_body
        dirs_world = self.directions_body @ rotation.T

        # pybullet returns ~100k small tuples per scan; each allocation burst triggers Python's cyclic garbage
        # collector (the tuples are GC-tracked though they hold no cycles). Pausing it during the cast cuts the
        # scan time by about a third (measured); refcounting still frees everything at once.
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            answered = self._cast_prisms(origin, dirs_world) if self.prisms is not None else None
            if answered is not None:
                body_ids, link_ids, fraction, normals = answered
            elif self.occupancy is None:
                ray_from = np.ascontiguousarray(np.broadcast_to(origin, dirs_world.shape))
                body_ids, link_ids, fraction, normals = self._cast(ray_from, origin + dirs_world * cfg.max_range_m)
                self.last_cast_count = self.ray_count
            else:
                body_ids, link_ids, fraction, normals = self._cast_culled(origin, dirs_world)
        finally:
            if gc_was_enabled:
                gc.enable()

        # Noise for every ray (fixed count: determinism independent of what is hit).
        range_noise = self.rng.normal(0.0, cfg.range_noise_m, self.ray_count) if cfg.range_noise_m > 0 else 0.0
        intensity_noise = (self.rng.normal(0.0, cfg.intensity_noise, self.ray_count)
                           if cfg.intensity_noise > 0 else np.zeros(self.ray_count))

        true_range = fraction * cfg.max_range_m
        measured = true_range + range_noise
        keep = (body_ids >= 0) & (true_range >= cfg.min_range_m) & (measured >= cfg.min_range_m) \
            & (measured <= cfg.max_range_m)
        idx = np.nonzero(keep)[0]
        if len(idx) == 0:
            return Scan(points=np.zeros((0, 4), np.float32), time_s=time_s, source="sim",
                        azimuth_step_deg=self.azimuth_step_deg)

        rho = self._reflectivities(body_ids[idx], link_ids[idx], reflectivity_of)
        # over all rays, then picked: cheaper than gathering both (N, 3) arrays first
        cos_incidence = np.abs(np.einsum("ij,ij->i", normals, dirs_world))[idx]
        cos_incidence = np.clip(cos_incidence, 0.0, 1.0)
        intensity = 255.0 * rho * incidence_gain(cos_incidence, cfg) * range_gain(true_range[idx], cfg)
        intensity = np.clip(intensity + intensity_noise[idx], 0.0, 255.0)

        points = np.empty((len(idx), 4), dtype=np.float32)
        points[:, :3] = self.sensor_offset_body + self.directions_body[idx] * measured[idx, None]
        points[:, 3] = intensity
        return Scan(points=points, time_s=time_s, source="sim", azimuth_step_deg=self.azimuth_step_deg)

    def _cast_prisms(self, origin: np.ndarray, dirs_world: np.ndarray):
        """Like ``_cast`` over all rays, computed against ``self.prisms`` and the ground plane; None where the
        prisms cannot answer this sweep (see ``set_prisms``)."""
        cfg = self.config
        if origin[2] <= 0:
            return None
        try:
            hits = self.prisms.cast(origin, dirs_world, cfg.max_range_m, cfg.rings)
        except ValueError:       # a (near-)vertical ray
            return None
        ground_m = ground_distance(origin, dirs_world, cfg.max_range_m)      # (R,) inf: no ground hit in range
        on_ground = np.isfinite(ground_m) & (ground_m < hits.distance)
        body_ids = np.where(on_ground, self.ground_body, hits.body)
        link_ids = np.full(self.ray_count, -1, dtype=np.int64)
        fraction = np.minimum(np.where(on_ground, ground_m, hits.distance) / cfg.max_range_m, 1.0)
        normals = np.where(on_ground[:, None], np.array([0.0, 0.0, 1.0]), hits.normal)
        # A bottom cap on the ground plane: which of the two bodies Bullet reports is not modelled; ask it.
        tied = np.flatnonzero(hits.ambiguous & ~on_ground)
        self.last_cast_count = len(tied)
        if len(tied):
            ids, links, tied_fraction, tied_normals = self._cast(
                np.ascontiguousarray(np.broadcast_to(origin, (len(tied), 3))),
                origin + dirs_world[tied] * cfg.max_range_m)
            body_ids[tied], link_ids[tied], fraction[tied], normals[tied] = ids, links, tied_fraction, tied_normals
        return body_ids, link_ids, fraction, normals

    def _cast_culled(self, origin: np.ndarray, dirs_world: np.ndarray):
        """Like ``_cast`` over all rays, but rays that can only meet the ground get the analytic ground return,
        and the others are cast over the one segment that can hold a hit (results mapped back to the full ray)."""
        cfg = self.config
        key = (origin.tobytes(), dirs_world[:2].tobytes(), id(self.occupancy))
        if self._plan_key != key:    # a robot standing still is scanned from the very same pose: plan once
            self._plan = plan_cull(self.occupancy, origin, dirs_world, cfg.max_range_m, cfg.rings)
            self._plan_key = key
            self._blocked = blocked_within(self.occupancy, origin, dirs_world, cfg.min_range_m)
        plan, blocked = self._plan, self._blocked
        n = self.ray_count
        on_ground = np.isfinite(plan.ground_m) & ~blocked
        body_ids = np.where(on_ground, self.ground_body, -1).astype(np.int64)
        link_ids = np.full(n, -1, dtype=np.int64)
        fraction = np.where(on_ground, plan.ground_m / cfg.max_range_m, 1.0)
        normals = np.zeros((n, 3))
        normals[on_ground, 2] = 1.0
        # Rays that meet something closer than the minimum range give no return whatever they meet: not cast.
        cast = np.flatnonzero(plan.cast & ~blocked)
        self.last_cast_count = len(cast)
        segment_start, segment_stop = plan.from_m[cast], plan.to_m[cast]
        # In stages: Bullet walks a triangle mesh's BVH along the whole ray even when it hits in the first
        # centimetres, so rays inside vegetation are cast short first and only the misses go on (each stage starts
        # STAGE_OVERLAP_M before the previous one ended, so a surface on the boundary is not lost).
        reach = np.zeros(len(cast))
        for stage_m in CAST_STAGES_M + (math.inf,):
            if len(cast) == 0:
                break
            start_m = np.maximum(segment_start + reach - STAGE_OVERLAP_M, segment_start)
            stop_m = np.minimum(segment_start + stage_m, segment_stop)
            ray_from = origin + dirs_world[cast] * start_m[:, None]
            ray_to = origin + dirs_world[cast] * stop_m[:, None]
            ids, links, seg_fraction, seg_normals = self._cast(ray_from, ray_to)
            hit = ids >= 0
            rows = cast[hit]
            body_ids[rows] = ids[hit]
            link_ids[rows] = links[hit]
            fraction[rows] = (start_m[hit] + seg_fraction[hit] * (stop_m[hit] - start_m[hit])) / cfg.max_range_m
            normals[rows] = seg_normals[hit]
            go_on = ~hit & (stop_m < segment_stop)
            cast, segment_start, segment_stop = cast[go_on], segment_start[go_on], segment_stop[go_on]
            reach = stop_m[go_on] - segment_start
        return body_ids, link_ids, fraction, normals

    def _cast(self, ray_from: np.ndarray, ray_to: np.ndarray):
        """Cast the rays (n, 3) -> (n, 3) in chunks; return body ids (n,), link ids (n,), hit fractions (n,),
        world normals (n, 3). Misses have body id -1, fraction 1 and a zero normal.
        """
        n = len(ray_from)
        body_ids = np.empty(n, dtype=np.int64)
        link_ids = np.empty(n, dtype=np.int64)
        fraction = np.empty(n, dtype=np.float64)
        normals = np.zeros((n, 3))
        for start in range(0, n, RAY_CHUNK):
            stop = min(start + RAY_CHUNK, n)
            count = stop - start
            # numpy slices go straight in: pybullet reads them faster than .tolist() lists (measured).
            results = p.rayTestBatch(ray_from[start:stop], ray_to[start:stop], numThreads=1,
                                     collisionFilterMask=RAY_MASK, physicsClientId=self.client_id)
            # Converted chunk by chunk while the tuples are fresh in cache, transposed in C (zip) and read
            # column-wise: no per-ray Python code except for picking the hit normals. Result fields:
            # objectUniqueId, linkIndex, hitFraction, hitPosition, hitNormal.
            ids, links, fractions, _positions, hit_normals = zip(*results)
            chunk_ids = np.fromiter(ids, dtype=np.int64, count=count)
            body_ids[start:stop] = chunk_ids
            link_ids[start:stop] = np.fromiter(links, dtype=np.int64, count=count)
            fraction[start:stop] = np.fromiter(fractions, dtype=np.float64, count=count)
            hit = np.flatnonzero(chunk_ids >= 0)
            if len(hit):
                picked = itertools.chain.from_iterable([hit_normals[i] for i in hit.tolist()])
                normals[start + hit] = np.fromiter(picked, dtype=np.float64, count=3 * len(hit)).reshape(-1, 3)
        return body_ids, link_ids, fraction, normals

    def _reflectivities(self, body_ids: np.ndarray, link_ids: np.ndarray, reflectivity_of: ReflectivityOf):
        """Reflectivity per hit, calling ``reflectivity_of`` once per distinct (body, link)."""
        keys = body_ids * 65536 + (link_ids + 1)
        # Neighbouring rays mostly hit the same body: the distinct keys of the runs are few, so sort those only.
        starts = np.ones(len(keys), dtype=bool)
        starts[1:] = keys[1:] != keys[:-1]
        unique_keys = np.unique(keys[starts])
        inverse = np.searchsorted(unique_keys, keys)
        values = np.array([float(reflectivity_of(int(k // 65536), int(k % 65536) - 1)) for k in unique_keys])
        return np.clip(values, 0.0, 1.0)[inverse]


# ---------------------------------------------------------------------------------------------------------------------
# Mesh helpers for the scene builder. Vertices (V, 3) float64 metres; indices (3T,) int32, counter-clockwise seen from
# outside (outward normals).

def cylinder_mesh(radius: float, height: float, segments: int = 8, x: float = 0.0, y: float = 0.0,
                  z_bottom: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A closed prism approximating a vertical cylinder: (vertices (2S+2, 3), indices (12S,)).

    Centred on (x, y); the bottom is at ``z_bottom`` (default -height/2, i.e. centred like GEOM_CYLINDER). The
    polygon's corners sit at radius * sqrt(2 pi / (S sin(2 pi / S))) so its cross-section AREA equals the circle's
    (for S = 8 the corners are 5.4% further out than ``radius``).
    """
    if radius <= 0 or height <= 0 or segments < 3:
        raise ValueError(f"cylinder_mesh: need radius > 0, height > 0, segments >= 3 "
                         f"(got {radius}, {height}, {segments})")
    z0 = -height / 2.0 if z_bottom is None else float(z_bottom)
    corner_radius = radius * math.sqrt(2.0 * math.pi / (segments * math.sin(2.0 * math.pi / segments)))
    angle = np.arange(segments) * (2.0 * math.pi / segments)
    ring = np.stack([x + corner_radius * np.cos(angle), y + corner_radius * np.sin(angle)], axis=1)
    bottom = np.column_stack([ring, np.full(segments, z0)])
    top = np.column_stack([ring, np.full(segments, z0 + height)])
    centres = np.array([[x, y, z0], [x, y, z0 + height]])
    vertices = np.vstack([bottom, top, centres])

    i = np.arange(segments)
    j = (i + 1) % segments
    b, t = i, i + segments
    bn, tn = j, j + segments
    cb, ct = 2 * segments, 2 * segments + 1
    sides = np.stack([np.stack([b, bn, tn], 1), np.stack([b, tn, t], 1)], 1).reshape(-1, 3)
    bottom_cap = np.stack([np.full(segments, cb), bn, b], 1)
    top_cap = np.stack([np.full(segments, ct), t, tn], 1)
    indices = np.vstack([sides, bottom_cap, top_cap]).astype(np.int32).ravel()
    return vertices, indices


def merged_mesh(cylinders: Sequence[tuple[float, float, float, float]], segments: int = 8
                ) -> tuple[np.ndarray, np.ndarray]:
    """Many upright stalks (x, y, radius, height), bottoms at z = 0, merged into one triangle mesh.

    Returns (vertices (n (2S+2), 3), indices (n 12S,)). Create it as ONE static body at the origin
    (``create_mesh_shape``), e.g. for far vegetation in the RAY_ONLY group.
    """
    if len(cylinders) == 0:
        raise ValueError("merged_mesh: no cylinders")
    parts_v, parts_i = [], []
    offset = 0
    for k, (x, y, radius, height) in enumerate(cylinders):
        try:
            v, i = cylinder_mesh(radius, height, segments, x=x, y=y, z_bottom=0.0)
        except ValueError as exc:
            raise ValueError(f"merged_mesh: cylinders[{k}]: {exc}") from None
        parts_v.append(v)
        parts_i.append(i + offset)
        offset += len(v)
    return np.vstack(parts_v), np.concatenate(parts_i).astype(np.int32)


def create_mesh_shape(client_id: int, vertices: np.ndarray, indices: np.ndarray | None = None) -> int:
    """A pybullet collision shape from a mesh.

    With ``indices``: a concave triangle mesh (btBvhTriangleMeshShape) -- STATIC bodies only (mass 0), the cheapest
    for rays. Without: the convex hull of the vertices, usable on dynamic bodies.
    """
    kwargs = {"vertices": np.asarray(vertices, dtype=np.float64).tolist()}
    if indices is not None:
        kwargs["indices"] = np.asarray(indices, dtype=np.int32).tolist()
    shape = p.createCollisionShape(p.GEOM_MESH, meshScale=[1, 1, 1], physicsClientId=client_id, **kwargs)
    if shape < 0:
        raise RuntimeError("pybullet could not create the mesh collision shape")
    return shape


def mesh_cylinder_shape(client_id: int, radius: float, height: float, segments: int = 8,
                        convex: bool = False) -> int:
    """A collision shape for one stalk, centred like GEOM_CYLINDER (a drop-in replacement, much cheaper for rays).

    ``convex=False``: triangle mesh, static bodies only. ``convex=True``: convex hull, for dynamic stalks.
    """
    vertices, indices = cylinder_mesh(radius, height, segments)
    return create_mesh_shape(client_id, vertices, None if convex else indices)
