"""The ``goal`` scorer: progress toward the goal only, ignoring every obstacle (smoke tests, open ground).

score = (distance to goal now) - (distance to goal after holding the candidate for the DWA horizon), metres.
"""

from __future__ import annotations

import numpy as np

from spot_vapor.control.arcs import rollout
from spot_vapor.control.scorers.base import Scorer


class GoalScorer(Scorer):
    name = "goal"

    def __init__(self, config):
        self.horizon_s = config.control.dwa.horizon_s
        self.rate_hz = config.control.dwa.sim_rate_hz

    def score(self, obs, candidates: np.ndarray) -> np.ndarray:
        goal = np.asarray(obs.goal_body, dtype=np.float64).reshape(2)
        xy, _ = rollout(candidates, self.horizon_s, self.rate_hz)
        end = xy[:, -1, :]
        return float(np.hypot(*goal)) - np.hypot(goal[0] - end[:, 0], goal[1] - end[:, 1])
