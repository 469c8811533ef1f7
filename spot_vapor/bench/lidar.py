"""`spot-vapor bench lidar`: what a scan costs against each way of modelling stalks, and what the ground cull saves.

``scan_*_ms`` / ``scan_*_cpu_ms``: the median time of one default 16 x 900 scan against ~300 stalks and the ground,
per way of modelling them (triangle meshes, one merged mesh, convex hulls, GEOM_CYLINDER primitives, a 1500-branch
thicket), scanned round-robin in one run so load affects them alike; ``cull``: culled and full scans alternated in
scenario2 and the closed loop's CPU time per simulated second with and without the cull (docs/lidar.md).
"""

from __future__ import annotations

import math
import time
from typing import Sequence

import numpy as np
import pybullet as p

from spot_vapor.config.sim import LidarConfig
from spot_vapor.sim.collision_groups import STATIC
from spot_vapor.sim.lidar import (Lidar, create_mesh_shape, merged_mesh, mesh_cylinder_shape, ray_visible_mask)


def run(quick: bool = False) -> dict:
    return run_bench(quick)


def _bench_scene(kind: str, stalks: Sequence[tuple[float, float, float, float]]) -> int:
    """A DIRECT client with a ground plane and the stalks as ``kind`` bodies; returns the client id."""
    from spot_vapor.sim.collision_groups import ROBOT

    cid = p.connect(p.DIRECT)
    mask = ray_visible_mask(ROBOT)

    def add(shape, pos):
        body = p.createMultiBody(0, shape, basePosition=pos, physicsClientId=cid)
        p.setCollisionFilterGroupMask(body, -1, STATIC, mask, physicsClientId=cid)

    add(p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), [0, 0, 0])
    if kind in ("merged_mesh", "thicket_merged_mesh"):
        add(create_mesh_shape(cid, *merged_mesh(stalks)), [0, 0, 0])
    elif kind != "ground_only":
        for x, y, radius, height in stalks:
            if kind == "cylinder_primitives":
                shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=cid)
            else:
                shape = mesh_cylinder_shape(cid, radius, height, convex=(kind == "convex_mesh_stalks"))
            add(shape, [x, y, height / 2])
    return cid


