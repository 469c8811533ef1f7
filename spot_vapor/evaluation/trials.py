"""Trial specifications: which method faces which world in which variation.

A trial varies the start pose slightly and the procedural vegetation seed, deterministically from the evaluation
seed, the world and the trial index — never from the method — so every method faces identical trials (the paper's
comparison is paired).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass

import numpy as np

from spot_vapor.sim.world import START_CLEARANCE_M, World, WorldError

# Methods of Table I: the paper's, in its column order, and ``goal``, the same planner without the critic (its
# window, eq. 11 switch, V_a, memory, route and recovery, scoring progress to the goal alone): VAPOR minus goal is
# what the critic contributes. Each is a scorer name in control/scorers (make_scorer).
PAPER_METHODS = ("vapor", "vapor-no-proprio", "vapor-no-attention", "goal", "cql-sac", "iql", "bc", "dwa")
METHOD_TITLES = {"goal": "goal (planner without critic)"}

START_JITTER_M = 0.3     # uniform +- in x and y
START_JITTER_YAW = 0.15  # rad, uniform +-


@dataclass(frozen=True)
class TrialSpec:
    method: str
    world_path: str
    world_name: str
    trial: int
    seed: int          # evaluation seed the variation came from
    model_path: str | None = None
    setting: str = "system"   # control/loop.py: system (route sub-goals for every method) or local (the goal)

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.method, self.world_name, self.trial)


def variation_seed(eval_seed: int, world_name: str, trial: int) -> int:
    """A 63-bit seed from (evaluation seed, world, trial) — stable across Python runs (no hash randomisation)."""
    digest = hashlib.sha256(f"{eval_seed}/{world_name}/{trial}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def vary_world(world: World, eval_seed: int, trial: int) -> World:
    """The world of one trial: start pose jittered, vegetation re-seeded. Trial 0 keeps the world as written.

    Jitter that would put the start inside a solid object is redrawn (bounded tries), so every trial is valid.
    """
    if trial == 0:
        return world
    return jitter_world(world, np.random.default_rng(variation_seed(eval_seed, world.name, trial)),
                        f"trial {trial}")


def jitter_world(world: World, rng: np.random.Generator, what: str = "this variation") -> World:
    """``world`` with its vegetation re-seeded and its start pose jittered (START_JITTER_M, START_JITTER_YAW), all
    drawn from ``rng``: an evaluation trial's variation (vary_world) and a Gymnasium episode's (gym/env.py)."""
    veg_seed = int(rng.integers(0, 2**31 - 1))
    for _ in range(20):
        dx, dy = rng.uniform(-START_JITTER_M, START_JITTER_M, size=2)
        dyaw = rng.uniform(-START_JITTER_YAW, START_JITTER_YAW)
        start = dataclasses.replace(world.start, x=world.start.x + float(dx), y=world.start.y + float(dy),
                                    yaw=float(math.remainder(world.start.yaw + dyaw, 2 * math.pi)))
        if _start_is_clear(world, start):
            # Solid patch members are placed clear of the start by expand_world, so re-seeding keeps them off it.
            return dataclasses.replace(world, start=start, seed=veg_seed)
    raise WorldError(world.source, "start", f"no start within the jitter of {what} is clear of solids")


def _start_is_clear(world: World, start) -> bool:
    if not world.bounds.contains(start.x, start.y):
        return False
    return all(obj.distance_to(start.x, start.y) >= START_CLEARANCE_M for obj in world.objects if obj.solid)


def make_specs(methods, world_paths, trials: int, seed: int, model_paths: dict | None = None,
               setting: str = "system") -> list[TrialSpec]:
    """All trials, interleaved trial-major so partial results cover every method and world evenly."""
    from spot_vapor.sim.world import load_world

    worlds = [(str(p), load_world(p).name) for p in world_paths]
    specs = []
    for trial in range(trials):
        for path, name in worlds:
            for method in methods:
                specs.append(TrialSpec(method, path, name, trial, seed, (model_paths or {}).get(method), setting))
    return specs
