"""World files (`spot-vapor-world/1`, see docs/world-format.md): typed model, loading, validation, expansion.

``load_world(path)`` parses and validates a file; ``expand_world(world)`` turns patches into individual plants
deterministically from ``world.seed``. The simulator builds bodies from the expanded list; the plots draw it.
``resolve_world("scenario2")`` finds a bundled world in configs/worlds/.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping

import numpy as np

from spot_vapor.config import PACKAGE_CONFIG_DIR, REPO_CONFIG_DIR, ConfigError, read_yaml
from spot_vapor.core.geometry import points_in_polygon, polygon_area

WORLD_FORMAT = "spot-vapor-world/1"
FORMAT_PREFIX = "spot-vapor-world/"

VegetationType = Literal["grass", "bush", "vine", "tree", "wall", "rock"]
SOLID_TYPES = frozenset({"tree", "wall", "rock"})
DEFAULT_REFLECTIVITY = {"grass": 0.25, "bush": 0.55, "vine": 0.65, "tree": 0.90, "wall": 0.80, "rock": 0.80}
OBJECT_TYPES = ("grass", "bush", "vine", "tree", "wall", "rock")
PATCH_TYPES = ("grass", "bush", "vine", "tree", "rock")   # a "wall patch" has no meaning

# Radius ranges (m) a patch uses when it gives none. Stems are thin: grass ~1 cm, vine ~8 mm.
DEFAULT_PATCH_RADIUS = {
    "grass": (0.01, 0.01),
    "vine": (0.008, 0.008),
    "bush": (0.3, 0.7),
    "tree": (0.12, 0.35),
    "rock": (0.2, 0.5),
}
# Radius (m) of a single grass/vine object when the file gives none (bush/tree/rock objects must give one).
DEFAULT_STEM_RADIUS = {"grass": 0.01, "vine": 0.008}

# Half-width of Spot's footprint plus a margin: no solid may come closer than this to the start position.
START_CLEARANCE_M = 0.45

# Size limits, so that a typo (density: 1000000) is an error rather than gigabytes and minutes: a world's side, and
# how many plants it may hold in all (objects and patch members; solids are placed by dart throwing, O(n^2)).
MAX_SIDE_M = 500.0
MAX_PLANTS = 50_000
MAX_SOLIDS = 2_000

NAME_PATTERN = re.compile(r"[a-z0-9-]+")
BUNDLED_WORLD_DIRS = (REPO_CONFIG_DIR / "worlds", PACKAGE_CONFIG_DIR / "worlds")


class WorldError(ConfigError):
    """A world file is invalid. The message names the file, the key path and what was expected."""


@dataclass(frozen=True)
class Bounds:
    xmin: float
    ymin: float
    xmax: float
    ymax: float

    def contains(self, x: float, y: float) -> bool:
        return self.xmin <= x <= self.xmax and self.ymin <= y <= self.ymax

    @property
    def width(self) -> float:
        return self.xmax - self.xmin

    @property
    def height(self) -> float:
        return self.ymax - self.ymin


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Goal:
    x: float
    y: float
    tolerance: float = 1.0


@dataclass(frozen=True)
class Ground:
    friction: float = 0.9
    reflectivity: float = 0.08


@dataclass(frozen=True)
class Plant:
    """One placed object, from `objects:` or expanded from a patch. World frame, metres, radians.

    Round things (grass stem, vine stem, bush, tree, rock) use radius; walls use length and thickness.
    """

    type: str
    x: float
    y: float
    height: float
    radius: float = 0.0
    length: float = 0.0
    thickness: float = 0.0
    yaw: float = 0.0
    reflectivity: float = 0.0  # resolved: the object's override or the type default

    @property
    def solid(self) -> bool:
        return self.type in SOLID_TYPES

    def distance_to(self, x: float, y: float) -> float:
        """Distance (m) from point (x, y) to this object's footprint (0 inside): disc, or the wall's rectangle."""
        if self.type == "wall":
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            dx, dy = x - self.x, y - self.y
            along, across = c * dx + s * dy, -s * dx + c * dy
            ex = max(abs(along) - self.length / 2, 0.0)
            ey = max(abs(across) - self.thickness / 2, 0.0)
            return math.hypot(ex, ey)
        return max(math.hypot(x - self.x, y - self.y) - self.radius, 0.0)


@dataclass(frozen=True)
class Patch:
    """A region filled procedurally with one type. Exactly one of polygon / circle is set."""

    type: str
    density: float
    height: tuple[float, float]
    polygon: tuple[tuple[float, float], ...] | None = None
    circle: tuple[float, float, float] | None = None  # x, y, radius
    radius: tuple[float, float] | None = None          # trees/bushes/rocks: plant radius range
    reflectivity: float | None = None

    @property
    def area(self) -> float:
        """Area of the region, m^2."""
        if self.circle is not None:
            return math.pi * self.circle[2] ** 2
        return polygon_area(self.polygon)

    @property
    def radius_range(self) -> tuple[float, float]:
        """The plant radius range: the file's, or the type default."""
        return self.radius if self.radius is not None else DEFAULT_PATCH_RADIUS[self.type]

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Which of the (N, 2) world points (m) lie inside the region: (N,) bool."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self.circle is not None:
            cx, cy, r = self.circle
            return (xy[:, 0] - cx) ** 2 + (xy[:, 1] - cy) ** 2 <= r * r
        return points_in_polygon(xy[:, 0], xy[:, 1], self.polygon)

    def bbox(self) -> tuple[float, float, float, float]:
        """xmin, ymin, xmax, ymax of the region."""
        if self.circle is not None:
            cx, cy, r = self.circle
            return cx - r, cy - r, cx + r, cy + r
        pts = np.asarray(self.polygon, dtype=float)
        return float(pts[:, 0].min()), float(pts[:, 1].min()), float(pts[:, 0].max()), float(pts[:, 1].max())


