"""The simulated VLP-16 (spot_vapor/sim/lidar.py) against real PyBullet DIRECT scenes."""

import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from spot_vapor.config import ConfigError, from_dict
from spot_vapor.sim import collision_groups as cg
from spot_vapor.config.sim import LidarConfig
from spot_vapor.sim.lidar import (Lidar, create_mesh_shape, cylinder_mesh, merged_mesh, mesh_cylinder_shape,
                                  quat_to_matrix, ray_visible_mask)

BODY_Z = 0.5                       # body centre height in these scenes; the ground is world z = 0
STATIC_MASK = ray_visible_mask(cg.ROBOT | cg.VEGETATION)
REFLECTIVITY = {"grass": 0.25, "bush": 0.55, "vine": 0.65, "tree": 0.90}


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def add_body(cid, shape, pos, group=cg.STATIC, mask=STATIC_MASK, mass=0.0, quat=(0, 0, 0, 1)):
    body = p.createMultiBody(mass, shape, basePosition=pos, baseOrientation=quat, physicsClientId=cid)
    p.setCollisionFilterGroupMask(body, -1, group, mask, physicsClientId=cid)
    return body


def add_ground(cid):
    return add_body(cid, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), [0, 0, 0])


def add_box(cid, pos, half, **kw):
    return add_body(cid, p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid), pos, **kw)


def quiet_config(**kw):
    """No noise unless asked: geometry tests compare against exact positions."""
    return LidarConfig(**{"range_noise_m": 0.0, "intensity_noise": 0.0, **kw})


def constant(value):
    return lambda body, link: value


def to_world(points, pos, quat):
    return points[:, :3] @ quat_to_matrix(quat).T + np.asarray(pos)


def test_box_returns_land_on_the_box_in_the_body_frame_of_a_rotated_robot(client):
    add_ground(client)
    # Robot at (1, 2) facing +y (yaw 90 deg); a 1 m cube 3 m ahead of it, i.e. at body x = 3.
    box = add_box(client, [1.0, 5.0, 0.5], [0.5, 0.5, 0.5])
    pos, quat = [1.0, 2.0, BODY_Z], p.getQuaternionFromEuler([0, 0, math.pi / 2])
    lidar = Lidar(client, LidarConfig(), np.random.default_rng(0))
    scan = lidar.scan(pos, quat, lambda b, l: 0.8 if b == box else 0.1, time_s=12.5)

    assert scan.time_s == 12.5 and scan.source == "sim"
    assert scan.points.dtype == np.float32 and scan.points.shape[1] == 4
    on_box = scan.points[scan.points[:, 2] > -BODY_Z + 0.05]        # everything off the ground
    assert len(on_box) > 50
    # The face nearest the robot is the plane body x = 2.5; range noise is 1 cm.
    assert np.allclose(on_box[:, 0], 2.5, atol=0.05)
    assert np.all(np.abs(on_box[:, 1]) <= 0.5 + 0.05)
    assert np.all((on_box[:, 2] > -BODY_Z) & (on_box[:, 2] <= 0.5 + 0.05))


def test_every_return_lies_on_the_scene_surfaces_for_a_tilted_robot(client):
    add_ground(client)
    add_box(client, [4.0, -1.0, 1.0], [0.5, 2.0, 1.0])            # faces at x = 3.5..4.5, y = -3..1, z = 0..2
    pos = [0.5, 0.3, BODY_Z]
    quat = p.getQuaternionFromEuler([0.15, -0.1, 0.7])             # roll, pitch, yaw
    scan = Lidar(client, quiet_config(), np.random.default_rng(0)).scan(pos, quat, constant(0.5), 0.0)
    world = to_world(scan.points, pos, quat)
    on_ground = np.abs(world[:, 2]) < 1e-3
    inside_box = ((world[:, 0] > 3.5 - 1e-3) & (world[:, 0] < 4.5 + 1e-3) & (world[:, 1] > -3 - 1e-3)
                  & (world[:, 1] < 1 + 1e-3) & (world[:, 2] < 2 + 1e-3))
    assert on_ground.sum() > 1000 and inside_box.sum() > 100
    assert np.all(on_ground | inside_box)


def test_robot_body_is_not_seen_but_a_static_body_in_its_place_is(client):
    add_ground(client)
    pos, quat = [0.0, 0.0, BODY_Z], [0, 0, 0, 1]
    # Spot-sized body (1.1 x 0.5 x 0.2 m) centred on the body origin, 0.1 m below the sensor: the lower rings
    # pointing forward and backward pass over it within 0.4..0.6 m.
    robot_mask = cg.STATIC | cg.VEGETATION
    robot = add_box(client, [0, 0, BODY_Z], [0.55, 0.25, 0.1], group=cg.ROBOT, mask=robot_mask)
    lidar = Lidar(client, quiet_config(), np.random.default_rng(0))
    scan = lidar.scan(pos, quat, constant(0.5), 0.0)
    assert len(scan.points) == 8 * 900                              # every downward ray reaches the ground
    assert np.allclose(scan.points[:, 2], -BODY_Z, atol=1e-4)

    p.setCollisionFilterGroupMask(robot, -1, cg.STATIC, STATIC_MASK, physicsClientId=client)
    blocked = lidar.scan(pos, quat, constant(0.5), 0.0)
    on_body = np.abs(blocked.points[:, 2] - 0.1) < 1e-4              # the box top, body z = +0.1
    assert on_body.sum() > 100


