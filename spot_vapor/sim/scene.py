"""Builds the PyBullet scene of a World: ground, solid objects and vegetation, with a reflectivity lookup.

Collision groups (sim/collision_groups.py): the ground and solids are STATIC and collide with the robot; active
vegetation is VEGETATION (robot only, see sim/vegetation.py); far vegetation lives in merged static meshes in
RAY_ONLY that collide with nothing. Every body the LiDAR must see has bit STATIC in its collision mask (pybullet
tests a ray as group 1, see sim/lidar.py). Solids are triangle/convex meshes, not primitives: rays against mesh
cylinders are ~9x cheaper than against cylinder primitives.

Bodies are created in a fixed order (ground, then plants in list order) so a scene is the same, uid for uid, for
the same world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pybullet as p

from spot_vapor.sim.collision_groups import RAY_ONLY, ROBOT, STATIC
from spot_vapor.sim.ray_prisms import Prism, prism_of_mesh
from spot_vapor.sim.world import Plant, World

# Bodies rays must see carry bit STATIC (= pybullet's ray filter group) in their mask.
STATIC_MASK = ROBOT | STATIC
RAY_ONLY_MASK = STATIC

SOLID_COLORS = {"tree": (0.45, 0.3, 0.15, 1), "wall": (0.6, 0.6, 0.6, 1), "rock": (0.5, 0.5, 0.45, 1)}
PLANT_COLORS = {"grass": (0.4, 0.8, 0.3, 1), "bush": (0.2, 0.55, 0.2, 1), "vine": (0.55, 0.45, 0.2, 1)}


def polygon_prism(ring: np.ndarray, height: float, z0: float = 0.0,
                  bottom: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """A prism over a convex counter-clockwise polygon ``ring`` (n, 2): vertices (2n, 3), triangles (4n-4, 3), or
    (3n-2, 3) without the bottom cap (a mesh standing on the ground needs none: rays never come from below)."""
    ring = np.asarray(ring, dtype=float)
    n = len(ring)
    verts = np.vstack([np.column_stack([ring, np.full(n, z0)]), np.column_stack([ring, np.full(n, z0 + height)])])
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris += [(i, j, n + j), (i, n + j, n + i)]
    for i in range(1, n - 1):
        if bottom:
            tris.append((0, i + 1, i))
        tris.append((n, n + i, n + i + 1))
    return verts, np.asarray(tris, dtype=np.int64)


def prism_mesh(radius: float, height: float, sides: int = 8, z0: float = 0.0,
               center: Sequence[float] = (0.0, 0.0), bottom: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """A mesh cylinder: regular ``sides``-gon prism of circumradius ``radius`` standing on z0."""
    ang = np.arange(sides) * (2 * math.pi / sides)
    ring = np.stack([center[0] + radius * np.cos(ang), center[1] + radius * np.sin(ang)], axis=1)
    return polygon_prism(ring, height, z0, bottom)


def merge_meshes(meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    verts, tris, offset = [], [], 0
    for v, t in meshes:
        verts.append(v)
        tris.append(t + offset)
        offset += len(v)
    return np.vstack(verts), np.vstack(tris)


def static_mesh_body(client: int, verts: np.ndarray, tris: np.ndarray, group: int, mask: int,
                     rgba=None, gui: bool = False) -> int:
    """A static (mass 0) triangle-mesh body at the origin, vertices in world coordinates."""
    shape = p.createCollisionShape(p.GEOM_MESH, vertices=verts.tolist(), indices=tris.reshape(-1).tolist(),
                                   physicsClientId=client)
    visual = -1
    if gui and rgba is not None:
        visual = p.createVisualShape(p.GEOM_MESH, vertices=verts.tolist(), indices=tris.reshape(-1).tolist(),
                                     rgbaColor=rgba, physicsClientId=client)
    uid = p.createMultiBody(0.0, shape, visual, [0, 0, 0], physicsClientId=client)
    p.setCollisionFilterGroupMask(uid, -1, group, mask, physicsClientId=client)
    return uid


def solid_mesh(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """World-frame mesh of a solid object: trees and rocks as prisms, walls as boxes."""
    if plant.type == "wall":
        hl, ht = plant.length / 2, plant.thickness / 2
        verts, tris = polygon_prism(np.array([[hl, ht], [-hl, ht], [-hl, -ht], [hl, -ht]]), plant.height)
    else:
        verts, tris = prism_mesh(plant.radius, plant.height, sides=12 if plant.type == "tree" else 10)
    cy, sy = math.cos(plant.yaw), math.sin(plant.yaw)
    xy = verts[:, :2] @ np.array([[cy, sy], [-sy, cy]])
    verts = np.column_stack([xy[:, 0] + plant.x, xy[:, 1] + plant.y, verts[:, 2]])
    return verts, tris


@dataclass
class Scene:
    """Handles of the built scene. ``reflectivity[uid]`` is the LiDAR reflectivity of a whole body."""

    client: int
    ground: int = -1
    solids: dict[int, str] = field(default_factory=dict)          # uid -> "tree" | "wall" | "rock"
    reflectivity: dict[int, float] = field(default_factory=dict)  # uid -> 0..1
    ground_reflectivity: float = 0.08
    # Every ray-visible body besides the ground is made of these upright convex prisms (the LiDAR casts rays
    # against them in numpy: sim/ray_prisms.py). Whoever adds a ray-visible body adds its prisms here.
    prisms: list[Prism] = field(default_factory=list)

    def reflectivity_of(self, uid: int, link: int) -> float:
        """The lookup the LiDAR uses; unknown bodies (none expected) reflect like the ground."""
        return self.reflectivity.get(uid, self.ground_reflectivity)


def build_static_scene(client: int, world: World, plants: Sequence[Plant], gui: bool = False) -> Scene:
    """Ground plane and solid objects. Vegetation is added by sim/vegetation.VegetationField."""
    scene = Scene(client=client, ground_reflectivity=world.ground.reflectivity)
    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_PLANE, rgbaColor=(0.55, 0.5, 0.4, 1), physicsClientId=client) if gui else -1
    scene.ground = p.createMultiBody(0.0, plane, visual, [0, 0, 0], physicsClientId=client)
    p.changeDynamics(scene.ground, -1, lateralFriction=world.ground.friction, physicsClientId=client)
    p.setCollisionFilterGroupMask(scene.ground, -1, STATIC, STATIC_MASK, physicsClientId=client)
    scene.reflectivity[scene.ground] = world.ground.reflectivity
    for plant in plants:
        if not plant.solid:
            continue
        verts, tris = solid_mesh(plant)
        uid = static_mesh_body(client, verts, tris, STATIC, STATIC_MASK, SOLID_COLORS.get(plant.type), gui)
        p.changeDynamics(uid, -1, lateralFriction=0.6, physicsClientId=client)
        scene.solids[uid] = plant.type
        scene.reflectivity[uid] = plant.reflectivity
        scene.prisms.append(prism_of_mesh(verts, bottom=True, body=uid))
    return scene