def run_bench(quick: bool = False, stalk_count: int = 300, seed: int = 0) -> dict:
    """Median wall time of one default 16 x 900 scan against ~300 stalks + ground, per way of modelling the stalks.

    Stalks: radius 0.01..0.05 m, height 0.4..1.2 m, uniform in a disc of radius 10 m around the sensor. All scenes
    are scanned round-robin in the same run so machine load affects them alike. ``scene_cost_ms`` subtracts the
    ground-only scan (pybullet's fixed per-ray overhead) to compare what the geometry itself costs.
    ``thicket_merged_mesh`` is the worst case met in the worlds: the sensor inside a 12 x 10 m thicket of 1500
    branches (12.5 per m^2, radius 3 cm, 1.0..1.6 m tall) merged into one mesh.
    """
    rng = np.random.default_rng(seed)
    radius_m = 10.0 * np.sqrt(rng.uniform(0, 1, stalk_count))
    angle = rng.uniform(0, 2 * math.pi, stalk_count)
    stalks = [(float(r * math.cos(a)), float(r * math.sin(a)), float(rng.uniform(0.01, 0.05)),
               float(rng.uniform(0.4, 1.2))) for r, a in zip(radius_m, angle)]
    thicket = [(float(rng.uniform(-6, 6)), float(rng.uniform(-5, 5)), 0.03, float(rng.uniform(1.0, 1.6)))
               for _ in range(1500)]
    kinds = ("ground_only", "mesh_stalks", "merged_mesh", "convex_mesh_stalks", "cylinder_primitives",
             "thicket_merged_mesh")
    config = LidarConfig()
    clients = {k: _bench_scene(k, thicket if k.startswith("thicket") else stalks) for k in kinds}
    lidars = {k: Lidar(clients[k], config, np.random.default_rng(seed)) for k in kinds}
    repeats = 5 if quick else 30
    times: dict[str, list[float]] = {k: [] for k in kinds}
    cpu_times: dict[str, list[float]] = {k: [] for k in kinds}
    returns = {}
    try:
        for _ in range(repeats):
            for k in kinds:
                start, start_cpu = time.perf_counter(), time.process_time()
                scan = lidars[k].scan([0.0, 0.0, 0.5], [0, 0, 0, 1], lambda body, link: 0.5, 0.0)
                times[k].append(time.perf_counter() - start)
                cpu_times[k].append(time.process_time() - start_cpu)
                returns[k] = len(scan.points)
    finally:
        for cid in clients.values():
            p.disconnect(cid)
    ms = {k: 1000.0 * float(np.median(v)) for k, v in times.items()}
    cpu_ms = {k: 1000.0 * float(np.median(v)) for k, v in cpu_times.items()}
    scene_cost = {k: ms[k] - ms["ground_only"] for k in kinds}
    result = {
        "lidar_rays_per_scan": config.rings * config.azimuth_count,
        "lidar_stalks": stalk_count,
        "lidar_repeats": repeats,
        "lidar_scan_ms": ms,
        "lidar_scan_cpu_ms": cpu_ms,      # process CPU time: less sensitive to other load on the machine
        "lidar_scene_cost_ms": scene_cost,
        "lidar_returns": returns,
        "lidar_primitive_over_mesh_scan": ms["cylinder_primitives"] / ms["mesh_stalks"],
        "lidar_primitive_over_mesh_scene_cost": (scene_cost["cylinder_primitives"]
                                                 / max(scene_cost["mesh_stalks"], 1e-6)),
        "lidar_scans_per_sim_second": config.rate_hz,
        "lidar_ms_per_sim_second_mesh_stalks": ms["mesh_stalks"] * config.rate_hz,
    }
    result.update(run_cull_bench(quick, thicket, seed))
    return result


def run_cull_bench(quick: bool = False, thicket: Sequence[tuple[float, float, float, float]] | None = None,
                   seed: int = 0) -> dict:
    """Culled (``set_occupancy``) vs full scans, alternated in one run, median wall and CPU ms per scan:
    ground only; configs/worlds/scenario2.yaml as SimBackend builds it, from the start, from inside the U
    (x = 7), and inside the thicket (x = 10); the 1500-branch thicket mesh of ``run_bench``. Also the fraction of
    the rays the culled scan casts, and whether the two scans were equal."""
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.sim.lidar_occupancy import OccupancyGrid
    from spot_vapor.sim.world import load_world

    config = LidarConfig()
    repeats = 5 if quick else 30
    if thicket is None:
        rng = np.random.default_rng(seed)
        thicket = [(float(rng.uniform(-6, 6)), float(rng.uniform(-5, 5)), 0.03, float(rng.uniform(1.0, 1.6)))
                   for _ in range(1500)]
    cases = {}   # name -> (client, grid, ground, pose)
    ground_cid = _bench_scene("ground_only", [])
    cases["ground_only"] = (ground_cid, OccupancyGrid.from_plants([]), 0, [0.0, 0.0, 0.5])
    thicket_cid = _bench_scene("thicket_merged_mesh", thicket)
    t = np.array(thicket)
    # merged_mesh corners sit 5.4% beyond the radius (area-equivalent octagon)
    cases["thicket_merged_mesh"] = (thicket_cid, OccupancyGrid.from_columns(t[:, 0], t[:, 1], t[:, 2] * 1.06, t[:, 3]),
                                    0, [0.0, 0.0, 0.5])
    backend = SimBackend(load_world("scenario2"), seed=seed)
    backend.connect()
    grid = OccupancyGrid.from_plants(backend.plants, backend.config.vegetation)
    for name, x in (("scenario2_start", 0.0), ("scenario2_in_u", 7.0), ("scenario2_thicket", 10.0)):
        cases[name] = (backend.client, grid, backend.scene.ground, [x, 0.0, 0.5])
    lidars = {}
    for name, (cid, g, ground, _) in cases.items():
        full = Lidar(cid, config, np.random.default_rng(seed))
        culled = Lidar(cid, config, np.random.default_rng(seed))
        culled.set_occupancy(g, ground)
        lidars[name] = (full, culled)
    wall = {k: ([], []) for k in cases}
    cpu = {k: ([], []) for k in cases}
    fraction, equal = {}, {}
    try:
        for _ in range(repeats):
            for name, (cid, _, _, pose) in cases.items():
                reflect = backend.scene_reflectivity if cid == backend.client else (lambda body, link: 0.5)
                scans = []
                for which, lidar in enumerate(lidars[name]):
                    w0, c0 = time.perf_counter(), time.process_time()
                    scans.append(lidar.scan(pose, [0, 0, 0, 1], reflect, 0.0))
                    wall[name][which].append(time.perf_counter() - w0)
                    cpu[name][which].append(time.process_time() - c0)
                fraction[name] = lidars[name][1].last_cast_count / lidars[name][1].ray_count
                same = scans[0].points.shape == scans[1].points.shape and bool(
                    np.allclose(scans[0].points, scans[1].points, rtol=0, atol=1e-3))
                equal[name] = equal.get(name, True) and same
    finally:
        backend.close()
        p.disconnect(ground_cid)
        p.disconnect(thicket_cid)

    def med(values):
        return 1000.0 * float(np.median(values))

    return {
        "scan_ms_full": {k: med(v[0]) for k, v in wall.items()},
        "scan_ms_culled": {k: med(v[1]) for k, v in wall.items()},
        "scan_cpu_ms_full": {k: med(v[0]) for k, v in cpu.items()},
        "scan_cpu_ms_culled": {k: med(v[1]) for k, v in cpu.items()},
        "rays_cast_fraction": fraction,
        "culled_equals_full": equal,
        "cull_repeats": repeats,
        **_closed_loop_comparison(3.0 if quick else 10.0, seed),
    }