@dataclass(frozen=True)
class World:
    name: str
    bounds: Bounds
    start: Pose2D
    goal: Goal
    description: str = ""
    time_limit_s: float = 120.0
    seed: int = 0
    ground: Ground = field(default_factory=Ground)
    objects: tuple[Plant, ...] = ()
    patches: tuple[Patch, ...] = ()
    source: str = field(default="<memory>", compare=False)  # the file it was loaded from, for messages

    @property
    def start_goal_distance(self) -> float:
        """Straight-line distance (m) from start to goal."""
        return math.hypot(self.goal.x - self.start.x, self.goal.y - self.start.y)


# ------------------------------------------------------------------------------------------------------- parsing


class _Reader:
    """Typed access to one YAML mapping, raising WorldError with the file and the key path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, problem: str):
        raise WorldError(self.source, key, problem)

    def mapping(self, value: Any, key: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> Mapping:
        if not isinstance(value, Mapping):
            self.fail(key or "<top>", f"expected a mapping, got {_describe(value)}")
        prefix = f"{key}." if key else ""
        for name in value:
            if name not in allowed:
                self.fail(f"{prefix}{name}", f"unknown key (expected one of: {', '.join(allowed)})")
        for name in required:
            if name not in value:
                self.fail(f"{prefix}{name}", "required key is missing")
        return value

    def number(self, value: Any, key: str, *, positive: bool = False, non_negative: bool = False,
               unit_interval: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
            self.fail(key, f"expected a number, got {_describe(value)}")
        value = float(value)
        if positive and value <= 0:
            self.fail(key, f"expected a positive number, got {value:g}")
        if non_negative and value < 0:
            self.fail(key, f"expected a number >= 0, got {value:g}")
        if unit_interval and not 0.0 <= value <= 1.0:
            self.fail(key, f"expected a number in [0, 1], got {value:g}")
        return value

    def range(self, value: Any, key: str) -> tuple[float, float]:
        """[lo, hi] with 0 < lo <= hi (metres); a single number means a fixed value."""
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            v = self.number(value, key, positive=True)
            return (v, v)
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            self.fail(key, f"expected a range [min, max] of two positive numbers, got {_describe(value)}")
        lo = self.number(value[0], f"{key}[0]", positive=True)
        hi = self.number(value[1], f"{key}[1]", positive=True)
        if lo > hi:
            self.fail(key, f"expected [min, max] with min <= max, got [{lo:g}, {hi:g}]")
        return (lo, hi)


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


_TOP_KEYS = ("format", "name", "description", "bounds", "start", "goal", "time_limit_s", "seed", "ground",
             "objects", "patches")
_ROUND_OBJECT_KEYS = ("type", "x", "y", "radius", "height", "reflectivity")
_WALL_KEYS = ("type", "x", "y", "length", "thickness", "height", "yaw", "reflectivity")
_PATCH_KEYS = ("type", "polygon", "circle", "density", "height", "radius", "reflectivity")


def _parse_format(r: _Reader, value: Any) -> None:
    if value == WORLD_FORMAT:
        return
    if isinstance(value, str) and value.startswith(FORMAT_PREFIX):
        r.fail("format", f"unknown format version {value!r}: this version of spot-vapor reads {WORLD_FORMAT!r} "
                         f"(a file written for a newer spot-vapor needs that newer version)")
    r.fail("format", f"expected {WORLD_FORMAT!r}, got {_describe(value)}")


def _item_type(r: _Reader, data: Any, key: str, allowed: tuple[str, ...], hints: Mapping | None = None) -> str:
    """The ``type`` of one objects[]/patches[] entry, checked against ``allowed`` (shared by both lists)."""
    if not isinstance(data, Mapping):
        r.fail(key, f"expected a mapping with a type, got {_describe(data)}")
    if "type" not in data:
        r.fail(f"{key}.type", f"required key is missing (expected one of: {', '.join(allowed)})")
    kind = data["type"]
    if kind not in allowed:
        hint = (hints or {}).get(kind, "") if isinstance(kind, str) else ""
        r.fail(f"{key}.type", f"expected one of: {', '.join(allowed)}; got {_describe(kind)}{hint}")
    return kind


def _parse_object(r: _Reader, data: Any, key: str) -> Plant:
    kind = _item_type(r, data, key, OBJECT_TYPES)
    refl_key = f"{key}.reflectivity"
    if kind == "wall":
        r.mapping(data, key, _WALL_KEYS, ("x", "y", "length", "thickness", "height"))
        return Plant(
            type=kind,
            x=r.number(data["x"], f"{key}.x"),
            y=r.number(data["y"], f"{key}.y"),
            height=r.number(data["height"], f"{key}.height", positive=True),
            length=r.number(data["length"], f"{key}.length", positive=True),
            thickness=r.number(data["thickness"], f"{key}.thickness", positive=True),
            yaw=r.number(data.get("yaw", 0.0), f"{key}.yaw"),
            reflectivity=r.number(data.get("reflectivity", DEFAULT_REFLECTIVITY[kind]), refl_key, unit_interval=True),
        )
    required = ("x", "y", "height") if kind in DEFAULT_STEM_RADIUS else ("x", "y", "radius", "height")
    r.mapping(data, key, _ROUND_OBJECT_KEYS, required)
    return Plant(
        type=kind,
        x=r.number(data["x"], f"{key}.x"),
        y=r.number(data["y"], f"{key}.y"),
        height=r.number(data["height"], f"{key}.height", positive=True),
        radius=r.number(data.get("radius", DEFAULT_STEM_RADIUS.get(kind)), f"{key}.radius", positive=True),
        reflectivity=r.number(data.get("reflectivity", DEFAULT_REFLECTIVITY[kind]), refl_key, unit_interval=True),
    )


def _parse_patch(r: _Reader, data: Any, key: str) -> Patch:
    kind = _item_type(r, data, key, PATCH_TYPES,
                      {"wall": " (walls are placed one by one under objects:)"})
    r.mapping(data, key, _PATCH_KEYS, ("density", "height"))
    has_polygon, has_circle = "polygon" in data, "circle" in data
    if has_polygon == has_circle:
        r.fail(key, "expected exactly one region: polygon: [[x, y], ...] or circle: {x, y, radius}"
                    + (", got both" if has_polygon else ", got neither"))
    polygon = circle = None
    if has_polygon:
        pkey = f"{key}.polygon"
        value = data["polygon"]
        if not isinstance(value, (list, tuple)):
            r.fail(pkey, f"expected a list of [x, y] points, got {_describe(value)}")
        if len(value) < 3:
            r.fail(pkey, f"expected a polygon of at least 3 [x, y] points, got {len(value)}")
        points = []
        for i, pt in enumerate(value):
            if not isinstance(pt, (list, tuple)) or len(pt) != 2:
                r.fail(f"{pkey}[{i}]", f"expected a point [x, y], got {_describe(pt)}")
            points.append((r.number(pt[0], f"{pkey}[{i}][0]"), r.number(pt[1], f"{pkey}[{i}][1]")))
        polygon = tuple(points)
        if polygon_area(polygon) < 1e-9:
            r.fail(pkey, "expected a polygon enclosing a non-zero area, got collinear points")
    else:
        ckey = f"{key}.circle"
        c = r.mapping(data["circle"], ckey, ("x", "y", "radius"), ("x", "y", "radius"))
        circle = (r.number(c["x"], f"{ckey}.x"), r.number(c["y"], f"{ckey}.y"),
                  r.number(c["radius"], f"{ckey}.radius", positive=True))
    return Patch(
        type=kind,
        density=r.number(data["density"], f"{key}.density", non_negative=True),
        height=r.range(data["height"], f"{key}.height"),
        polygon=polygon,
        circle=circle,
        radius=r.range(data["radius"], f"{key}.radius") if "radius" in data else None,
        reflectivity=(r.number(data["reflectivity"], f"{key}.reflectivity", unit_interval=True)
                      if "reflectivity" in data else None),
    )


def _parse_list(r: _Reader, data: Mapping, key: str, parse_item) -> tuple:
    value = data.get(key)
    if value is None:
        return ()
    if not isinstance(value, (list, tuple)):
        r.fail(key, f"expected a list, got {_describe(value)}")
    return tuple(parse_item(r, item, f"{key}[{i}]") for i, item in enumerate(value))


def parse_world(data: Any, source: str = "<memory>") -> World:
    """Validate a world document (the result of yaml.safe_load) and build the World. Raises WorldError.

    Checks every rule of world-format.md: keys, format, types, sizes, start/goal inside bounds, and a start
    clear of every solid (explicit objects and solid patch members) by START_CLEARANCE_M.
    """
    r = _Reader(str(source))
    if data is None:
        r.fail("<top>", f"the file is empty; expected a world mapping starting with format: {WORLD_FORMAT}")
    if not isinstance(data, Mapping):
        r.fail("<top>", f"expected a world mapping, got {_describe(data)}")
    # The format first: a file of another version should say so, not trip over the keys that version added.
    if "format" not in data:
        r.fail("format", f"required key is missing (expected format: {WORLD_FORMAT})")
    _parse_format(r, data["format"])
    r.mapping(data, "", _TOP_KEYS, ("name", "bounds", "start", "goal"))

    name = data["name"]
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        r.fail("name", f"expected a name of lowercase letters, digits and dashes ([a-z0-9-]+), got {_describe(name)}")
    description = data.get("description", "")
    if description is None:
        description = ""
    if not isinstance(description, str):
        r.fail("description", f"expected a string, got {_describe(description)}")

    b = r.mapping(data["bounds"], "bounds", ("xmin", "ymin", "xmax", "ymax"), ("xmin", "ymin", "xmax", "ymax"))
    bounds = Bounds(*(r.number(b[k], f"bounds.{k}") for k in ("xmin", "ymin", "xmax", "ymax")))
    if bounds.xmax <= bounds.xmin:
        r.fail("bounds.xmax", f"expected xmax > xmin, got xmin={bounds.xmin:g}, xmax={bounds.xmax:g}")
    if bounds.ymax <= bounds.ymin:
        r.fail("bounds.ymax", f"expected ymax > ymin, got ymin={bounds.ymin:g}, ymax={bounds.ymax:g}")
    if max(bounds.width, bounds.height) > MAX_SIDE_M:
        r.fail("bounds", f"{bounds.width:g} x {bounds.height:g} m; expected at most {MAX_SIDE_M:g} m on a side")

    s = r.mapping(data["start"], "start", ("x", "y", "yaw"), ("x", "y"))
    start = Pose2D(r.number(s["x"], "start.x"), r.number(s["y"], "start.y"), r.number(s.get("yaw", 0.0), "start.yaw"))
    g = r.mapping(data["goal"], "goal", ("x", "y", "tolerance"), ("x", "y"))
    goal = Goal(r.number(g["x"], "goal.x"), r.number(g["y"], "goal.y"),
                r.number(g.get("tolerance", 1.0), "goal.tolerance", positive=True))
    for key, pt in (("start", start), ("goal", goal)):
        if not bounds.contains(pt.x, pt.y):
            r.fail(key, f"({pt.x:g}, {pt.y:g}) is outside bounds x [{bounds.xmin:g}, {bounds.xmax:g}], "
                        f"y [{bounds.ymin:g}, {bounds.ymax:g}]; expected a point inside bounds")

    time_limit = r.number(data.get("time_limit_s", 120.0), "time_limit_s", positive=True)
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        r.fail("seed", f"expected an integer >= 0, got {_describe(seed)}")

    gr = r.mapping(data.get("ground") or {}, "ground", ("friction", "reflectivity"))
    ground = Ground(
        friction=r.number(gr.get("friction", Ground.friction), "ground.friction", non_negative=True),
        reflectivity=r.number(gr.get("reflectivity", Ground.reflectivity), "ground.reflectivity", unit_interval=True),
    )
    objects = _parse_list(r, data, "objects", _parse_object)
    patches = _parse_list(r, data, "patches", _parse_patch)
    _check_plant_counts(r, objects, patches)

    world = World(name=name, bounds=bounds, start=start, goal=goal, description=description,
                  time_limit_s=time_limit, seed=seed, ground=ground, objects=objects, patches=patches,
                  source=str(source))
    _check_start_clear(r, world)
    return world


def _check_plant_counts(r: _Reader, objects: tuple[Plant, ...], patches: tuple[Patch, ...]) -> None:
    """At most MAX_PLANTS plants in all and MAX_SOLIDS solids; the patch that goes over names itself."""
    plants, solids = len(objects), sum(1 for o in objects if o.solid)
    for index, patch in enumerate(patches):
        count = patch_count(patch)
        plants += count
        solids += count if patch.type in SOLID_TYPES else 0
        if plants > MAX_PLANTS or solids > MAX_SOLIDS:
            limit = f"{MAX_SOLIDS} trees and rocks" if solids > MAX_SOLIDS else f"{MAX_PLANTS} plants"
            r.fail(f"patches[{index}].density", f"{patch.density:g} per m^2 over {patch.area:.4g} m^2 is {count:.4g} "
                                                f"plants; expected at most {limit} in the whole world")


def patch_count(patch: Patch) -> float:
    """How many members a patch holds: round(density x area)."""
    return round(patch.density * patch.area)


def _check_start_clear(r: _Reader, world: World) -> None:
    sx, sy = world.start.x, world.start.y
    for i, obj in enumerate(world.objects):
        if obj.solid and obj.distance_to(sx, sy) < START_CLEARANCE_M:
            r.fail("start", f"({sx:g}, {sy:g}) is inside or within {START_CLEARANCE_M} m of solid objects[{i}] "
                            f"({obj.type} at ({obj.x:g}, {obj.y:g})); expected the robot to start clear of every "
                            f"tree, wall and rock")
    # Patch members are placed clear of the start by expand_world; check it holds, so a bug there cannot slip by.
    for index, patch in enumerate(world.patches):
        if patch.type in SOLID_TYPES:
            for plant in _expand_patch(world, index, patch):
                if plant.distance_to(sx, sy) < START_CLEARANCE_M - 1e-9:
                    r.fail(f"patches[{index}]", f"a {plant.type} at ({plant.x:g}, {plant.y:g}) covers the start; "
                                                "expected the start clear of solids")


def read_world_yaml(path: str | Path) -> Any:
    """Read a YAML file; unreadable file or YAML syntax error -> WorldError naming the file (and line)."""
    return read_yaml(path, WorldError, "world file")


def bundled_world_names() -> list[str]:
    """Names of the worlds shipped in configs/worlds/ (or the package copy)."""
    names: set[str] = set()
    for directory in BUNDLED_WORLD_DIRS:
        if directory.is_dir():
            names.update(p.stem for p in directory.glob("*.yaml"))
    return sorted(names)


def resolve_world(name_or_path: str | Path) -> Path:
    """A world file path: an existing path as given, or a bundled name ("scenario2" -> configs/worlds/scenario2.yaml)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    text = str(name_or_path)
    if NAME_PATTERN.fullmatch(text):
        for directory in BUNDLED_WORLD_DIRS:
            candidate = directory / f"{text}.yaml"
            if candidate.is_file():
                return candidate
    raise WorldError(text, "", "no such world file, and no bundled world of that name "
                               f"(bundled: {', '.join(bundled_world_names()) or 'none found'})")


