"""Implicit Q-learning (Kostrikov et al. 2021), after CORL's iql.py.

Three losses, each readable top to bottom in ``update``:
  value  : expectile regression of V(s) towards min_i Q'_i(s, a) on dataset actions (no policy actions at all);
  critic : Q_i(s, a) towards r + gamma (1 - done) V(s')   - the done mask is (1 - done): the official baseline had it
           inverted, bootstrapping only from terminal states;
  actor  : advantage-weighted regression, exp(beta (Q' - V)) clipped at max_weight, times -log pi(a | s).
The value network has a real hidden size (the official baseline's was 3). As in CQL-SAC here, the twin critics share
one state encoder and the value and policy heads read its features detached.
"""

from __future__ import annotations

import copy

import torch

from spot_vapor.training.algorithm import Algorithm, soft_update
from spot_vapor.config.learning import IQLConfig, NetworkConfig
from spot_vapor.training.cql_sac import export_critic
from spot_vapor.models.networks import ActionFrame, PolicyHead, TwinCritic, ValueHead, Variant


class IQL(Algorithm):
    name = "iql"

    def __init__(self, map_size: int, network: NetworkConfig, variant: Variant, config: IQLConfig, gamma: float,
                 device="cpu", seed: int = 0, frame: ActionFrame | None = None):
        super().__init__(device, seed)
        self.config, self.gamma = config, gamma
        self.critic = TwinCritic(map_size, network, variant, frame=frame).to(self.device)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.value = ValueHead(self.critic.feature_dim, config.value_hidden).to(self.device)
        self.policy = PolicyHead(self.critic.feature_dim, network).to(self.device)
        self.modules = {"critic": self.critic, "target_critic": self.target_critic, "value": self.value,
                        "policy": self.policy}
        self.optimizers = {
            "critic": torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr),
            "value": torch.optim.Adam(self.value.parameters(), lr=config.value_lr),
            "policy": torch.optim.Adam(self.policy.parameters(), lr=config.actor_lr),
        }

    def update(self, batch) -> dict[str, float]:
        cfg = self.config
        self.updates += 1
        features = self.critic.encode(batch.maps, batch.prop)
        with torch.no_grad():
            target_features = self.target_critic.encode(batch.maps, batch.prop)
            next_features = self.critic.encode(batch.next_maps, batch.next_prop)
            target_q = self.target_critic.q_all(target_features, batch.action, batch.maps).min(dim=0).values  # (B,)
        head_features = features.detach()

        # value: asymmetric L2 with expectile tau, |tau - 1(u < 0)| u^2, u = Q'(s, a) - V(s)
        v = self.value(head_features)
        advantage = target_q - v
        weight = torch.abs(cfg.expectile - (advantage < 0).float())
        value_loss = (weight * advantage ** 2).mean()

        # critic: TD towards r + gamma (1 - done) V(s')
        with torch.no_grad():
            td_target = batch.reward + self.gamma * (1.0 - batch.done) * self.value(next_features)
        q = self.critic.q_all(features, batch.action, batch.maps)                                  # (2, B)
        head_losses = ((q - td_target) ** 2).mean(dim=1)
        critic_loss = head_losses.sum()

        # actor: advantage-weighted log-likelihood of the dataset action
        exp_advantage = torch.exp(cfg.beta * advantage.detach()).clamp(max=cfg.max_weight)
        actor_loss = (exp_advantage * -self.policy.log_prob(head_features, batch.action)).mean()

        for opt in self.optimizers.values():
            opt.zero_grad(set_to_none=True)
        (value_loss + critic_loss + actor_loss).backward()   # disjoint parameters: one backward serves all three
        for opt in self.optimizers.values():
            opt.step()
        soft_update(self.target_critic, self.critic, cfg.tau)
        self._track_head_losses(head_losses)

        return {"critic_loss": critic_loss.item(), "q1_loss": head_losses[0].item(), "q2_loss": head_losses[1].item(),
                "value_loss": value_loss.item(), "policy_loss": actor_loss.item(),
                "q_data": q.mean().item(), "v": v.mean().item(), "advantage": advantage.mean().item(),
                "q_target": td_target.mean().item()}

    def export(self) -> dict:
        best = int(torch.argmin(self.head_loss_ema))
        return {"critic": export_critic(self.critic, best, self.head_loss_ema),
                "policy": {"kind": "critic-features", "state_dict": self.policy.state_dict()}}
