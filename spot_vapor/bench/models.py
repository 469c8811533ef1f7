"""Measurement-only variants of the models, for `spot-vapor bench tick` and `bench train`: the official code's
per-candidate (and per-action) encoding, and a vapor scorer that exists without a trained model file. The maths is
the production code's; only the order of work differs."""

from __future__ import annotations

import numpy as np
import torch

from spot_vapor.control.scorers.vapor import VaporScorer, load_model_file, shipped_model_path
from spot_vapor.models.networks import ACTION_DIM
from spot_vapor.training.cql_sac import CQLSAC


class ReencodingCQLSAC(CQLSAC):
    """CQL-SAC that runs the encoder again for every (state, action) pair, as the official VAPOR code did, for
    cql_updates_per_s_reencode. The production update encodes each state once and broadcasts over its actions."""

    def _q(self, critic, features, maps, prop, actions):
        b, k = actions.shape[:2]
        rep_maps = maps.repeat_interleave(k, 0)
        rep_features = critic.encode(rep_maps, prop.repeat_interleave(k, 0))
        return critic.q_all(rep_features, actions.reshape(b * k, 1, ACTION_DIM), rep_maps).reshape(-1, b, k)


class ReencodingVaporScorer(VaporScorer):
    """The official code's per-candidate encoding, for the tick_vapor_reencode_ms comparison only."""

    def score(self, obs, candidates: np.ndarray) -> np.ndarray:
        return self.score_reencoded(obs, candidates)


def bench_scorer(config, reencode: bool = False) -> VaporScorer:
    """A vapor scorer for speed measurements: the shipped model if there is one, else freshly initialised
    paper-sized networks (the speed of a tick does not depend on the weights)."""
    from spot_vapor.config import to_dict
    from spot_vapor.models.model_file import LoadedModel
    from spot_vapor.models.networks import ActionFrame, PolicyHead, TwinCritic, Variant

    cls = ReencodingVaporScorer if reencode else VaporScorer
    path = shipped_model_path("vapor")
    if path.is_file():
        return cls(load_model_file(path), "vapor")
    torch.manual_seed(0)
    network = config.learning.network
    action_scale = np.array([1.0, 0.5, 0.8], np.float32)
    frame = ActionFrame.of(action_scale, {"cell_size_m": config.perception.cell_size_m})
    critic = TwinCritic(config.perception.map_size, network, Variant(), n_heads=1, frame=frame)
    critic = critic.eval().requires_grad_(False)
    perception = {key: getattr(config.perception, key) for key in ("map_size", "cell_size_m", "goal_weight")}
    model = LoadedModel(path="<untrained>", meta={"algo": "cql-sac", "ablation": "none", "updates": 0,
                                                  "network": to_dict(network), "action_scale": action_scale.tolist(),
                                                  "map_size": config.perception.map_size, "perception": perception},
                        algo="cql-sac", ablation="none", action_scale=action_scale,
                        critic=critic, policy=PolicyHead(critic.feature_dim, network).eval(),
                        policy_kind="critic-features", device=torch.device("cpu"))
    return cls(model, "vapor")