def test_ray_only_body_is_seen_and_collides_with_nothing(client):
    add_ground(client)
    far_vegetation = add_box(client, [3.0, 0.0, 0.5], [0.2, 2.0, 0.5], group=cg.RAY_ONLY,
                             mask=ray_visible_mask(0))
    scan = Lidar(client, quiet_config(), np.random.default_rng(0)).scan([0, 0, BODY_Z], [0, 0, 0, 1],
                                                                        constant(0.5), 0.0)
    off_ground = scan.points[scan.points[:, 2] > -BODY_Z + 0.01]
    assert len(off_ground) > 50 and np.allclose(off_ground[:, 0], 2.8, atol=1e-3)

    # A dynamic robot-group ball dropped onto it falls straight through (and lands on the ground).
    ball_shape = p.createCollisionShape(p.GEOM_SPHERE, radius=0.1, physicsClientId=client)
    ball = add_body(client, ball_shape, [3.0, 0.0, 1.5], group=cg.ROBOT, mask=cg.STATIC | cg.VEGETATION, mass=1.0)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    for _ in range(480):
        p.stepSimulation(physicsClientId=client)
        assert not p.getContactPoints(ball, far_vegetation, physicsClientId=client)
    assert p.getBasePositionAndOrientation(ball, physicsClientId=client)[0][2] < 0.15


def test_pybullet_rays_skip_bodies_whose_mask_lacks_the_ray_group_bit(client):
    """Documents the pybullet 3.2.7 behaviour the scene builder must respect (docs/lidar.md)."""
    add_ground(client)
    hidden = add_box(client, [3.0, 0.0, 0.5], [0.2, 2.0, 0.5], group=cg.RAY_ONLY, mask=0)
    lidar = Lidar(client, quiet_config(), np.random.default_rng(0))
    scan = lidar.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0)
    assert not np.any(scan.points[:, 2] > -BODY_Z + 0.01)           # mask 0: invisible
    p.setCollisionFilterGroupMask(hidden, -1, cg.VEGETATION, cg.ROBOT, physicsClientId=client)
    scan = lidar.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0)
    assert not np.any(scan.points[:, 2] > -BODY_Z + 0.01)           # "collides with the robot only": invisible
    p.setCollisionFilterGroupMask(hidden, -1, cg.VEGETATION, ray_visible_mask(cg.ROBOT), physicsClientId=client)
    scan = lidar.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0)
    assert np.sum(scan.points[:, 2] > -BODY_Z + 0.01) > 50


def stalk_field(cid, rng, count, radius_range, use_mesh):
    """Upright stalks at 1..5 m around the origin; returns their body ids."""
    bodies = []
    for _ in range(count):
        r = rng.uniform(1.0, 5.0)
        a = rng.uniform(0, 2 * math.pi)
        radius = rng.uniform(*radius_range)
        height = rng.uniform(0.8, 1.5)
        if use_mesh:
            shape = mesh_cylinder_shape(cid, radius, height)
        else:
            shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=cid)
        bodies.append(add_body(cid, shape, [r * math.cos(a), r * math.sin(a), height / 2]))
    return bodies


@pytest.mark.parametrize("use_mesh", [True, False], ids=["mesh-stalks", "cylinder-primitives"])
def test_mean_intensity_per_material_within_5m_is_calibrated(client, use_mesh):
    rng = np.random.default_rng(3)
    ground = add_ground(client)
    material_of = {ground: 0.08}
    for index, material in enumerate(REFLECTIVITY):
        radius_range = (0.12, 0.35) if material == "tree" else (0.01, 0.06)
        for body in stalk_field(client, rng, 40, radius_range, use_mesh):
            material_of[body] = index
    reflectivity = list(REFLECTIVITY.values())
    lidar = Lidar(client, LidarConfig(), np.random.default_rng(0))

    sums = np.zeros(4)
    counts = np.zeros(4)
    for k in range(4):                                   # a few poses for enough returns per material
        pos = [0.3 * k - 0.45, 0.2 * k - 0.3, BODY_Z]
        quat = p.getQuaternionFromEuler([0, 0, 0.4 * k])
        hits = {}

        def reflectivity_of(body, link):
            return 0.08 if body == ground else reflectivity[material_of[body]]

        scan = lidar.scan(pos, quat, reflectivity_of, float(k))
        # Attribute each return to a stalk: recast the one ray to learn what it hit (tests only).
        world = to_world(scan.points, pos, quat)
        origin = to_world(np.array([[0, 0, lidar.config.mount_z_m]]), pos, quat)[0]
        ends = origin + (world - origin) * 1.02
        results = p.rayTestBatch(np.broadcast_to(origin, ends.shape).copy(), ends, numThreads=1,
                                 collisionFilterMask=cg.RAY_MASK, physicsClientId=client)
        body_hit = np.array([r[0] for r in results])
        distance = np.linalg.norm(scan.points[:, :3] - [0, 0, lidar.config.mount_z_m], axis=1)
        for body, intensity, d in zip(body_hit, scan.points[:, 3], distance):
            if body != ground and body in material_of and d <= 5.0:
                hits.setdefault(material_of[body], []).append(intensity)
        for index, values in hits.items():
            sums[index] += np.sum(values)
            counts[index] += len(values)

    assert np.all(counts > 200), counts
    mean_fraction = sums / counts / 255.0
    for index, material in enumerate(REFLECTIVITY):
        rho = reflectivity[index]
        assert abs(mean_fraction[index] - rho) <= 0.10 * rho, (material, mean_fraction[index])   # the contract
        assert abs(mean_fraction[index] - rho) <= 0.04 * rho, (material, mean_fraction[index])   # as calibrated
    # The context switch's band [0.5, 0.75] of the 255 maximum: bush and vine in, grass and trees out.
    inside = (mean_fraction >= 0.5) & (mean_fraction <= 0.75)
    assert list(inside) == [False, True, True, False], mean_fraction
    assert np.all(np.diff(mean_fraction) > 0)            # ordering follows reflectivity


