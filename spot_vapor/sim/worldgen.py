"""Procedural training worlds and the canonical YAML writer for worlds.

``generate_world(seed)`` makes a varied world for offline-RL data collection (never one of the evaluation
scenarios): patches of grass, bushes, vines and trees of varying density along and around the route, single
trees, rocks and walls/fallen branches, start and goal 10-25 m apart. ``world_to_yaml(world)`` writes any World
as deterministic `spot-vapor-world/1` text that ``parse_world`` reads back to an equal World.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import yaml

from spot_vapor.core.geometry import polygon_area
from spot_vapor.sim.world import (
    DEFAULT_REFLECTIVITY,
    SOLID_TYPES,
    START_CLEARANCE_M,
    WORLD_FORMAT,
    Bounds,
    Goal,
    Ground,
    Patch,
    Plant,
    Pose2D,
    World,
    clear_path_exists,
)

# Mixes the generator's stream away from the expansion streams default_rng([seed, patch_index]).
_GENERATOR_STREAM = 0x5EED_6E4E

# type -> (probability, density range per m^2). Densities are realistic for the simulator's proxies and keep
# a patch to at most MAX_PLANTS_PER_PATCH members.
_PATCH_KINDS = {
    "grass": (0.40, (3.0, 14.0)),
    "bush": (0.25, (0.3, 1.4)),
    "vine": (0.20, (3.0, 8.0)),
    "tree": (0.15, (0.05, 0.3)),
}
_PATCH_HEIGHTS = {"grass": (0.3, 1.1), "bush": (0.7, 1.6), "vine": (0.3, 0.9), "tree": (4.0, 10.0)}
MAX_PLANTS_PER_PATCH = 1200


def _r(value: float, digits: int = 2) -> float:
    """Round for a readable file; the World is built from the rounded values so it round-trips exactly."""
    out = round(float(value), digits)
    return 0.0 if out == 0 else out   # no "-0.0" in files


def _patch_region(rng: np.random.Generator, centre: tuple[float, float], size: float):
    """Either a circle or a convex-ish polygon (rotated rectangle or 5-7 vertex blob) around ``centre``."""
    cx, cy = centre
    shape = rng.integers(0, 3)
    if shape == 0:
        return None, (_r(cx), _r(cy), _r(max(size, 0.8)))
    if shape == 1:
        half_l, half_w = size * rng.uniform(0.8, 1.6), size * rng.uniform(0.4, 1.0)
        yaw = rng.uniform(0.0, math.pi)
        c, s = math.cos(yaw), math.sin(yaw)
        corners = [(-half_l, -half_w), (half_l, -half_w), (half_l, half_w), (-half_l, half_w)]
        return tuple((_r(cx + c * u - s * v), _r(cy + s * u + c * v)) for u, v in corners), None
    n = int(rng.integers(5, 8))
    angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
    radii = size * rng.uniform(0.6, 1.2, n)
    return tuple((_r(cx + r * math.cos(a)), _r(cy + r * math.sin(a))) for a, r in zip(angles, radii)), None


def generate_world(seed: int) -> World:
    """A procedural training world; the same seed gives the same World (and ``world_to_yaml`` the same bytes)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    seed = int(seed)
    rng = np.random.default_rng([seed, _GENERATOR_STREAM])

    distance = rng.uniform(10.0, 25.0)
    heading = rng.uniform(-math.pi, math.pi)
    yaw = heading + rng.uniform(-math.pi / 2, math.pi / 2)
    start = Pose2D(0.0, 0.0, _r((yaw + math.pi) % (2 * math.pi) - math.pi, 3))   # in [-pi, pi)
    goal = Goal(_r(distance * math.cos(heading)), _r(distance * math.sin(heading)), 1.0)
    margin = rng.uniform(4.0, 7.0)
    bounds = Bounds(_r(min(0.0, goal.x) - margin), _r(min(0.0, goal.y) - margin),
                    _r(max(0.0, goal.x) + margin), _r(max(0.0, goal.y) + margin))
    along = np.array([goal.x, goal.y]) / math.hypot(goal.x, goal.y)
    normal = np.array([-along[1], along[0]])

    def route_point(lateral_std: float) -> tuple[float, float]:
        t = rng.uniform(0.1, 0.95)
        p = t * np.array([goal.x, goal.y]) + rng.normal(0.0, lateral_std) * normal
        return (float(np.clip(p[0], bounds.xmin + 1, bounds.xmax - 1)),
                float(np.clip(p[1], bounds.ymin + 1, bounds.ymax - 1)))

    # Patches: mostly across the route, so every run meets vegetation.
    kinds = list(_PATCH_KINDS)
    probs = np.array([_PATCH_KINDS[k][0] for k in kinds])
    patches = []
    for _ in range(int(rng.integers(3, 9))):
        kind = kinds[int(rng.choice(len(kinds), p=probs / probs.sum()))]
        polygon, circle = _patch_region(rng, route_point(3.0), rng.uniform(1.5, 5.0))
        area = math.pi * circle[2] ** 2 if circle else polygon_area(polygon)
        if area < 0.5:
            continue
        lo, hi = _PATCH_KINDS[kind][1]
        density = min(rng.uniform(lo, hi), MAX_PLANTS_PER_PATCH / area)
        h_lo, h_hi = _PATCH_HEIGHTS[kind]
        h1 = rng.uniform(h_lo, h_hi)
        h0 = rng.uniform(h_lo, h1)
        radius = None
        if kind == "bush":
            r1 = rng.uniform(0.4, 0.9)
            radius = (_r(rng.uniform(0.25, r1)), _r(r1))
        reflectivity = None
        if rng.random() < 0.2:   # some materials brighter or darker than the type default
            reflectivity = _r(float(np.clip(DEFAULT_REFLECTIVITY[kind] + rng.uniform(-0.1, 0.1), 0.0, 1.0)))
        patches.append(Patch(type=kind, density=_r(density, 3), height=(_r(h0), _r(max(h1, h0))),
                             polygon=polygon, circle=circle, radius=radius, reflectivity=reflectivity))

    # Single solids: trees, rocks, walls / fallen branches. Kept clear of the start and off the goal point.
    objects: list[Plant] = []

    def clear(plant: Plant) -> bool:
        return (plant.distance_to(start.x, start.y) >= START_CLEARANCE_M + 0.2
                and plant.distance_to(goal.x, goal.y) >= 0.3)

    def place(make, tries: int = 20) -> None:
        for _ in range(tries):
            plant = make()
            if clear(plant):
                objects.append(plant)
                return

    for _ in range(int(rng.integers(0, 9))):
        place(lambda: Plant("tree", *route_point(4.0), height=_r(rng.uniform(4.0, 10.0)),
                            radius=_r(rng.uniform(0.12, 0.35)), reflectivity=DEFAULT_REFLECTIVITY["tree"]))
    for _ in range(int(rng.integers(0, 5))):
        place(lambda: Plant("rock", *route_point(4.0), height=_r(rng.uniform(0.15, 0.6)),
                            radius=_r(rng.uniform(0.15, 0.6)), reflectivity=DEFAULT_REFLECTIVITY["rock"]))
    for _ in range(int(rng.integers(0, 4))):
        branch = rng.random() < 0.6   # a low fallen branch, else a wall
        place(lambda: Plant("wall", *route_point(4.0),
                            height=_r(rng.uniform(0.12, 0.3) if branch else rng.uniform(0.5, 1.5)),
                            length=_r(rng.uniform(1.5, 3.0) if branch else rng.uniform(2.0, 5.0)),
                            thickness=_r(rng.uniform(0.08, 0.16) if branch else rng.uniform(0.2, 0.35)),
                            yaw=_r(rng.uniform(-math.pi, math.pi), 3), reflectivity=DEFAULT_REFLECTIVITY["wall"]))
    objects = [Plant(p.type, _r(p.x), _r(p.y), p.height, p.radius, p.length, p.thickness, p.yaw, p.reflectivity)
               for p in objects]
    objects = [p for p in objects if clear(p)]   # rounding can move a plant by 5 mm

    world = World(
        name=f"gen-{seed}",
        bounds=bounds,
        start=start,
        goal=goal,
        description=f"Procedurally generated training world (spot-vapor world generate --seed {seed}).",
        time_limit_s=float(round(30 + 6 * distance)),
        seed=seed,
        ground=Ground(friction=_r(rng.uniform(0.7, 1.0)), reflectivity=_r(rng.uniform(0.05, 0.15))),
        objects=tuple(objects),
        patches=tuple(patches),
        source=f"<generated seed {seed}>",
    )
    # A training world must be drivable without collisions: if the solids close every route (rare), drop the
    # single solids, then the tree/rock patches, until a route for Spot exists.
    if not clear_path_exists(world):
        world = dataclasses.replace(world, objects=())
    if not clear_path_exists(world):
        world = dataclasses.replace(world, patches=tuple(p for p in world.patches if p.type not in SOLID_TYPES))
    return world


