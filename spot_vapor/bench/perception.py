"""`spot-vapor bench perception`: cost-map, goal-map and stability timings (medians, one core).

Scan: a synthetic 16 x 1800 = 28,800-point VLP-16-like sweep (rings from -15 to +15 degrees, ranges from a seeded
generator over ground, walls of vegetation and sky-misses) — a full scan, budgeted at 1 ms for the three scan
maps. Keys:
    costmap_ms         compute_cost_maps (intensity + height + mean intensity, one binning pass), median
    costmap_p90_ms     its 90th percentile
    goal_map_ms        one eq.-6 goal map
    goal_maps_batch256_ms  256 goal maps at once (the offline-RL sampler's batch)
    stability_push_ms  StabilityTracker.push + features, per tick
    observe_ms         Perception.observe end to end (maps + terrain memory + goal + stability), a new scan each call
    memory_update_ms   TerrainMemory.update alone (perception/memory.py), a new scan each call
"""

from __future__ import annotations

import time

import numba
import numpy as np

from spot_vapor.core.types import NUM_JOINTS, RobotState, Scan
from spot_vapor.config.perception import PerceptionConfig
from spot_vapor.perception.costmaps import compute_cost_maps, goal_map, goal_maps
from spot_vapor.perception.memory import TerrainMemory
from spot_vapor.perception.observation import Perception
from spot_vapor.perception.stability import StabilityTracker, load_stability_model

RINGS, AZIMUTHS = 16, 1800


# Tree trunks in the synthetic sweep: (range m, azimuth deg, radius m). Solid returns (intensity 230, above the
# 0.75 i_m solid threshold), so the planner's V_a cut and the terrain memory have solids to work on, as in a forest.
TRUNKS = ((2.5, 25.0, 0.15), (4.0, -40.0, 0.2), (6.0, 150.0, 0.15))


def synthetic_scan(seed: int = 0) -> np.ndarray:
    """(28800, 4) float32 body-frame sweep: ground returns, vegetation at 1-8 m (intensity 40-180: grass to vines,
    below the solid threshold), three tree trunks (TRUNKS) and ~15 % misses (NaN rows dropped by a real driver,
    kept here as far points so the filter has work)."""
    rng = np.random.default_rng(seed)
    elevation = np.deg2rad(np.linspace(-15.0, 15.0, RINGS))[:, None]
    azimuth = np.linspace(-np.pi, np.pi, AZIMUTHS, endpoint=False)[None, :]
    lidar_z = 0.2
    ground_range = np.where(elevation < 0, (0.50 + lidar_z) / np.tan(-np.minimum(elevation, -1e-3)), np.inf)
    obstacle_range = rng.uniform(1.0, 8.0, (RINGS, AZIMUTHS))
    intensity = rng.uniform(40.0, 180.0, (RINGS, AZIMUTHS))
    for trunk_range, trunk_azimuth, radius in TRUNKS:
        off = np.abs((azimuth - np.deg2rad(trunk_azimuth) + np.pi) % (2 * np.pi) - np.pi)
        hit = np.broadcast_to(off <= np.arctan2(radius, trunk_range), obstacle_range.shape)
        obstacle_range = np.where(hit, trunk_range, obstacle_range)
        intensity = np.where(hit, 230.0, intensity)
    rng_m = np.minimum(ground_range, obstacle_range)
    rng_m = np.where(rng.random((RINGS, AZIMUTHS)) < 0.15, 60.0, rng_m)
    horizontal = rng_m * np.cos(elevation)
    x = horizontal * np.cos(azimuth)
    y = horizontal * np.sin(azimuth)
    z = lidar_z + rng_m * np.sin(elevation)
    intensity = np.where(rng_m == ground_range, 20.0, intensity)
    return np.stack([x, y, z, intensity], axis=-1).reshape(-1, 4).astype(np.float32)


def _median_ms(fn, repeats: int) -> tuple[float, float]:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    times = np.array(times) * 1e3
    return float(np.median(times)), float(np.percentile(times, 90))


def _state(k: int, rng) -> RobotState:
    position = rng.normal(0.0, 0.05, NUM_JOINTS)
    return RobotState(time_s=0.1 * k, x=0.0, y=0.0, yaw=0.0, vx=0.5, vy=0.0, wz=0.0, joint_position=position,
                      joint_velocity=np.zeros(NUM_JOINTS), joint_load=rng.normal(20.0, 3.0, NUM_JOINTS),
                      foot_contact=np.ones(4, bool), battery_current_a=float(rng.normal(9.0, 1.0)),
                      battery_voltage_v=58.0)


def run(quick: bool = False) -> dict:
    repeats = 50 if quick else 500
    # Eq. 4's sum maps, what this bench has always timed (so its numbers stay comparable); the shipped
    # configuration makes mean maps, from the same binning pass (the mean intensity is computed either way).
    config = PerceptionConfig(intensity_map="sum")
    points = synthetic_scan(0)
    result: dict = {"scan_points": int(points.shape[0]), "repeats": repeats, "numpy": np.__version__,
                    "numba": numba.__version__}

    result["costmap_ms"], result["costmap_p90_ms"] = _median_ms(lambda: compute_cost_maps(points, config), repeats)
    result["goal_map_ms"], _ = _median_ms(lambda: goal_map(np.array([8.0, 3.0]), 20.0), repeats)
    goals = np.random.default_rng(1).uniform(-20, 20, (256, 2))
    d_tot = np.full(256, 15.0)
    result["goal_maps_batch256_ms"], _ = _median_ms(lambda: goal_maps(goals, d_tot), max(10, repeats // 10))

    rng = np.random.default_rng(2)
    model = load_stability_model()
    tracker = StabilityTracker(model, config.stability_window)
    states = [_state(k, rng) for k in range(64)]
    counter = iter(range(10 ** 9))

    def push():
        tracker.push(states[next(counter) % 64])
        tracker.features()

    result["stability_push_ms"], _ = _median_ms(push, repeats)

    perception = Perception(config, model)
    perception.reset((20.0, 0.0), (0.0, 0.0))

    def next_tick() -> tuple[RobotState, Scan]:
        # A new scan time each call: the terrain memory skips a scan it has already seen.
        k = next(counter)
        return states[k % 64], Scan(points=points, time_s=0.1 * k, source="bench")

    result["observe_ms"], result["observe_p90_ms"] = _median_ms(lambda: perception.observe(*next_tick()), repeats)
    memory = TerrainMemory(config.memory, config.robot_box, config.ground_z_m, config.cell_size_m)
    memory.reset((0.0, 0.0), (20.0, 0.0))
    result["memory_update_ms"], _ = _median_ms(lambda: memory.update(*next_tick()), repeats)

    result["costmap_budget_ms"] = 1.0
    result["costmap_within_budget"] = result["costmap_ms"] <= 1.0
    return result
