"""What the trainer needs from an offline-RL algorithm (CQL-SAC, IQL, BC), and the plumbing they share.

An algorithm owns its networks, optimizers and a torch.Generator for its own sampling (random actions, policy
noise), so that its whole state - and therefore a resumed run - is captured by ``state_dict``.
"""

from __future__ import annotations

import dataclasses

import torch
import torch.nn as nn


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging: target <- (1 - tau) target + tau source."""
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.lerp_(s, tau)


class Scalar(nn.Module):
    """One learnable scalar (log temperature, log Lagrange multiplier) as a module, so it checkpoints like one."""

    def __init__(self, value: float):
        super().__init__()
        self.value = nn.Parameter(torch.tensor(float(value)))

    def forward(self) -> torch.Tensor:
        return self.value


def batch_to(batch, device: torch.device):
    """Move every tensor field of a Batch dataclass to ``device`` (a no-op copy-free view on the same device)."""
    changes = {f.name: getattr(batch, f.name).to(device) for f in dataclasses.fields(batch)
               if isinstance(getattr(batch, f.name), torch.Tensor)}
    return dataclasses.replace(batch, **changes)


class Algorithm:
    """Base: subclasses fill ``self.modules`` and ``self.optimizers`` (name -> object) and implement ``update``
    and ``export``."""

    name = "base"

    def __init__(self, device: torch.device, seed: int):
        self.device = torch.device(device)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self.updates = 0
        self.modules: dict[str, nn.Module] = {}
        self.optimizers: dict[str, torch.optim.Optimizer] = {}
        # Exponential moving average of each critic head's training loss: the exported Q_min is the head with
        # the lower one (Sec. III.D, "we choose the critic network with the lowest training loss").
        self.head_loss_ema = torch.zeros(2)

    def update(self, batch) -> dict[str, float]:
        raise NotImplementedError

    def export(self) -> dict:
        """Networks for the model file: {"critic": {...} or None, "policy": {...} or None}."""
        raise NotImplementedError

    def _track_head_losses(self, losses: torch.Tensor, decay: float = 0.99) -> None:
        losses = losses.detach().float().cpu()
        if self.updates == 1:
            self.head_loss_ema = losses.clone()
        else:
            self.head_loss_ema = decay * self.head_loss_ema + (1 - decay) * losses

    def state_dict(self) -> dict:
        return {
            "modules": {k: m.state_dict() for k, m in self.modules.items()},
            "optimizers": {k: o.state_dict() for k, o in self.optimizers.items()},
            "generator": self.generator.get_state(),
            "updates": self.updates,
            "head_loss_ema": self.head_loss_ema,
        }

    def load_state_dict(self, state: dict) -> None:
        for k, m in self.modules.items():
            m.load_state_dict(state["modules"][k])
        for k, o in self.optimizers.items():
            o.load_state_dict(state["optimizers"][k])
        self.generator.set_state(state["generator"].cpu())  # generator states are CPU byte tensors
        self.updates = int(state["updates"])
        self.head_loss_ema = state["head_loss_ema"].clone()

    def parameter_count(self) -> int:
        return sum(p.numel() for m in self.modules.values() for p in m.parameters())
