"""Shared runs for the simulator tests (no tests here): hold one command on a bundled test world, record it."""

from __future__ import annotations

import functools
import math

import numpy as np

from spot_vapor.driver.sim_backend import SimBackend
from spot_vapor.config.sim import SimConfig
from spot_vapor.sim.world import load_world


def fast_config() -> SimConfig:
    """Default physics; a coarse LiDAR (the behaviour tests do not look at scans)."""
    config = SimConfig()
    config.lidar.azimuth_count = 90
    return config


@functools.lru_cache(maxsize=None)
def hold(world_name: str, command: tuple[float, float, float], duration_s: float, seed: int = 0) -> dict:
    """Stand, then re-send ``command`` every 0.1 s (0.5 s duration) for ``duration_s``; 10 Hz samples."""
    world = load_world(world_name)
    with SimBackend(world, fast_config(), seed=seed) as backend:
        backend.stand()
        states = [backend.read_state()]
        for _ in range(int(round(duration_s / 0.1))):
            backend.send_velocity(*command, 0.5)
            backend.sleep(0.1)
            states.append(backend.read_state())
    t = np.array([s.time_s for s in states])
    xy = np.array([(s.x, s.y) for s in states])
    yaw = np.unwrap(np.array([s.yaw for s in states]))
    loads = np.array([s.joint_load for s in states])
    return {
        "t": t, "xy": xy, "yaw": yaw, "loads": loads,
        "current": np.array([s.battery_current_a for s in states]),
        "collisions": dict(states[-1].extras["collisions_total"]),
        "solid_contact": [s.solid_contact for s in states],
        "states": states,
    }


def speed_between(run: dict, t0: float, t1: float) -> float:
    """Mean forward progress speed (m/s) between seconds t0 and t1 after the first sample."""
    t = run["t"] - run["t"][0]
    i0, i1 = int(np.searchsorted(t, t0)), int(np.searchsorted(t, t1))
    d = run["xy"][i1] - run["xy"][i0]
    return float(math.hypot(*d) / (t[i1] - t[i0]))


def smoothed_leg_load_std(run: dict, skip_s: float = 1.0) -> float:
    """Variability of the per-leg load (norm of a leg's 3 joint torques) after a causal 0.5 s moving mean — the
    way perception's stability features see it (the mean removes the trot's own stance/swing swing)."""
    t = run["t"] - run["t"][0]
    legs = np.linalg.norm(run["loads"].reshape(len(t), 4, 3), axis=2)[t >= skip_s]
    smooth = np.array([legs[max(0, k - 4):k + 1].mean(axis=0) for k in range(len(legs))])
    return float(smooth.std(axis=0).mean())


def mean_current(run: dict, skip_s: float = 1.5) -> float:
    t = run["t"] - run["t"][0]
    return float(run["current"][t >= skip_s].mean())
