"""SpotVapor-v0 (spot_vapor/gym/): Gymnasium's checker, registration, the dataset's rewards and terminals for the same
driving, seeded resets, how episodes end, the picture, and the shipped planner driving an episode through the env.
Small test worlds and short episodes."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import spot_vapor  # noqa: F401  (registers SpotVapor-v0: Gymnasium is imported above)
from spot_vapor.config import load_config, to_dict
from spot_vapor.gym.env import load_env_world
from spot_vapor.datasets.build import default_action_scale, episodes_from_log
from spot_vapor.datasets.rawlog import LogTick, RawLogWriter, read_rawlog
from spot_vapor.perception.stability import load_stability_model
from spot_vapor.sim.world import Goal


def python(code: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)


def test_spot_vapor_v0_passes_gymnasiums_env_checker():
    env = gymnasium.make("SpotVapor-v0", world="test-bare")
    with warnings.catch_warnings():
        # The two warnings Gymnasium gives by design here: physical (not normalised) velocity limits as the action
        # space, and S_p, the goal and the velocity without a physical bound.
        warnings.filterwarnings("ignore", message=".*(normalized space|infinity)")
        check_env(env.unwrapped)
    env.close()


def test_importing_spot_vapor_registers_the_env_without_loading_gymnasium_torch_or_pybullet():
    light = python("import sys, spot_vapor; print(sorted({'gymnasium', 'torch', 'pybullet'} & set(sys.modules)))")
    assert light.returncode == 0 and light.stdout.strip() == "[]", light.stderr
    after_gymnasium = python("import gymnasium, spot_vapor; print(gymnasium.spec('SpotVapor-v0').entry_point)")
    assert after_gymnasium.stdout.strip() == "spot_vapor.gym.env:SpotVaporEnv", after_gymnasium.stderr
    # In any order, the module form of the id registers it itself.
    by_module = python("import spot_vapor, gymnasium; env = gymnasium.make('spot_vapor.gym:SpotVapor-v0', "
                       "world='test-bare'); print(env.observation_space['maps'].shape)")
    assert by_module.stdout.strip() == "(3, 40, 40)", by_module.stderr


def _drive(env, actions, seed):
    """Reset with ``seed`` and step ``actions`` until the episode ends; every tick's (state, maps, scan time)
    recorded as the env perceived it, and the steps' (action, reward, terminated, truncated, info)."""
    inner = env.unwrapped
    ticks = []
    perceive = inner._perceive

    def recording(state):
        ended = perceive(state)
        obs = inner.last_observation
        ticks.append((state, obs.maps[0].copy(), obs.maps[1].copy(), obs.scan_time_s))
        return ended

    inner._perceive = recording
    env.reset(seed=seed)
    steps = []
    for action in actions:
        _, reward, terminated, truncated, info = env.step(action)
        steps.append((inner.command.copy(), reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return ticks, steps


def _write_log(path, ticks, steps, k, config):
    """The recorded ticks as a raw log, each tick with the command sent after it (the last one with none)."""
    writer = RawLogWriter(path, source="sim", config={}, perception=to_dict(config.perception), world="env",
                          solid_contact_reported=True)
    for i, (state, intensity, height, scan_time) in enumerate(ticks):
        command = tuple(steps[i // k][0]) if i // k < len(steps) else (0.0, 0.0, 0.0)
        writer.append(LogTick(state=state, command=command, intensity_map=intensity, height_map=height,
                              scan_time_s=scan_time))
    writer.close()
    return read_rawlog(path)


class FirstStartLastGoal:
    """An episode sampler's generator that starts at the first tick and sets the goal at the last one."""

    def __init__(self):
        self.calls = 0

    def choice(self, values):
        self.calls += 1
        return values[0] if self.calls % 2 else values[-1]


def test_steps_are_the_datasets_transitions_of_the_same_driving(tmp_path):
    """Drive a fixed sequence, log its ticks, and put the goal where the drive ended: stepping the same sequence
    towards that goal gives, step for step, the rewards, reward terms, actions and terminal of the transitions
    `spot-vapor dataset` builds from that log (its episode from the first tick to the goal, every k-th transition)."""
    config = load_config(overrides={"learning.dataset.goal_min_m": 1.0, "learning.dataset.episodes_per_run": 1,
                                    "learning.dataset.standing_fraction": 0.0})      # driven transitions only
    k = config.learning.dataset.ticks_per_transition
    actions = [(0.5, 0.0, 0.2)] * 4 + [(0.6, 0.2, 0.0)] * 4 + [(0.4, 0.0, -0.3)] * 4
    world = load_env_world("test-grass")          # grass: the vegetation term is not zero
    ticks, steps = _drive(gymnasium.make("SpotVapor-v0", world=world, setting="local", config=config), actions, 3)
    assert len(steps) == len(actions) and not steps[-1][2]          # the first drive never ends on its own
    log = _write_log(tmp_path / "drive.vlog", ticks, steps, k, config)
    end = log.ticks["pose"][-1, :2]

    towards_end = dataclasses.replace(world, goal=Goal(float(end[0]), float(end[1]),
                                                       config.learning.rewards.d_th_m))
    _, steps = _drive(gymnasium.make("SpotVapor-v0", world=towards_end, setting="local", config=config), actions, 3)
    assert steps[-1][2] and steps[-1][4]["outcome"] == "reached" and len(steps) < len(actions)

    pcfg = config.perception
    run = episodes_from_log(log, FirstStartLastGoal(), config.learning.dataset, config.learning.rewards,
                            default_action_scale(config), load_stability_model(None), pcfg.stability_window,
                            pcfg.stability_min_samples)
    t = run.transitions
    every_step = np.flatnonzero(t["tick"] % k == 0)
    assert len(every_step) == len(steps)
    # The log stores the maps in float16 (r_veg reads them); everything else is the same arithmetic.
    np.testing.assert_allclose([s[1] for s in steps], t["reward"][every_step], rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(np.stack([s[4]["reward_terms"] for s in steps]), t["reward_terms"][every_step],
                               rtol=1e-3, atol=1e-4)
    np.testing.assert_allclose(np.stack([s[0] for s in steps]) / default_action_scale(config),
                               t["action"][every_step], rtol=1e-6, atol=1e-7)
    assert [s[2] for s in steps] == t["done"][every_step].tolist()


def test_a_seed_repeats_the_episode_and_another_seed_varies_its_start_and_vegetation():
    env = gymnasium.make("SpotVapor-v0", world="test-grass").unwrapped
    first, _ = env.reset(seed=7)
    start, vegetation = env.episode_world.start, env.episode_world.seed
    again, _ = env.reset(seed=7)
    assert env.episode_world.start == start and env.episode_world.seed == vegetation
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
    env.reset(seed=8)
    assert env.episode_world.start != start and env.episode_world.seed != vegetation
    env.reset(seed=8, options={"vary": False})
    assert env.episode_world is env.world
    env.close()


@pytest.mark.parametrize("world, changes, action, outcome, terminated", [
    ("test-tree-ahead", {}, (0.7, 0.0, 0.0), "collision", True),
    ("test-bare", {}, (-0.6, 0.0, 0.0), "out_of_bounds", False),
    ("test-bare", {"time_limit_s": 1.5}, (0.0, 0.0, 0.0), "timeout", False),
])
def test_episodes_end_as_trials_do(world, changes, action, outcome, terminated):
    env = gymnasium.make("SpotVapor-v0", world=dataclasses.replace(load_env_world(world), **changes))
    env.reset(seed=0, options={"vary": False})         # the start as written: the tree straight ahead
    for _ in range(40):
        _, reward, term, trunc, info = env.step(action)
        if term or trunc:
            break
    assert info["outcome"] == outcome and (term, trunc) == (terminated, not terminated), info["message"]
    if outcome == "collision":
        assert info["contacts"]["solid"] == "tree"
        assert reward < -env.unwrapped.config.learning.rewards.collision_penalty * 0.9
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(action)
    env.close()


def test_bad_arguments_and_actions_are_clear_errors():
    with pytest.raises(ValueError, match="setting"):
        gymnasium.make("SpotVapor-v0", world="test-bare", setting="global")
    with pytest.raises(Exception, match="no-such-world"):
        gymnasium.make("SpotVapor-v0", world="no-such-world")
    env = gymnasium.make("SpotVapor-v0", world="test-bare").unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step((0.1, 0.0, 0.0))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step((np.nan, 0.0, 0.0))
    env.close()


def test_rgb_array_shows_the_robot_where_it_is():
    env = gymnasium.make("SpotVapor-v0", world="test-bare", render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()
    for _ in range(4):
        env.step((0.7, 0.0, 0.0))
    after = env.render()
    assert before.dtype == np.uint8 and before.ndim == 3 and before.shape[2] == 3 and before.shape == after.shape
    moved = np.any(before != after, axis=2)
    columns = np.flatnonzero(moved.any(axis=0))
    assert columns.size and columns.max() - columns.min() > 0.1 * before.shape[1]   # the body and its path
    env.close()


def test_the_shipped_vapor_planner_drives_an_episode_to_the_goal_through_the_env():
    import torch

    from spot_vapor.gym.agent import PlannerAgent

    torch.set_num_threads(1)
    env = gymnasium.make("SpotVapor-v0", world="test-bare")
    agent = PlannerAgent("vapor")
    env.reset(seed=0)
    agent.reset()
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(agent.act(env.unwrapped.last_observation))
        if terminated or truncated:
            break
    assert info["outcome"] == "reached", info["message"]
    env.close()
