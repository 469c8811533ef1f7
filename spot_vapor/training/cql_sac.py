"""CQL-SAC (Kumar et al. 2020) with CORL's single-file ``cql.py`` as the reference specification.

Twin critics with soft-updated targets, an auto-tuned SAC entropy temperature, and the CQL(H) regulariser: for each
state, a log-sum-exp over Q at random actions (uniform on [-1, 1]^3), at actions of the current policy at s and at
actions of the current policy at s', each importance-weighted by its sampling density, minus Q at the dataset action.
Fixed weight ``cql_alpha`` (default 1: see CQLConfig for why not 5-10) or the Lagrange variant that holds the gap
at ``cql_target_action_gap``.

What differs from CORL, and why: the states are images, so the twin critics share one state encoder and the policy
reads its features detached (SAC-AE / DrQ style); every network's encoder runs once per state and is broadcast over
all 1 + 3 N actions per state (bench/models.py has the official code's per-pair encoding, for `bench train`).
"""

from __future__ import annotations

import copy
import math

import torch

from spot_vapor.training.algorithm import Algorithm, Scalar, soft_update
from spot_vapor.config.learning import CQLConfig, NetworkConfig
from spot_vapor.models.networks import ACTION_DIM, ActionFrame, PolicyHead, TwinCritic, Variant