def load_world(path: str | Path) -> World:
    """Load and validate a world file (or a bundled world name). Raises WorldError naming file and key."""
    path = resolve_world(path)
    return parse_world(read_world_yaml(path), str(path))


# ----------------------------------------------------------------------------------------------------- expansion


def expand_world(world: World) -> list[Plant]:
    """Every object of the world: ``objects`` as given, then each patch filled with plants, in patch order.

    Deterministic: patch i draws from numpy.random.default_rng([world.seed, i]), so the same file and seed give
    the same list bit for bit, and editing one patch does not move the plants of another. Solid patch members
    that would come within START_CLEARANCE_M of the start are skipped.
    """
    plants = list(world.objects)
    for index, patch in enumerate(world.patches):
        plants.extend(_expand_patch(world, index, patch))
    return plants


def _sample_region(rng: np.random.Generator, patch: Patch, count: int) -> np.ndarray:
    """``count`` points uniform in the patch region: (count, 2)."""
    if count <= 0:
        return np.zeros((0, 2))
    if patch.circle is not None:
        cx, cy, r = patch.circle
        radius = r * np.sqrt(rng.random(count))
        angle = rng.uniform(0.0, 2.0 * math.pi, count)
        return np.column_stack([cx + radius * np.cos(angle), cy + radius * np.sin(angle)])
    xmin, ymin, xmax, ymax = patch.bbox()
    fill = max(patch.area / ((xmax - xmin) * (ymax - ymin)), 1e-3)
    chunks, have = [], 0
    while have < count:
        batch = int(math.ceil((count - have) / fill * 1.2)) + 16
        xy = np.column_stack([rng.uniform(xmin, xmax, batch), rng.uniform(ymin, ymax, batch)])
        xy = xy[patch.contains(xy)]
        chunks.append(xy)
        have += len(xy)
    return np.concatenate(chunks)[:count]


