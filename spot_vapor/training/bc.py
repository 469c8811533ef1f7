"""Behaviour cloning: an actor fitted to the dataset's commanded velocities.

``loss: mse`` regresses tanh(mu(s)) on the dataset action; ``loss: gaussian`` maximises the tanh-Gaussian
log-likelihood of it. Either way the actor outputs the velocities the data has (the official "BCO" baseline
published zero velocities). BC has no critic, so its actor has its own state encoder.
"""

from __future__ import annotations

import torch

from spot_vapor.training.algorithm import Algorithm
from spot_vapor.config.learning import BCConfig, NetworkConfig
from spot_vapor.models.networks import Actor, Variant


class BC(Algorithm):
    name = "bc"

    def __init__(self, map_size: int, network: NetworkConfig, variant: Variant, config: BCConfig, gamma: float,
                 device="cpu", seed: int = 0):
        super().__init__(device, seed)
        self.config = config
        self.actor = Actor(map_size, network, variant).to(self.device)
        self.modules = {"actor": self.actor}
        self.optimizers = {"actor": torch.optim.Adam(self.actor.parameters(), lr=config.lr)}

    def update(self, batch) -> dict[str, float]:
        self.updates += 1
        features = self.actor.encode(batch.maps, batch.prop)
        if self.config.loss == "mse":
            loss = ((self.actor.policy.mean_action(features) - batch.action) ** 2).sum(dim=-1).mean()
        else:
            loss = -self.actor.policy.log_prob(features, batch.action).mean()
        self.optimizers["actor"].zero_grad(set_to_none=True)
        loss.backward()
        self.optimizers["actor"].step()
        return {"policy_loss": loss.item()}

    def export(self) -> dict:
        state = {k: v.detach().cpu().clone() for k, v in self.actor.state_dict().items()}
        return {"critic": None, "policy": {"kind": "own-encoder", "state_dict": state}}
