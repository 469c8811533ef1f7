"""A spot-vapor planner as a SpotVapor-v0 agent: the loop's decision (eq. 11's switch, the candidate window
V_s ∩ V_r ∩ V_a, a scorer's argmax, eq. 12) made on the env's perception Observation.

    env = gymnasium.make("SpotVapor-v0", world="scenario1")
    agent = PlannerAgent("vapor")                    # any scorer name of `spot-vapor run --planner`, or a Scorer
    obs, info = env.reset(seed=0); agent.reset()
    while True:
        obs, reward, terminated, truncated, info = env.step(agent.act(env.unwrapped.last_observation))
        if terminated or truncated:
            break
    print(info["outcome"])

What the env's step already does for it: the decision is held for the step (the loop's 0.5 s decision period), the
route's sub-goal is in the observation (system setting). What the loop adds and this agent leaves out: recovery
when stuck (control/recovery.py), re-deciding mid-step when the held command stops being admissible, the safety
layer's stale-data stops (the simulator's data is never stale).
"""

from __future__ import annotations

import numpy as np

from spot_vapor.control.context import ContextSwitch, plans_holonomic
from spot_vapor.control.scorers.base import best_index, check_scorer, is_policy
from spot_vapor.control.window import Planner, clip_to_limits


class PlannerAgent:
    """``act(observation) -> (3,)`` vx, vy, wz (m/s, m/s, rad/s) for one step; ``reset()`` at each episode."""

    def __init__(self, scorer="vapor", config=None, model_path: str | None = None):
        from spot_vapor.control.scorers import make_scorer
        from spot_vapor.gym.env import load_env_config

        self.config = load_env_config(config)
        self.scorer = check_scorer(make_scorer(scorer, self.config, model_path) if isinstance(scorer, str) else scorer)
        ctl, cell = self.config.control, self.config.perception.cell_size_m
        self.planner = Planner(ctl, cell)
        self.context = ContextSwitch(ctl.context, cell)
        self.reset()

    def reset(self) -> None:
        self.context.reset()
        self.scorer.reset()
        self.command = np.zeros(3)

    def act(self, observation) -> np.ndarray:
        """The command for a perception Observation (the env's ``last_observation``): a Policy's action clipped to
        V_s, else the best-scored candidate; zero velocity when no score is finite (as the loop sends)."""
        if is_policy(self.scorer):
            self.command = clip_to_limits(self.scorer.act(observation), self.config.control)
            return self.command.copy()
        holonomic = plans_holonomic(self.scorer.planning_mode, self.context.update(observation))
        candidates = self.planner.plan(observation, self.command, holonomic)
        index = best_index(self.scorer.score(observation, candidates))
        self.command = np.zeros(3) if index is None else candidates[index].astype(np.float64)
        return self.command.copy()