def test_intensity_falls_off_gently_with_range(client):
    # Broad walls face-on at 3 m and at 40 m: near and far returns with the same incidence.
    add_box(client, [3.5, 0.0, 0.0], [0.5, 1.0, 3.0])
    add_box(client, [-40.5, 0.0, 0.0], [0.5, 30.0, 30.0])
    scan = Lidar(client, quiet_config(), np.random.default_rng(0)).scan([0, 0, BODY_Z], [0, 0, 0, 1],
                                                                        constant(0.6), 0.0)
    straight = np.abs(scan.points[:, 1]) < 0.05
    near_i = scan.points[straight & (scan.points[:, 0] > 0) & (np.abs(scan.points[:, 2] - 0.2) < 0.3), 3]
    far_i = scan.points[straight & (scan.points[:, 0] < 0) & (np.abs(scan.points[:, 2] - 0.2) < 1.0), 3]
    assert len(near_i) and len(far_i)
    ratio = far_i.mean() / near_i.mean()
    assert 0.3 < ratio < 0.8                             # weaker, but still a strong return at 40 m


def test_oblique_surfaces_return_less_than_face_on_ones(client):
    # The same wall 3 m ahead, face-on and turned by 60 degrees: f(60) / f(0) = (a + (1 - a) / 2) / 1.
    lidar = Lidar(client, quiet_config(), np.random.default_rng(0))

    def mean_straight_ahead(yaw):
        wall = add_box(client, [3.0, 0.0, 0.5], [0.05, 1.5, 1.0], quat=p.getQuaternionFromEuler([0, 0, yaw]))
        scan = lidar.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.6), 0.0)
        p.removeBody(wall, physicsClientId=client)
        ahead = (np.abs(scan.points[:, 1]) < 0.3) & (scan.points[:, 0] > 0) & (np.abs(scan.points[:, 2] - 0.2) < 0.1)
        return scan.points[ahead, 3].mean()

    a = LidarConfig().incidence_floor
    ratio = mean_straight_ahead(math.radians(60)) / mean_straight_ahead(0.0)
    assert abs(ratio - (a + (1 - a) * 0.5)) < 0.03


def test_ground_only_world_returns_ground_points_below_the_horizon_only(client):
    add_ground(client)
    config = LidarConfig()
    scan = Lidar(client, config, np.random.default_rng(0)).scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.08), 0.0)
    points = scan.points
    assert len(points) == 8 * config.azimuth_count       # the 8 downward rings, every azimuth; 8 upward: nothing
    relative = points[:, :3] - [0, 0, config.mount_z_m]
    elevation = np.degrees(np.arctan2(relative[:, 2], np.linalg.norm(relative[:, :2], axis=1)))
    assert elevation.max() < 0
    assert np.allclose(points[:, 2], -BODY_Z, atol=0.05)
    assert np.all((points[:, 3] >= 0) & (points[:, 3] <= 255))


def test_no_return_beyond_max_range_or_inside_min_range(client):
    add_ground(client)
    # A wall whose face is 4.99 m ahead: 1 cm range noise pushes many of its true returns past 5 m.
    add_box(client, [4.99 + 0.5, 0.0, 1.0], [0.5, 0.3, 1.0])
    config = LidarConfig(max_range_m=5.0, min_range_m=3.0)
    scan = Lidar(client, config, np.random.default_rng(0)).scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0)
    distance = np.linalg.norm(scan.points[:, :3] - [0, 0, config.mount_z_m], axis=1)
    assert np.sum(np.abs(scan.points[:, 0] - 4.99) < 0.05) > 10      # the wall is seen ...
    assert distance.max() <= 5.0 and distance.min() >= 3.0          # ... but nothing past max range
    ground = scan.points[:, 2] < -BODY_Z + 0.05
    # Sensor 0.7 m up: only the rings at -13, -11 and -9 deg meet the ground between 3 and 5 m (-15: 2.7 m, -7: 5.7 m).
    elevation = np.degrees(np.arcsin((scan.points[ground, 2] - config.mount_z_m) / distance[ground]))
    rings_seen = np.unique(np.round(elevation))
    assert set(rings_seen) == {-13.0, -11.0, -9.0}