# --------------------------------------------------------------------------------------------------- writing


class _FlowList(list):
    """A list written inline ([[x, y], [x, y], ...]) however nested."""


class _WorldDumper(yaml.SafeDumper):
    pass


_WorldDumper.add_representer(
    _FlowList, lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True))


def _plain(value):
    """Python floats/ints only (numpy scalars would dump as tagged objects)."""
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, int)) and not isinstance(value, bool):
        return int(value)
    return value


def _object_dict(p: Plant) -> dict:
    if p.type == "wall":
        d = {"type": p.type, "x": p.x, "y": p.y, "length": p.length, "thickness": p.thickness, "height": p.height,
             "yaw": p.yaw}
    else:
        d = {"type": p.type, "x": p.x, "y": p.y, "radius": p.radius, "height": p.height}
    if p.reflectivity != DEFAULT_REFLECTIVITY[p.type]:
        d["reflectivity"] = p.reflectivity
    return {k: _plain(v) for k, v in d.items()}


def _patch_dict(p: Patch) -> dict:
    d: dict = {"type": p.type}
    if p.polygon is not None:
        d["polygon"] = _FlowList([_plain(x), _plain(y)] for x, y in p.polygon)
    else:
        d["circle"] = {"x": _plain(p.circle[0]), "y": _plain(p.circle[1]), "radius": _plain(p.circle[2])}
    d["density"] = _plain(p.density)
    d["height"] = [_plain(v) for v in p.height]
    if p.radius is not None:
        d["radius"] = [_plain(v) for v in p.radius]
    if p.reflectivity is not None:
        d["reflectivity"] = _plain(p.reflectivity)
    return d