class CQLSAC(Algorithm):
    name = "cql-sac"

    def __init__(self, map_size: int, network: NetworkConfig, variant: Variant, config: CQLConfig, gamma: float,
                 device="cpu", seed: int = 0, frame: ActionFrame | None = None):
        super().__init__(device, seed)
        self.config, self.gamma = config, gamma
        self.target_entropy = -float(ACTION_DIM) if config.target_entropy is None else config.target_entropy
        self.critic = TwinCritic(map_size, network, variant, frame=frame).to(self.device)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.policy = PolicyHead(self.critic.feature_dim, network).to(self.device)
        self.log_alpha = Scalar(0.0).to(self.device)          # SAC temperature
        self.log_alpha_prime = Scalar(0.0).to(self.device)    # CQL Lagrange multiplier (used if cql_lagrange)
        self.modules = {"critic": self.critic, "target_critic": self.target_critic, "policy": self.policy,
                        "log_alpha": self.log_alpha, "log_alpha_prime": self.log_alpha_prime}
        self.optimizers = {
            "critic": torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr),
            "policy": torch.optim.Adam(self.policy.parameters(), lr=config.actor_lr),
            "log_alpha": torch.optim.Adam(self.log_alpha.parameters(), lr=config.alpha_lr),
            "log_alpha_prime": torch.optim.Adam(self.log_alpha_prime.parameters(), lr=config.critic_lr),
        }

    def _q(self, critic: TwinCritic, features, maps, prop, actions):
        """Both heads' Q at actions (B, K, 3) -> (2, B, K), from the states' shared features."""
        return critic.q_all(features, actions, maps)

    def update(self, batch) -> dict[str, float]:
        cfg = self.config
        self.updates += 1
        s_maps, s_prop, s_next_maps, s_next_prop = batch.maps, batch.prop, batch.next_maps, batch.next_prop
        actions = batch.action[:, None, :]                                   # (B, 1, 3)

        # --- encode each state once -------------------------------------------------------------------------
        features = self.critic.encode(s_maps, s_prop)                       # (B, F), trained by the critic loss
        with torch.no_grad():
            next_features = self.critic.encode(s_next_maps, s_next_prop)    # for the policy at s'
            target_next_features = self.target_critic.encode(s_next_maps, s_next_prop)
        policy_features = features.detach()

        # --- temperature and policy (SAC) -------------------------------------------------------------------
        new_actions, log_pi = self.policy.sample(policy_features, 1, self.generator)   # (B, 1, 3), (B, 1)
        alpha_loss = -(self.log_alpha() * (log_pi.detach() + self.target_entropy)).mean()
        alpha = self.log_alpha().exp().detach()
        if self.updates <= cfg.bc_steps:
            policy_loss = (alpha * log_pi[:, 0] - self.policy.log_prob(policy_features, batch.action)).mean()
        else:
            q_new = self._q(self.critic, policy_features, s_maps, s_prop, new_actions).min(dim=0).values
            policy_loss = (alpha * log_pi - q_new).mean()

        # --- TD target: r + gamma (1 - done) min_i Q'_i(s', a'), a' ~ pi(s') ------------------------------------
        with torch.no_grad():
            next_actions, next_log_pi = self.policy.sample(next_features, 1, self.generator)
            target_q = self._q(self.target_critic, target_next_features, s_next_maps, s_next_prop,
                               next_actions).min(dim=0).values[:, 0]        # (B,)
            if cfg.backup_entropy:
                target_q = target_q - alpha * next_log_pi[:, 0]
            td_target = batch.reward + (1.0 - batch.done) * self.gamma * target_q

        # --- CQL regulariser: random, policy(s) and policy(s') actions, all scored on the encoding of s ------
        n = cfg.cql_n_actions
        with torch.no_grad():
            random_actions = torch.rand((len(actions), n, ACTION_DIM), generator=self.generator,
                                        device=self.device) * 2.0 - 1.0
            current_actions, current_log_pi = self.policy.sample(policy_features, n, self.generator)
            next_state_actions, next_state_log_pi = self.policy.sample(next_features, n, self.generator)
        all_actions = torch.cat([actions, random_actions, current_actions, next_state_actions], dim=1)
        q_all = self._q(self.critic, features, s_maps, s_prop, all_actions)                 # (2, B, 1 + 3n)
        q_data, q_random = q_all[:, :, 0], q_all[:, :, 1:1 + n]
        q_current, q_next = q_all[:, :, 1 + n:1 + 2 * n], q_all[:, :, 1 + 2 * n:]

        td_losses = ((q_data - td_target) ** 2).mean(dim=1)                                   # (2,)
        if cfg.cql_importance_sample:
            random_log_density = math.log(0.5 ** ACTION_DIM)
            ood = torch.cat([q_random - random_log_density, q_current - current_log_pi,
                             q_next - next_state_log_pi], dim=2)
        else:
            ood = torch.cat([q_random, q_data[:, :, None], q_current, q_next], dim=2)
        logsumexp = torch.logsumexp(ood / cfg.cql_temp, dim=2) * cfg.cql_temp                   # (2, B)
        cql_gap = (logsumexp - q_data).mean(dim=1)                                             # (2,)
        if cfg.cql_lagrange:
            alpha_prime = self.log_alpha_prime().exp().clamp(0.0, 1e6)
            cql_terms = alpha_prime.detach() * cfg.cql_alpha * (cql_gap - cfg.cql_target_action_gap)
            alpha_prime_loss = -(alpha_prime * cfg.cql_alpha * (cql_gap.detach() - cfg.cql_target_action_gap)).mean()
        else:
            alpha_prime = torch.ones(())
            cql_terms = cfg.cql_alpha * cql_gap
            alpha_prime_loss = None
        head_losses = td_losses + cql_terms
        critic_loss = head_losses.sum()

        # --- steps (losses were all computed from the same parameters, as in CORL) ---------------------------
        for name in ("log_alpha", "policy"):
            self.optimizers[name].zero_grad(set_to_none=True)
        alpha_loss.backward()
        policy_loss.backward()          # also leaves gradients on the critic heads: cleared just below
        self.optimizers["log_alpha"].step()
        self.optimizers["policy"].step()
        self.optimizers["critic"].zero_grad(set_to_none=True)
        critic_loss.backward()
        self.optimizers["critic"].step()
        if alpha_prime_loss is not None:
            self.optimizers["log_alpha_prime"].zero_grad(set_to_none=True)
            alpha_prime_loss.backward()
            self.optimizers["log_alpha_prime"].step()
        soft_update(self.target_critic, self.critic, cfg.tau)
        self._track_head_losses(head_losses)

        return {
            "critic_loss": critic_loss.item(), "q1_loss": head_losses[0].item(), "q2_loss": head_losses[1].item(),
            "td_loss": td_losses.mean().item(), "cql_gap": cql_gap.mean().item(),
            "policy_loss": policy_loss.item(), "alpha": alpha.item(), "alpha_prime": float(alpha_prime),
            "entropy": -log_pi.mean().item(),
            # Q on dataset vs random vs policy actions: the first to look at when CQL critics diverge.
            "q_data": q_data.mean().item(), "q_random": q_random.mean().item(),
            "q_policy": q_current.mean().item(), "q_target": td_target.mean().item(),
        }

    def export(self) -> dict:
        best = int(torch.argmin(self.head_loss_ema))
        return {"critic": export_critic(self.critic, best, self.head_loss_ema),
                "policy": {"kind": "critic-features", "state_dict": self.policy.state_dict()}}


def export_critic(critic: TwinCritic, head: int, head_losses: torch.Tensor) -> dict:
    """The chosen head (Q_min) with the shared encoder, as the state dict of a one-head TwinCritic."""
    state = {k: v.detach().cpu().clone() for k, v in critic.state_dict().items()
             if k.startswith("encoder.")}
    prefix = f"heads.{head}."
    for k, v in critic.state_dict().items():
        if k.startswith(prefix):
            state["heads.0." + k[len(prefix):]] = v.detach().cpu().clone()
    return {"state_dict": state, "head": head, "head_losses": [float(x) for x in head_losses]}