def _expand_patch(world: World, index: int, patch: Patch) -> list[Plant]:
    rng = np.random.default_rng([world.seed, index])
    count = int(patch_count(patch))
    reflectivity = patch.reflectivity if patch.reflectivity is not None else DEFAULT_REFLECTIVITY[patch.type]
    r_lo, r_hi = patch.radius_range
    h_lo, h_hi = patch.height
    if patch.type in SOLID_TYPES:
        # Trees and rocks do not grow into each other: dart throwing, at most 30 candidates per wanted plant.
        candidates = max(count * 30, 0)
        xy = _sample_region(rng, patch, candidates)
        radii = rng.uniform(r_lo, r_hi, candidates)
        heights = rng.uniform(h_lo, h_hi, candidates)
        sx, sy = world.start.x, world.start.y
        kept: list[int] = []
        for i in range(candidates):
            if len(kept) == count:
                break
            x, y, rad = xy[i, 0], xy[i, 1], radii[i]
            if math.hypot(x - sx, y - sy) < rad + START_CLEARANCE_M:
                continue
            if kept:
                k = np.asarray(kept)
                gaps = np.hypot(xy[k, 0] - x, xy[k, 1] - y) - radii[k] - rad
                if np.any(gaps < 0.0):
                    continue
            kept.append(i)
        idx = kept
    else:
        xy = _sample_region(rng, patch, count)
        radii = rng.uniform(r_lo, r_hi, count)
        heights = rng.uniform(h_lo, h_hi, count)
        idx = range(count)
    return [Plant(type=patch.type, x=float(xy[i, 0]), y=float(xy[i, 1]), height=float(heights[i]),
                  radius=float(radii[i]), reflectivity=float(reflectivity)) for i in idx]


