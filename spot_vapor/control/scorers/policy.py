"""End-to-end policy scorers for the paper's baselines: the actor of a CQL-SAC, IQL or BC model drives directly.

``act(obs)`` is the actor's mean action tanh(mu(s)), de-normalised by action_scale and clipped to those limits.
``score(obs, candidates)`` is -distance (in normalised units) of each candidate to that action, so that tools can
compare a policy with the critic-based scorers uniformly. Without a model path, the shipped model is used:
``cql-sac`` -> the actor in spot_vapor/data/models/vapor.pt (the same run as the vapor critic), ``iql`` -> iql.pt,
``bc`` -> bc.pt.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from spot_vapor.config import ConfigError
from spot_vapor.control.scorers.base import Policy
from spot_vapor.control.scorers.model_checks import check_perception
from spot_vapor.control.scorers.vapor import SHIPPED_MODELS, observation_tensors
from spot_vapor.models.model_file import LoadedModel, load_model_file

SHIPPED_FILE = {"cql-sac": "vapor.pt", "iql": "iql.pt", "bc": "bc.pt"}


class PolicyScorer(Policy):
    def __init__(self, model: LoadedModel, name: str):
        if model.policy is None:
            raise ConfigError(model.path, "policy", "model file holds no actor")
        self.model, self.name = model, name
        self.action_scale = model.action_scale.astype(np.float64)

    def act(self, obs) -> np.ndarray:
        """(3,) vx, vy, wz in physical units, within +-action_scale."""
        with torch.inference_mode():
            maps, prop = observation_tensors(obs, self.model.device)
            a = self.model.mean_action(maps, prop)[0].cpu().numpy().astype(np.float64)
        return np.clip(a * self.action_scale, -self.action_scale, self.action_scale)

    def score(self, obs, candidates: np.ndarray) -> np.ndarray:
        target = self.act(obs) / self.action_scale
        c = np.asarray(candidates, dtype=np.float64).reshape(-1, 3) / self.action_scale
        return -np.linalg.norm(c - target, axis=1)

    def info(self) -> dict:
        m = self.model.meta
        return {"scorer": self.name, "model": self.model.path, "algo": m["algo"], "ablation": m["ablation"],
                "updates": m.get("updates")}


def build(name: str, config, model_path: str | None = None) -> PolicyScorer:
    if name not in SHIPPED_FILE:
        raise ConfigError("--planner", "", f"unknown policy {name!r}; known: {', '.join(SHIPPED_FILE)}")
    path = Path(model_path) if model_path else SHIPPED_MODELS / SHIPPED_FILE[name]
    model = load_model_file(path)
    if model.algo != name:
        raise ConfigError(str(path), "algo", f"policy {name!r} needs a {name} model, this one is {model.algo!r}")
    check_perception(model, config)
    return PolicyScorer(model, name)