def test_same_seed_same_scan_and_other_seed_other_noise(client):
    add_ground(client)
    add_box(client, [3.0, 1.0, 0.5], [0.5, 0.5, 0.5])
    pose = ([0.2, 0.1, BODY_Z], p.getQuaternionFromEuler([0, 0, 0.3]))
    a = Lidar(client, LidarConfig(), np.random.default_rng(42)).scan(*pose, constant(0.5), 0.0)
    b = Lidar(client, LidarConfig(), np.random.default_rng(42)).scan(*pose, constant(0.5), 0.0)
    c = Lidar(client, LidarConfig(), np.random.default_rng(43)).scan(*pose, constant(0.5), 0.0)
    assert np.array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)


def test_scans_larger_than_one_pybullet_batch_are_cast_in_full(client):
    add_ground(client)
    config = quiet_config(azimuth_count=1100)            # 17,600 rays > pybullet's 16,383 per batch
    scan = Lidar(client, config, np.random.default_rng(0)).scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0)
    assert len(scan.points) == 8 * 1100


def test_reflectivity_is_asked_once_per_distinct_body_and_link(client):
    ground = add_ground(client)
    boxes = [add_box(client, [3.0 * math.cos(a), 3.0 * math.sin(a), 0.5], [0.3, 0.3, 0.5]) for a in (0, 2, 4)]
    calls = []

    def reflectivity_of(body, link):
        calls.append((body, link))
        return 0.5

    Lidar(client, LidarConfig(), np.random.default_rng(0)).scan([0, 0, BODY_Z], [0, 0, 0, 1], reflectivity_of, 0.0)
    assert sorted(calls) == sorted([(ground, -1)] + [(b, -1) for b in boxes])


def test_merged_stalk_mesh_is_one_body_seen_where_the_stalks_are(client):
    add_ground(client)
    stalks = [(2.0, 0.0, 0.05, 1.0), (0.0, 3.0, 0.05, 1.2), (-4.0, -1.0, 0.03, 0.6)]
    vertices, indices = merged_mesh(stalks)
    assert vertices.shape == (3 * 18, 3) and indices.shape == (3 * 96,)
    assert indices.min() == 0 and indices.max() == len(vertices) - 1
    add_body(client, create_mesh_shape(client, vertices, indices), [0, 0, 0], group=cg.RAY_ONLY,
             mask=ray_visible_mask(0))
    scan = Lidar(client, quiet_config(), np.random.default_rng(0)).scan([0, 0, BODY_Z], [0, 0, 0, 1],
                                                                        constant(0.5), 0.0)
    off_ground = scan.points[scan.points[:, 2] > -BODY_Z + 0.01]
    nearest = np.min([np.hypot(off_ground[:, 0] - x, off_ground[:, 1] - y) for x, y, _, _ in stalks], axis=0)
    assert len(off_ground) > 30
    assert nearest.max() < 0.06                          # every off-ground return is on a stalk's surface
    near_each = [np.sum(np.hypot(off_ground[:, 0] - x, off_ground[:, 1] - y) < 0.06) for x, y, _, _ in stalks]
    assert min(near_each) > 0


def test_mesh_cylinder_matches_the_primitive_it_replaces(client):
    add_ground(client)
    mesh = add_body(client, mesh_cylinder_shape(client, 0.2, 1.0), [3.0, 0.0, 0.5])
    lidar = Lidar(client, quiet_config(), np.random.default_rng(0))
    scan_mesh = lidar.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0)
    p.removeBody(mesh, physicsClientId=client)
    add_body(client, p.createCollisionShape(p.GEOM_CYLINDER, radius=0.2, height=1.0, physicsClientId=client),
             [3.0, 0.0, 0.5])
    scan_primitive = lidar.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0)
    off_m = scan_mesh.points[scan_mesh.points[:, 2] > -BODY_Z + 0.01]
    off_p = scan_primitive.points[scan_primitive.points[:, 2] > -BODY_Z + 0.01]
    assert abs(len(off_m) - len(off_p)) <= 0.15 * len(off_p)
    assert abs(off_m[:, 0].min() - off_p[:, 0].min()) < 0.02        # same near face, about 2.8 m
    assert abs(off_m[:, 3].mean() - off_p[:, 3].mean()) < 0.05 * off_p[:, 3].mean()