def footprint_distance_window(plant: Plant, xs: np.ndarray, ys: np.ndarray, within: float):
    """Distances (m) from grid points to ``plant``'s footprint over the window of the grid (x coordinates ``xs``,
    y coordinates ``ys``, both ascending) that lies within ``within`` of it: ((j0, j1, i0, i1), (j1-j0, i1-i0)
    array, negative inside a disc's radius, 0 inside a wall), or None when the window is empty."""
    p = plant
    reach = (max(p.length, p.thickness) / 2 if p.type == "wall" else p.radius) + within
    i0, i1 = np.searchsorted(xs, [p.x - reach, p.x + reach])
    j0, j1 = np.searchsorted(ys, [p.y - reach, p.y + reach])
    if i0 >= i1 or j0 >= j1:
        return None
    gx, gy = np.meshgrid(xs[i0:i1], ys[j0:j1])
    if p.type == "wall":
        c, s = math.cos(p.yaw), math.sin(p.yaw)
        dx, dy = gx - p.x, gy - p.y
        ex = np.maximum(np.abs(c * dx + s * dy) - p.length / 2, 0.0)
        ey = np.maximum(np.abs(-s * dx + c * dy) - p.thickness / 2, 0.0)
        return (int(j0), int(j1), int(i0), int(i1)), np.hypot(ex, ey)
    return (int(j0), int(j1), int(i0), int(i1)), np.hypot(gx - p.x, gy - p.y) - p.radius


