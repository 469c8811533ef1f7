"""`spot-vapor bench sim`: speed of the simulator in a closed loop on scenario2 (dense bushes, vegetation active).

The loop is the control loop's shape without its planner: at 10 Hz read the state and the latest scan, steer
towards the goal (a proportional heading law), send the command with a 0.5 s duration, sleep 0.1 s. The robot
drives into the bush thicket, so dynamic stalks are created, pushed and removed all along. Physics at
sim.physics_hz (240), LiDAR at sim.lidar.rate_hz (10) with rings x azimuth_count (16 x 900) rays, one core.
Keys:
    real_time_factor        simulated seconds per wall second of the whole loop (median over repeats)
    lidar_scan_ms           one LiDAR sweep (ray casting + intensity), median over the run's scans
    physics_steps_per_s     physics steps per wall second, counting the step and the 120 Hz controller but not
                            the LiDAR
    physics_step_ms         stepSimulation alone, mean
    controller_ms_per_step  drive, gait, vegetation activation, readings, power: mean per physics step
    active_stalks_mean      dynamic vegetation stalks alive, averaged over the ticks
    env_steps_per_s         SpotVapor-v0 steps (0.5 s each: the simulator, perception with the terrain memory, the
                            route, the end checks and the reward, spot_vapor/gym/env.py) per wall second, the same
                            steering law choosing each step's action, median over repeats
    env_real_time_factor    the same as simulated seconds per wall second (target 5x)
    cpu_real_time_factor, env_cpu_real_time_factor
                            the closed loop's and the env's simulated seconds per second of this process's CPU time:
                            the speed on a core of its own, which the wall-clock figures only show on a quiet
                            machine (on a shared one the other jobs' share of the core counts against them)
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

WORLD = "scenario2"


def steer_to_goal(state, goal) -> tuple[float, float, float]:
    """A proportional heading law: (vx, vy, wz) towards ``goal`` (world frame) from ``state``'s pose."""
    bearing = math.atan2(goal.y - state.y, goal.x - state.x)
    error = math.remainder(bearing - state.yaw, 2 * math.pi)
    return 0.8 * max(0.0, math.cos(error)), 0.0, float(np.clip(1.5 * error, -0.8, 0.8))


def _env_steps(sim_seconds: float, seed: int = 0) -> dict:
    """SpotVapor-v0 on WORLD as written (the closed loop's world), stepped with steer_to_goal for ``sim_seconds`` of
    simulated time (resets excluded)."""
    from spot_vapor.gym.env import SpotVaporEnv

    env = SpotVaporEnv(world=WORLD)
    try:
        env.reset(seed=seed, options={"vary": False})
        steps, wall, cpu, sim, finished = 0, 0.0, 0.0, 0.0, 0.0
        while sim < sim_seconds - 1e-9:
            wall0, cpu0 = time.perf_counter(), time.process_time()
            _, _, terminated, truncated, info = env.step(steer_to_goal(env.state, env.world.goal))
            wall += time.perf_counter() - wall0
            cpu += time.process_time() - cpu0
            steps += 1
            sim = finished + info["time_s"]
            if terminated or truncated:
                finished = sim
                env.reset(options={"vary": False})
    finally:
        env.close()
    return {"env_steps_per_s": steps / wall, "env_real_time_factor": sim / wall,
            "env_cpu_real_time_factor": sim / max(cpu, 1e-9)}


def _closed_loop(sim_seconds: float, seed: int = 0) -> dict:
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.config.sim import SimConfig
    from spot_vapor.sim.world import load_world

    world = load_world(WORLD)
    config = SimConfig()
    backend = SimBackend(world, config, seed=seed)
    backend.connect()
    try:
        backend.stand()
        for key in backend.timing:
            backend.timing[key] = 0 if isinstance(backend.timing[key], int) else 0.0
        sim0 = backend.now()
        active = []
        wall0, cpu0 = time.perf_counter(), time.process_time()
        while backend.now() - sim0 < sim_seconds - 1e-9:
            state = backend.read_state()
            backend.read_scan()
            backend.send_velocity(*steer_to_goal(state, world.goal), 0.5)
            backend.sleep(0.1)
            active.append(backend.vegetation.active_stalk_count())
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        timing = dict(backend.timing)
        sim = backend.now() - sim0
        final = backend.read_state()
    finally:
        backend.close()
    steps = max(timing["steps"], 1)
    non_lidar = max(wall - timing["lidar_s"], 1e-9)
    return {
        "real_time_factor": sim / wall,
        "cpu_real_time_factor": sim / max(cpu, 1e-9),
        "lidar_scan_ms": 1000.0 * timing["lidar_s"] / max(timing["lidar_scans"], 1),
        "physics_steps_per_s": steps / non_lidar,
        "physics_step_ms": 1000.0 * timing["physics_s"] / steps,
        "controller_ms_per_step": 1000.0 * timing["controller_s"] / steps,
        "active_stalks_mean": float(np.mean(active)) if active else 0.0,
        "sim_seconds": sim,
        "final_x": final.x,
        "physics_hz": config.physics_hz,
        "lidar_rays": config.lidar.rings * config.lidar.azimuth_count,
        "lidar_rate_hz": config.lidar.rate_hz,
    }


def run(quick: bool = False) -> dict:
    try:  # one core, as the figure is specified
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass
    repeats = 1 if quick else 3
    seconds = 5.0 if quick else 20.0
    runs = [{**_closed_loop(seconds, seed=k), **_env_steps(seconds, seed=k)} for k in range(repeats)]
    result = {key: float(np.median([r[key] for r in runs])) for key in runs[0]}
    result.update({"world": WORLD, "repeats": repeats, "sim_seconds_per_repeat": seconds,
                   "real_time_factor_all": [r["real_time_factor"] for r in runs]})
    return result