def world_to_yaml(world: World) -> str:
    """Deterministic `spot-vapor-world/1` text for ``world`` (same World, same bytes; parse_world reads it back)."""
    b, s, g = world.bounds, world.start, world.goal
    doc = {
        "format": WORLD_FORMAT,
        "name": world.name,
        "description": world.description,
        "bounds": {"xmin": _plain(b.xmin), "ymin": _plain(b.ymin), "xmax": _plain(b.xmax), "ymax": _plain(b.ymax)},
        "start": {"x": _plain(s.x), "y": _plain(s.y), "yaw": _plain(s.yaw)},
        "goal": {"x": _plain(g.x), "y": _plain(g.y), "tolerance": _plain(g.tolerance)},
        "time_limit_s": _plain(world.time_limit_s),
        "seed": int(world.seed),
        "ground": {"friction": _plain(world.ground.friction), "reflectivity": _plain(world.ground.reflectivity)},
    }
    if world.objects:
        doc["objects"] = [_object_dict(p) for p in world.objects]
    if world.patches:
        doc["patches"] = [_patch_dict(p) for p in world.patches]
    # default_flow_style=None: leaf mappings/lists inline ({type: tree, x: ...}), the structure in block style.
    return yaml.dump(doc, Dumper=_WorldDumper, sort_keys=False, default_flow_style=None, width=120,
                     allow_unicode=True)