def clear_path_exists(world: World, plants: list[Plant] | None = None, *, clearance: float = 0.35,
                      blocking: frozenset[str] | set[str] = SOLID_TYPES, cell: float = 0.1) -> bool:
    """Whether a disc of radius ``clearance`` (m) can move from the start to within goal tolerance inside the
    bounds without touching any plant whose type is in ``blocking``. Grid search with ``cell``-metre cells.

    A check for world authors (a scenario must be solvable without collisions), not a planner.
    """
    from scipy import ndimage

    if plants is None:
        plants = expand_world(world)
    b = world.bounds
    nx, ny = int(math.ceil(b.width / cell)) + 1, int(math.ceil(b.height / cell)) + 1
    xs = b.xmin + cell * np.arange(nx)
    ys = b.ymin + cell * np.arange(ny)
    blocked = np.zeros((ny, nx), dtype=bool)
    for p in plants:
        if p.type not in blocking:
            continue
        window = footprint_distance_window(p, xs, ys, clearance)
        if window is None:
            continue
        (j0, j1, i0, i1), dist = window
        blocked[j0:j1, i0:i1] |= dist < clearance
    labels, _ = ndimage.label(~blocked)
    si = int(round((world.start.x - b.xmin) / cell))
    sj = int(round((world.start.y - b.ymin) / cell))
    start_label = labels[sj, si]
    if start_label == 0:
        return False
    gx, gy = np.meshgrid(xs, ys)
    near_goal = np.hypot(gx - world.goal.x, gy - world.goal.y) <= world.goal.tolerance
    return bool(np.any(labels[near_goal] == start_label))


def count_by_type(plants: list[Plant]) -> dict[str, int]:
    """How many plants of each type, in OBJECT_TYPES order (types with none are left out)."""
    counts = {t: 0 for t in OBJECT_TYPES}
    for p in plants:
        counts[p.type] = counts.get(p.type, 0) + 1
    return {t: n for t, n in counts.items() if n}
