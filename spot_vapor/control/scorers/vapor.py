"""The `vapor` scorer: Q_min of the exported critic over the planner's candidates (paper eq. 12: argmax).

The state (maps, S_p) is encoded ONCE per tick and the features are broadcast over all K candidates; the critic
head's state part is also computed once (models/networks.py). Candidates arrive in physical units and are
normalised by the model's action_scale (the velocity limits the training actions were divided by).

Names: ``vapor`` (full model), ``vapor-no-proprio`` and ``vapor-no-attention`` (the paper's ablations; the model
file must have been trained with that ablation). Without a model path, the model shipped in
spot_vapor/data/models/<name>.pt is used.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from spot_vapor.config import ConfigError
from spot_vapor.control.scorers.base import Scorer
from spot_vapor.control.scorers.model_checks import check_vapor_model, vapor_ablation
from spot_vapor.models.model_file import LoadedModel, load_model_file
from spot_vapor.perception.observation import network_inputs

SHIPPED_MODELS = Path(__file__).resolve().parents[2] / "data" / "models"


def shipped_model_path(name: str) -> Path:
    return SHIPPED_MODELS / f"{name}.pt"


def observation_tensors(obs, device) -> tuple[torch.Tensor, torch.Tensor]:
    """(1, 3, n, n) maps and (1, 2) S_p from a perception Observation (perception.observation.network_inputs)."""
    maps, prop = network_inputs(obs)
    return torch.as_tensor(maps, device=device)[None], torch.as_tensor(prop, device=device)[None]


class VaporScorer(Scorer):
    def __init__(self, model: LoadedModel, name: str = "vapor"):
        if model.critic is None:
            raise ConfigError(model.path, "critic", f"a {model.algo} model has no critic: the {name} scorer needs "
                                                    "a CQL-SAC (or IQL) model")
        self.model, self.name = model, name
        self.action_scale = model.action_scale.astype(np.float32)

    def _normalise(self, candidates: np.ndarray) -> torch.Tensor:
        a = np.clip(np.asarray(candidates, dtype=np.float32).reshape(-1, 3) / self.action_scale, -1.0, 1.0)
        return torch.as_tensor(a, device=self.model.device)

    def score(self, obs, candidates: np.ndarray) -> np.ndarray:
        """(K, 3) physical candidates -> (K,) Q_min(s, a_k), state encoded once."""
        with torch.inference_mode():
            maps, prop = observation_tensors(obs, self.model.device)
            features = self.model.encode(maps, prop)                      # (1, F)
            q = self.model.q(features, self._normalise(candidates)[None], maps)   # (1, K)
        return q[0].cpu().numpy()

    def score_reencoded(self, obs, candidates: np.ndarray) -> np.ndarray:
        """The official code's way: the encoder runs again for every candidate. Same numbers, K times the work
        (kept for the tick_vapor_reencode_ms comparison and the encode-once test)."""
        with torch.inference_mode():
            maps, prop = observation_tensors(obs, self.model.device)
            actions = self._normalise(candidates)
            k = len(actions)
            rep_maps = maps.expand(k, -1, -1, -1)
            features = self.model.encode(rep_maps, prop.expand(k, -1))                     # (K, F)
            q = self.model.q(features, actions[:, None, :], rep_maps)                       # (K, 1)
        return q[:, 0].cpu().numpy()

    def info(self) -> dict:
        m = self.model.meta
        return {"scorer": self.name, "model": self.model.path, "algo": m["algo"], "ablation": m["ablation"],
                "updates": m.get("updates"), "q_head": (m.get("critic") or {}).get("head")}


def build(name: str, config, model_path: str | None = None) -> VaporScorer:
    vapor_ablation(name)
    model = load_model_file(Path(model_path) if model_path else shipped_model_path(name))
    check_vapor_model(name, model, config)
    return VaporScorer(model, name)