def _closed_loop_comparison(sim_seconds: float, seed: int) -> dict:
    """The `spot-vapor bench sim` loop (steer to scenario2's goal at 10 Hz, into the thicket) with every ray cast
    ("full"), with the cull ("culled") and with the rays answered from the prisms ("prisms", what SimBackend does),
    one after the other, CPU time per simulated second and LiDAR wall ms per scan."""
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.sim.world import load_world

    out: dict[str, dict] = {"closed_loop_cpu_s_per_sim_s": {}, "closed_loop_lidar_ms_per_scan": {},
                            "closed_loop_rays_cast_fraction": {}}
    world = load_world("scenario2")
    for name in ("full", "culled", "prisms"):
        backend = SimBackend(world, seed=seed)
        backend.connect()
        try:
            if name != "prisms":
                backend.lidar.set_prisms(None)
            if name == "full":
                backend.lidar.set_occupancy(None)
            backend.stand()
            lidar_s0, scans0 = backend.timing["lidar_s"], backend.timing["lidar_scans"]
            sim0, cpu0 = backend.now(), time.process_time()
            cast = []
            while backend.now() - sim0 < sim_seconds - 1e-9:
                state = backend.read_state()
                bearing = math.atan2(world.goal.y - state.y, world.goal.x - state.x)
                error = math.remainder(bearing - state.yaw, 2 * math.pi)
                backend.send_velocity(0.8 * max(0.0, math.cos(error)), 0.0, float(np.clip(1.5 * error, -0.8, 0.8)),
                                      0.5)
                backend.sleep(0.1)
                cast.append(backend.lidar.last_cast_count / backend.lidar.ray_count)
            cpu = time.process_time() - cpu0
            scans = max(backend.timing["lidar_scans"] - scans0, 1)
            out["closed_loop_cpu_s_per_sim_s"][name] = cpu / (backend.now() - sim0)
            out["closed_loop_lidar_ms_per_scan"][name] = 1000.0 * (backend.timing["lidar_s"] - lidar_s0) / scans
            out["closed_loop_rays_cast_fraction"][name] = float(np.mean(cast))
        finally:
            backend.close()
    return out