def test_convex_mesh_cylinder_works_on_a_dynamic_body(client):
    add_ground(client)
    shape = mesh_cylinder_shape(client, 0.05, 1.0, convex=True)
    stalk = add_body(client, shape, [0, 0, 0.8], mass=0.5, group=cg.STATIC, mask=STATIC_MASK)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    for _ in range(480):
        p.stepSimulation(physicsClientId=client)
    z = p.getBasePositionAndOrientation(stalk, physicsClientId=client)[0][2]
    assert abs(z - 0.5) < 0.02                            # fell and stands on the ground: a proper convex hull


def test_cylinder_mesh_rejects_bad_sizes():
    with pytest.raises(ValueError, match="radius"):
        cylinder_mesh(0.0, 1.0)
    with pytest.raises(ValueError, match=r"cylinders\[1\]"):
        merged_mesh([(0, 0, 0.1, 1.0), (1, 1, 0.1, -1.0)])


def test_bad_lidar_config_names_the_key():
    with pytest.raises(ConfigError, match=r"configs/x.yaml: sim.lidar.max_range_m"):
        from_dict(LidarConfig, {"max_range_m": 0.1}, "configs/x.yaml", "sim.lidar")
    with pytest.raises(ValueError, match="sim.lidar.rings"):
        Lidar(0, LidarConfig(rings=0), np.random.default_rng(0))


# ---------------------------------------------------------------------------------------------------------------------
# Occupancy-grid cull (Lidar.set_occupancy): rays that can only meet the ground are computed, the rest cast over a
# segment. The culled scan must equal the full scan, noise included (same seed, same rng draws).

from spot_vapor.driver.sim_backend import SimBackend            # noqa: E402
from spot_vapor.sim.lidar_occupancy import OccupancyGrid         # noqa: E402
from spot_vapor.sim.world import load_world, parse_world         # noqa: E402

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"


def full_and_culled(cid, grid, ground, config=None, seed=3):
    """Two LiDARs on one client with the same seed: one casts every ray, one culls with ``grid``."""
    config = config or LidarConfig()
    full = Lidar(cid, config, np.random.default_rng(seed))
    culled = Lidar(cid, config, np.random.default_rng(seed))
    culled.set_occupancy(grid, ground)
    return full, culled


def assert_same_scan(full_scan, culled_scan):
    assert full_scan.points.shape == culled_scan.points.shape
    np.testing.assert_allclose(culled_scan.points[:, :3], full_scan.points[:, :3], rtol=0, atol=1e-4)
    np.testing.assert_allclose(culled_scan.points[:, 3], full_scan.points[:, 3], rtol=0, atol=1e-3)


def compare_poses(backend, poses, config=None):
    """Scans of full and culled LiDARs from each (x, y, z, roll, pitch, yaw); returns the fractions of rays cast."""
    grid = OccupancyGrid.from_plants(backend.plants, backend.config.vegetation)
    full, culled = full_and_culled(backend.client, grid, backend.scene.ground, config)
    fractions = []
    for x, y, z, roll, pitch, yaw in poses:
        quat = p.getQuaternionFromEuler([roll, pitch, yaw])
        expected = full.scan([x, y, z], quat, backend.scene_reflectivity, 1.0)
        got = culled.scan([x, y, z], quat, backend.scene_reflectivity, 1.0)
        assert_same_scan(expected, got)
        fractions.append(culled.last_cast_count / culled.ray_count)
    return fractions


@pytest.fixture
def scenario2():
    backend = SimBackend(load_world(WORLDS / "scenario2.yaml"), seed=0)
    backend.connect()
    yield backend
    backend.close()


def test_bare_ground_scan_is_computed_without_casting_a_ray(client):
    ground = add_ground(client)
    full, culled = full_and_culled(client, OccupancyGrid.from_plants([]), ground)
    for quat in ([0, 0, 0, 1], p.getQuaternionFromEuler([0.1, -0.05, 2.0])):
        assert_same_scan(full.scan([1, 2, BODY_Z], quat, constant(0.3), 0.0),
                         culled.scan([1, 2, BODY_Z], quat, constant(0.3), 0.0))
        assert culled.last_cast_count == 0


def test_culled_scan_equals_full_scan_in_scenario2_from_rotated_and_tilted_poses(scenario2):
    poses = [(0, 0, 0.5, 0, 0, 0), (3, 1, 0.5, 0.001, -0.0005, 0.5), (6.5, -1.5, 0.48, 0, 0, 2.5),
             (10, 0, 0.5, 0, 0, 1.0), (15.5, 2, 0.55, 0.02, 0.01, -2.0), (2, -4, 0.5, 0.15, -0.1, 3.0),
             (20, 5, 1.5, -0.3, 0.2, 0.7), (11, 3, 0.5, 0, 0, 0.3)]
    fractions = compare_poses(scenario2, poses)
    assert fractions[0] < 0.6          # at the start most rays only meet the ground or nothing
    # inside bush foliage most rays meet a prism wall within the minimum range: no return, not cast
    assert fractions[-1] < 0.6


