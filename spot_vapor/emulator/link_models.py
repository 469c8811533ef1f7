"""The simulated Spot's links as Wavefront OBJ models, from the URDF's visual primitives (sim/spot_model.py).

``link_models()`` -> {link name: OBJ text}: each box, sphere and cylinder of a link's visuals as a triangle mesh in
the link frame (the URDF's visual origins have no rotation). Served by RobotState's GetRobotLinkModel.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET

from spot_vapor.sim import spot_model

SEGMENTS = 12


def _box(sx, sy, sz):
    verts = [(x * sx / 2, y * sy / 2, z * sz / 2) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return verts, [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]


def _cylinder(r, length):
    verts = [(0.0, 0.0, -length / 2), (0.0, 0.0, length / 2)]
    for z in (-length / 2, length / 2):
        verts += [(r * math.cos(2 * math.pi * k / SEGMENTS), r * math.sin(2 * math.pi * k / SEGMENTS), z)
                  for k in range(SEGMENTS)]
    tris = []
    for k in range(SEGMENTS):
        a, b = 2 + k, 2 + (k + 1) % SEGMENTS
        tris += [(0, b, a), (1, a + SEGMENTS, b + SEGMENTS), (a, b, b + SEGMENTS), (a, b + SEGMENTS, a + SEGMENTS)]
    return verts, tris


def _sphere(r):
    rings = SEGMENTS // 2
    verts = [(r * math.sin(math.pi * i / rings) * math.cos(2 * math.pi * k / SEGMENTS),
              r * math.sin(math.pi * i / rings) * math.sin(2 * math.pi * k / SEGMENTS),
              r * math.cos(math.pi * i / rings)) for i in range(rings + 1) for k in range(SEGMENTS)]
    tris = []
    for i in range(rings):
        for k in range(SEGMENTS):
            a, b = i * SEGMENTS + k, i * SEGMENTS + (k + 1) % SEGMENTS
            tris += [(a, a + SEGMENTS, b), (b, a + SEGMENTS, b + SEGMENTS)]
    return verts, tris


def _geometry(geom):
    shape = geom[0]
    if shape.tag == "box":
        return _box(*(float(v) for v in shape.get("size").split()))
    if shape.tag == "cylinder":
        return _cylinder(float(shape.get("radius")), float(shape.get("length")))
    if shape.tag == "sphere":
        return _sphere(float(shape.get("radius")))
    raise ValueError(f"unsupported URDF geometry {shape.tag!r}")


@functools.lru_cache(maxsize=1)
def link_models() -> dict[str, str]:
    models = {}
    for link in ET.fromstring(spot_model.urdf_text()).iter("link"):
        lines, base = [f"# {link.get('name')}: spot-vapor simulated Spot, link frame, metres"], 1
        for visual in link.iter("visual"):
            ox, oy, oz = (float(v) for v in visual.find("origin").get("xyz").split())
            verts, tris = _geometry(visual.find("geometry"))
            lines += [f"v {x + ox:.5f} {y + oy:.5f} {z + oz:.5f}" for x, y, z in verts]
            lines += [f"f {a + base} {b + base} {c + base}" for a, b, c in tris]
            base += len(verts)
        models[link.get("name")] = "\n".join(lines) + "\n"
    return models
