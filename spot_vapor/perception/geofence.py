"""The geofence: the site's boundary, a polygon the robot must stay inside.

Everything outside it is solid to the planner: the admissible velocities (control/admissible.py, through
``Observation.remembered_solid``) and the route planner (control/route.py, through the terrain memory's ``solid``)
treat it like a wall, so no method that drives the planner's candidates leaves the site.

In the simulator the fence is the world's ``bounds``. On a robot it is a file given with ``--geofence FILE``::

    format: spot-vapor-geofence/1
    frame: start                 # x forward, y left of the robot's pose at the start of the run (metres)
    polygon: [[-2, -5], [30, -5], [30, 5], [-2, 5]]

``polygon`` has at least three vertices, listed either way round, not closed (the last vertex joins the first).
The start pose must lie inside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spot_vapor.core.geometry import points_in_polygon, polygon_area
from spot_vapor.perception.costmaps import cell_centers

GEOFENCE_FORMAT = "spot-vapor-geofence/1"
FRAMES = ("start", "world", "odom")


@dataclass(frozen=True)
class Geofence:
    """polygon: (P, 2) float64 vertices in ``frame`` (m); frame: start (relative to the start pose, x forward,
    y left), world (a world file's frame) or odom."""

    polygon: np.ndarray
    frame: str = "start"

    def __post_init__(self):
        poly = np.asarray(self.polygon, dtype=np.float64)
        if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
            raise ValueError(f"a geofence polygon is (P >= 3, 2) vertices, got shape {poly.shape}")
        if not np.isfinite(poly).all():
            raise ValueError("a geofence polygon's vertices must be finite")
        if self.frame not in FRAMES:
            raise ValueError(f"geofence frame must be one of {', '.join(FRAMES)}, got {self.frame!r}")
        object.__setattr__(self, "polygon", poly)

    @classmethod
    def from_bounds(cls, bounds) -> "Geofence":
        """The rectangle of a world's ``bounds`` (world frame)."""
        b = bounds
        return cls(np.array([[b.xmin, b.ymin], [b.xmax, b.ymin], [b.xmax, b.ymax], [b.xmin, b.ymax]]), "world")

    @property
    def area_m2(self) -> float:
        return polygon_area(self.polygon)

    def transformed(self, pose, frame: str) -> "Geofence":
        """This fence carried by the rigid transform ``pose`` (x, y, yaw): a point p becomes pose ∘ p."""
        c, s = math.cos(pose[2]), math.sin(pose[2])
        p = self.polygon
        return Geofence(np.stack([pose[0] + c * p[:, 0] - s * p[:, 1], pose[1] + s * p[:, 0] + c * p[:, 1]], 1), frame)

    def inside(self, x, y) -> np.ndarray:
        """Bool array of the points' shape: inside the polygon (geometry.points_in_polygon: even-odd rule; a point
        on an edge counts either way, which a 0.25 m grid never depends on)."""
        return points_in_polygon(x, y, self.polygon)

    def outside_in_body(self, x: float, y: float, yaw: float, n: int, beta: float) -> np.ndarray:
        """(n, n) bool robot-centric grid (perception/costmaps.py layout: rows along body x) of the cells whose
        centre lies outside the fence, for a robot at pose (x, y, yaw) in the fence's frame."""
        bx, by = np.meshgrid(*cell_centers(n, beta), indexing="ij")
        c, s = math.cos(yaw), math.sin(yaw)
        return ~self.inside(x + c * bx - s * by, y + s * bx + c * by)


def load_geofence(path) -> Geofence:
    """Read and check a geofence file (module docstring). Raises ConfigError naming the file and key."""
    import yaml

    from spot_vapor.config import ConfigError

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(path, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(path, "", f"cannot be read as text ({exc})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(path, "", f"not valid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(path, "", "expected a mapping with format, frame and polygon")
    unknown = sorted(set(data) - {"format", "frame", "polygon"})
    if unknown:
        raise ConfigError(path, unknown[0], "unknown key; known: format, frame, polygon")
    if data.get("format") != GEOFENCE_FORMAT:
        raise ConfigError(path, "format", f"expected {GEOFENCE_FORMAT!r}, got {data.get('format')!r}")
    frame = data.get("frame", "start")
    if frame not in ("start", "odom"):
        raise ConfigError(path, "frame", f"expected start or odom, got {frame!r}")
    vertices = data.get("polygon")
    if not isinstance(vertices, list) or len(vertices) < 3:
        raise ConfigError(path, "polygon", "expected a list of at least three [x, y] vertices")
    points = []
    for k, v in enumerate(vertices):
        ok = isinstance(v, (list, tuple)) and len(v) == 2 and all(
            isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)
        if not ok:
            raise ConfigError(path, f"polygon[{k}]", f"expected [x, y] with finite numbers, got {v!r}")
        points.append([float(v[0]), float(v[1])])
    fence = Geofence(np.array(points), frame)
    if fence.area_m2 < 1.0:
        raise ConfigError(path, "polygon", f"encloses {fence.area_m2:.2g} m^2; expected at least 1 m^2")
    if frame == "start" and not bool(fence.inside(0.0, 0.0)):
        raise ConfigError(path, "polygon", "the start pose (0, 0) is outside the polygon")
    return fence