def test_culled_scan_equals_full_scan_among_logs_and_rocks():
    with SimBackend(load_world(WORLDS / "scenario4.yaml"), seed=0) as backend:
        start = backend.world.start
        compare_poses(backend, [(start.x, start.y, 0.5, 0, 0, start.yaw), (8, -0.5, 0.5, 0, 0, 1.3),
                                (12, 2, 0.5, 0.01, 0, -0.4)])


def solids_world(name, extra=()):
    """A 20 m world of tall and low walls, a rock, a tree and a bush round the start (plus ``extra`` objects)."""
    return parse_world({
        "format": "spot-vapor-world/1", "name": name,
        "bounds": {"xmin": -10, "ymin": -10, "xmax": 10, "ymax": 10},
        "start": {"x": 0, "y": 0}, "goal": {"x": 8, "y": 0},
        "objects": [{"type": "wall", "x": 3, "y": 2, "length": 4, "thickness": 0.3, "height": 1.5, "yaw": 0.4},
                    {"type": "wall", "x": -4, "y": -1, "length": 6, "thickness": 0.2, "height": 0.3, "yaw": 1.9},
                    {"type": "rock", "x": 2, "y": -2, "radius": 0.5, "height": 0.4},
                    {"type": "tree", "x": -2, "y": 3, "radius": 0.3, "height": 8},
                    {"type": "bush", "x": 5, "y": -3, "radius": 1.0, "height": 1.2}, *extra]})


def test_culled_scan_equals_full_scan_next_to_tall_walls_rocks_and_trees():
    world = solids_world("cull-solids")
    with SimBackend(world, seed=0) as backend:
        compare_poses(backend, [(0, 0, 0.5, 0, 0, 0), (1, 0.5, 0.5, 0, 0, 1.0), (4, -1, 0.5, 0.05, 0.05, 2.0)])


def test_culled_scan_equals_full_scan_in_grass_the_robot_is_bending():
    with SimBackend(load_world(WORLDS / "test-grass.yaml"), seed=1) as backend:
        backend.stand()
        backend.send_velocity(0.8, 0.0, 0.2, 2.0)
        backend.sleep(1.5)
        assert backend.vegetation.active_stalk_count() > 0
        x, y, yaw = backend.pose_world()
        pos, quat = p.getBasePositionAndOrientation(backend.robot, physicsClientId=backend.client)
        roll, pitch, _ = p.getEulerFromQuaternion(quat)
        compare_poses(backend, [(pos[0], pos[1], pos[2], roll, pitch, yaw), (x + 1, y, 0.5, 0, 0, yaw + 1)])


def test_a_grid_that_misses_an_object_loses_its_returns(client):
    """The cull trusts the grid: this is why it is built from the same plant list as the scene."""
    ground = add_ground(client)
    add_box(client, [3, 0, 0.5], [0.2, 0.2, 0.5])
    full, culled = full_and_culled(client, OccupancyGrid.from_plants([]), ground, quiet_config())
    assert len(culled.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0).points) \
        < len(full.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.5), 0.0).points)


def test_occupancy_needs_the_ground_body_and_none_casts_every_ray_again(client):
    ground = add_ground(client)
    lidar = Lidar(client, LidarConfig(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="ground"):
        lidar.set_occupancy(OccupancyGrid.from_plants([]))
    lidar.set_occupancy(OccupancyGrid.from_plants([]), ground)
    lidar.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.3), 0.0)
    assert lidar.last_cast_count == 0
    lidar.set_occupancy(None)
    lidar.scan([0, 0, BODY_Z], [0, 0, 0, 1], constant(0.3), 0.0)
    assert lidar.last_cast_count == lidar.ray_count


def test_occupancy_grid_marks_cells_within_margin_of_each_footprint_only():
    grid = OccupancyGrid.from_columns([1.0], [2.0], [0.2], [1.5], cell_m=0.1, margin_m=0.1)
    xmin, ymin, xmax, ymax = grid.bounds
    cx = xmin + (np.arange(grid.shape[0]) + 0.5) * grid.cell_m
    cy = ymin + (np.arange(grid.shape[1]) + 0.5) * grid.cell_m
    dist = np.hypot(*np.meshgrid(cx - 1.0, cy - 2.0, indexing="ij"))
    occupied = np.isfinite(grid.top)
    assert occupied[dist <= 0.3].all()                      # every cell whose centre is inside the grown disc
    assert not occupied[dist > 0.3 + 0.0708].any()           # nothing beyond it (half a cell diagonal)
    assert np.allclose(grid.top[occupied], 1.51)
    with pytest.raises(ValueError):
        OccupancyGrid.from_columns([0.0], [0.0], [-1.0], [1.0])


def test_sim_backend_culls_and_its_scans_equal_full_casts():
    with SimBackend(load_world(WORLDS / "scenario2.yaml"), seed=4) as backend:
        assert backend.lidar.occupancy is not None
        full = Lidar(backend.client, backend.config.lidar, np.random.default_rng())
        full.rng.bit_generator.state = backend.lidar.rng.bit_generator.state
        pos, quat = p.getBasePositionAndOrientation(backend.robot, physicsClientId=backend.client)
        assert_same_scan(full.scan(pos, quat, backend.scene_reflectivity, 0.0),
                         backend.lidar.scan(pos, quat, backend.scene_reflectivity, 0.0))
        assert backend.lidar.last_cast_count < backend.lidar.ray_count


