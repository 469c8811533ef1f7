"""Calibrating the context switch threshold Gamma (eq. 11) on the simulator.

For each bundled test world (robot starting on bare ground, in grass, in bushes, in vines) the simulated Spot is
driven through a fixed command pattern (walk, then walk while turning — the motion that entangles vines) with the
real SimBackend, Perception (shipped stability PCA) and ContextSwitch. Per world it reports the distribution of
|S_p| = sqrt(s1^2 + s2^2) once the stability window is full, the fraction of A_2 cells in the intensity band, and
how often condition C holds at a given Gamma. ``suggest_gamma`` applies docs/control.md's rule: GAMMA_MARGIN x
the highest 95th percentile of |S_p| on bare ground (where nothing may trigger it whatever the intensities), raised
above the highest bare-ground |S_p| seen at all (the first second of turning from standing), rounded up to
GAMMA_STEP. Grass is kept off by the intensity part (its returns are too dim), which the table verifies.

    python -m spot_vapor.control.calibration [--seeds 0 1 2]    # prints JSON; figures go into docs/control.md
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

PATTERNS = {
    "walk-then-turn": ((0.4, 0.0, 0.0, 1.5), (0.3, 0.0, 0.6, 3.0)),
    "walk-then-long-turn": ((0.4, 0.0, 0.0, 2.0), (0.3, 0.0, 0.6, 4.0)),
    "turn-in-place": ((0.0, 0.0, 0.6, 4.0),),
}
OFF_WORLDS = ("test-bare", "test-grass")
ON_WORLDS = ("test-vine", "test-bush")
WORLDS = OFF_WORLDS + ON_WORLDS
GAMMA_MARGIN = 1.5   # Gamma = margin x the highest bare-ground 95th percentile of |S_p| ...
GAMMA_STEP = 0.05    # ... at least the highest bare-ground |S_p|, rounded up to this step
# Where the robot stays on bare ground: test-bare, and test-bush, whose start is 1 m short of the bushes (they fill
# A_2, so the intensity part holds there and only |S_p| keeps C off).
BARE_GROUND_WORLDS = ("test-bare", "test-bush")


def measure_context(world_name: str, config, seed: int = 0, pattern=PATTERNS["walk-then-turn"]) -> dict:
    """Drive ``pattern`` ((vx, vy, wz, seconds), ...) in a world. Per tick once the S_p window is full:
    ``norms`` |S_p| and ``intensity_part`` (eq. 11's intensity condition over A_2), plus summary figures."""
    from spot_vapor.control.context import ContextSwitch
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.perception.observation import Perception
    from spot_vapor.sim.world import load_world

    world = load_world(world_name)
    perception = Perception(config.perception)
    switch = ContextSwitch(config.control.context, config.perception.cell_size_m)
    dt = 1.0 / config.control.rate_hz
    norms, fractions, intensity_part = [], [], []
    with SimBackend(world, config.sim, seed=seed) as backend:
        backend.stand()
        s = backend.read_state()
        perception.reset((world.goal.x, world.goal.y), (s.x, s.y))
        ticks = 0
        for vx, vy, wz, seconds in pattern:
            for _ in range(max(1, int(round(seconds / dt)))):
                backend.send_velocity(vx, vy, wz, config.control.command_duration_s)
                backend.sleep(dt)
                obs = perception.observe(backend.read_state(), backend.read_scan())
                d = switch.condition(obs)
                held, _, _ = switch.intensity_part(obs.mean_intensity)
                ticks += 1
                if ticks >= config.perception.stability_window:   # S_p over a full window only
                    norms.append(d.stability_norm)
                    fractions.append(d.intensity_fraction)
                    intensity_part.append(held)
    n = np.asarray(norms)
    f = np.asarray(fractions, dtype=float)
    return {"world": world_name, "seed": seed, "ticks": len(n), "norms": n, "intensity_part": np.asarray(intensity_part),
            "norm_median": float(np.median(n)), "norm_p95": float(np.percentile(n, 95)), "norm_max": float(n.max()),
            "intensity_fraction_median": float(np.nanmedian(f)) if np.isfinite(f).any() else None,
            "intensity_part_rate": float(np.mean(intensity_part))}


def condition_rate(result: dict, gamma: float) -> float:
    """Fraction of ticks where condition C (eq. 11) holds at threshold ``gamma``."""
    return float(np.mean((result["norms"] > gamma) & result["intensity_part"]))


def suggest_gamma(results: list[dict]) -> float:
    """Gamma from measure_context results: above every bare-ground |S_p| seen, and GAMMA_MARGIN above its p95."""
    bare = [r for r in results if r["world"] in BARE_GROUND_WORLDS]
    if not bare:
        raise ValueError(f"no bare-ground measurement ({', '.join(BARE_GROUND_WORLDS)}) to calibrate Gamma on")
    gamma = max(GAMMA_MARGIN * max(r["norm_p95"] for r in bare), max(r["norm_max"] for r in bare))
    # Strictly above: the next step up, so the highest bare-ground reading itself does not trigger C.
    return round((math.floor(gamma / GAMMA_STEP + 1e-9) + 1) * GAMMA_STEP, 10)


def calibrate(config, seeds=(0,), patterns=tuple(PATTERNS)) -> dict:
    results = [dict(measure_context(w, config, seed, PATTERNS[p]), pattern=p)
               for seed in seeds for p in patterns for w in WORLDS]
    gamma = suggest_gamma(results)
    configured = config.control.context.gamma
    table = [{k: v for k, v in r.items() if k not in ("norms", "intensity_part")}
             | {"C_rate_suggested": condition_rate(r, gamma), "C_rate_configured": condition_rate(r, configured)}
             for r in results]
    return {"patterns": {p: [list(step) for step in PATTERNS[p]] for p in patterns}, "seeds": list(seeds),
            "gamma_suggested": gamma, "gamma_configured": configured, "results": table}
def main(argv=None) -> int:
    from spot_vapor.config import load_config

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--patterns", nargs="+", default=list(PATTERNS), choices=list(PATTERNS))
    parser.add_argument("--config", default=None)
    args = parser.parse_args(argv)
    print(json.dumps(calibrate(load_config(args.config), tuple(args.seeds), tuple(args.patterns)), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
