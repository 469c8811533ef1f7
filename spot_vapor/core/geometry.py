"""Plane geometry shared by the world files (sim/world.py, sim/worldgen.py) and the geofence (perception/geofence.py)."""

from __future__ import annotations

import numpy as np


def polygon_area(polygon) -> float:
    """Area (m^2) of a simple polygon given as (M, 2) vertices in either order (the shoelace formula)."""
    pts = np.asarray(polygon, dtype=float)
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def points_in_polygon(x, y, polygon) -> np.ndarray:
    """Bool array of the broadcast shape of ``x`` and ``y``: the points inside the (M, 2) polygon, by the even-odd
    rule, vectorised over the points (a point on an edge counts either way)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    poly = np.asarray(polygon, dtype=np.float64)
    inside = np.zeros(np.broadcast(x, y).shape, dtype=bool)
    x0, y0 = poly[-1]
    for x1, y1 in poly:
        crosses = (y1 > y) != (y0 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = x1 + (y - y1) * (x0 - x1) / (y0 - y1)
        inside ^= crosses & (x < x_at)
        x0, y0 = x1, y1
    return inside