# ---------------------------------------------------------------------------------------------------------------------
# Rays answered in numpy against the scene's prisms (Lidar.set_prisms, sim/ray_prisms.py) instead of rayTestBatch:
# every ray must get what Bullet reports (body, distance, face normal up to sign), and the scan must be the same.

from spot_vapor.sim.ray_prisms import Prism, PrismSet, prism_of_mesh      # noqa: E402
from spot_vapor.sim.scene import prism_mesh, static_mesh_body             # noqa: E402


def per_ray_bullet_and_prisms(backend, pose):
    """(bullet, prisms) per-ray results for one pose (x, y, z, roll, pitch, yaw): body ids (R,), distances (R,;
    inf: miss), |cos incidence| (R,)."""
    x, y, z, roll, pitch, yaw = pose
    lidar = Lidar(backend.client, backend.config.lidar, np.random.default_rng(0))
    lidar.set_prisms(PrismSet(backend.scene.prisms), backend.scene.ground)
    rotation = quat_to_matrix(p.getQuaternionFromEuler([roll, pitch, yaw]))
    origin = np.array([x, y, z]) + rotation @ lidar.sensor_offset_body
    dirs = lidar.directions_body @ rotation.T
    max_range = lidar.config.max_range_m
    out = []
    for answer in (lidar._cast(np.ascontiguousarray(np.broadcast_to(origin, dirs.shape)), origin + dirs * max_range),
                   lidar._cast_prisms(origin, dirs)):
        body, _, fraction, normal = answer
        out.append((body, np.where(body >= 0, fraction * max_range, np.inf),
                    np.abs(np.einsum("ij,ij->i", normal, dirs))))
    assert lidar.last_cast_count == 0
    return out


def assert_prisms_agree_with_bullet(backend, poses):
    for pose in poses:
        (b_body, b_dist, b_cos), (a_body, a_dist, a_cos) = per_ray_bullet_and_prisms(backend, pose)
        assert np.array_equal(a_body, b_body), f"pose {pose}: {np.sum(a_body != b_body)} rays hit another body"
        hit = b_body >= 0
        np.testing.assert_allclose(a_dist[hit], b_dist[hit], rtol=0, atol=1e-7)
        np.testing.assert_allclose(a_cos[hit], b_cos[hit], rtol=0, atol=1e-7)


SCENARIO2_POSES = [(0, 0, 0.5, 0, 0, 0), (3, 1, 0.5, 0.001, -0.0005, 0.5), (6.5, -1.5, 0.48, 0, 0, 2.5),
                   (7, 0, 0.5, 0, 0, 0), (10, 0, 0.5, 0, 0, 1.0), (15.5, 2, 0.55, 0.02, 0.01, -2.0),
                   (2, -4, 0.5, 0.15, -0.1, 3.0), (20, 5, 1.5, -0.3, 0.2, 0.7), (11, 3, 0.5, 0, 0, 0.3)]


def test_prism_rays_equal_bullet_rays_in_scenario2(scenario2):
    """Start, the U, inside the thicket (the sensor inside several foliage prisms), near a bush wall, rotated,
    tilted up to 17 deg, raised to 1.5 m: every ray of every pose."""
    assert_prisms_agree_with_bullet(scenario2, SCENARIO2_POSES)


def test_prism_rays_equal_bullet_rays_next_to_walls_rocks_trees_and_inside_a_bush():
    world = solids_world("prism-solids", [{"type": "grass", "x": 0.6, "y": 0.1, "radius": 0.01, "height": 0.6}])
    with SimBackend(world, seed=0) as backend:
        assert_prisms_agree_with_bullet(backend, [
            (0, 0, 0.5, 0, 0, 0), (1, 0.5, 0.5, 0, 0, 1.0), (4, -1, 0.5, 0.05, 0.05, 2.0),
            (5.2, -3.1, 0.5, 0, 0, 0.4),            # inside the bush's foliage prism
            (5.93, -3.0, 0.5, 0, 0, 0.0),           # inside it, 4 cm from its wall
            (6.05, -3.0, 0.5, 0, 0, 0.0),           # just outside it
            (0.6, 0.1, 0.7, 0, 0, 0.0),             # straight above a grass stem
            (-3.0, 3.0, 0.5, 0, 0, 0.0)])           # 0.7 m from the tree


def test_prism_rays_equal_bullet_rays_among_logs_and_in_grass_the_robot_is_bending():
    with SimBackend(load_world(WORLDS / "scenario4.yaml"), seed=0) as backend:
        start = backend.world.start
        assert_prisms_agree_with_bullet(backend, [(start.x, start.y, 0.5, 0, 0, start.yaw),
                                                  (8, -0.5, 0.5, 0, 0, 1.3), (12, 2, 0.5, 0.01, 0, -0.4)])
    with SimBackend(load_world(WORLDS / "test-grass.yaml"), seed=1) as backend:
        backend.stand()
        backend.send_velocity(0.8, 0.0, 0.2, 2.0)
        backend.sleep(1.5)
        assert backend.vegetation.active_stalk_count() > 0      # dynamic stalks exist: rays must not see them
        pos, quat = p.getBasePositionAndOrientation(backend.robot, physicsClientId=backend.client)
        assert_prisms_agree_with_bullet(backend, [(*pos, *p.getEulerFromQuaternion(quat))])


def test_prism_rays_reproduce_bullets_edge_tolerance(client):
    """Bullet counts a triangle hit up to 1e-4 x (its height over an edge) outside that edge: rays grazing a 1.5 m
    prism's top edge 0.1 mm above it hit, 0.3 mm above it miss, in Bullet and in the prisms alike."""
    verts, tris = prism_mesh(0.5, 1.5, 10, center=(3.0, 0.0), bottom=False)
    body = static_mesh_body(client, verts, tris, cg.RAY_ONLY, cg.STATIC)
    prisms = PrismSet([prism_of_mesh(verts, bottom=False, body=body)])
    origin = np.array([0.0, 0.0, 1.0])
    # aim just above the middle of the top edge of the wall between corners 4 and 5 (at 144 and 180 deg), which
    # faces the sensor
    edge_middle = (verts[4, :2] + verts[5, :2]) / 2
    results = {}
    for above_mm in (0.05, 0.1, 0.3, 1.0):
        target = np.array([edge_middle[0], edge_middle[1], 1.5 + above_mm / 1000.0])
        d = (target - origin) / np.linalg.norm(target - origin)
        bullet = p.rayTestBatch([origin.tolist()], [(origin + 10 * d).tolist()], collisionFilterMask=cg.RAY_MASK,
                                physicsClientId=client)[0]
        ours = prisms.cast(origin, d[None, :], 10.0, 1)
        results[above_mm] = (bullet[0] == body, bool(ours.body[0] == body))
        if bullet[0] == body:
            assert ours.distance[0] == pytest.approx(bullet[2] * 10.0, abs=1e-9)
    assert results == {0.05: (True, True), 0.1: (True, True), 0.3: (False, False), 1.0: (False, False)}


def test_sensor_inside_a_rock_casts_the_rays_that_tie_between_its_bottom_and_the_ground():
    world = parse_world({
        "format": "spot-vapor-world/1", "name": "in-rock",
        "bounds": {"xmin": -10, "ymin": -10, "xmax": 10, "ymax": 10},
        "start": {"x": -5, "y": 0}, "goal": {"x": -8, "y": 0},
        "objects": [{"type": "rock", "x": 2, "y": 0, "radius": 3.0, "height": 1.5}]})
    with SimBackend(world, seed=0) as backend:
        full = Lidar(backend.client, backend.config.lidar, np.random.default_rng(5))
        ours = Lidar(backend.client, backend.config.lidar, np.random.default_rng(5))
        ours.set_prisms(PrismSet(backend.scene.prisms), backend.scene.ground)
        pose = ([2.0, 0.1, 0.4], [0, 0, 0, 1])       # the sensor (0.6 m) inside the rock, > 2.3 m from its walls
        assert_same_scan(full.scan(*pose, backend.scene_reflectivity, 0.0),
                         ours.scan(*pose, backend.scene_reflectivity, 0.0))
        assert 0 < ours.last_cast_count < ours.ray_count     # only the downward rays through the bottom cap


def test_prism_set_rejects_bad_rings_and_set_prisms_needs_the_ground(client):
    with pytest.raises(ValueError, match="convex"):
        PrismSet([Prism(np.array([[0, 0], [0, 1], [1, 1], [1, 0]], float), 0.0, 1.0, False, 1)])   # clockwise
    with pytest.raises(ValueError, match="top"):
        PrismSet([Prism(np.array([[0, 0], [1, 0], [1, 1]], float), 1.0, 1.0, False, 1)])
    lidar = Lidar(client, LidarConfig(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="ground"):
        lidar.set_prisms(PrismSet([]))


def test_sim_backend_answers_rays_from_prisms_and_its_scans_equal_full_casts():
    with SimBackend(load_world(WORLDS / "scenario2.yaml"), seed=4) as backend:
        assert backend.lidar.prisms is not None and backend.lidar.prisms.count == len(backend.scene.prisms) > 600
        full = Lidar(backend.client, backend.config.lidar, np.random.default_rng())
        full.rng.bit_generator.state = backend.lidar.rng.bit_generator.state
        for x in (0.0, 10.0):
            pos, quat = [x, 0.0, 0.5], p.getQuaternionFromEuler([0.01, -0.02, 0.3])
            assert_same_scan(full.scan(pos, quat, backend.scene_reflectivity, 0.0),
                             backend.lidar.scan(pos, quat, backend.scene_reflectivity, 0.0))
            assert backend.lidar.last_cast_count == 0
