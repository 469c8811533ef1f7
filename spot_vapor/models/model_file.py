"""The exported model file (`spot-vapor-model/1`): everything a scorer needs, in one torch file.

Contents (a dict):
  format, algo ("cql-sac" | "iql" | "bc"), ablation ("none" | "no-attention" | "no-proprio"),
  map_size, network (NetworkConfig dict), action_scale (3,) (m/s, m/s, rad/s per unit action),
  perception (the dataset's perception config dict), stability_model (StabilityModel.to_dict() or None),
  dataset (path and format of the training data), learning (the whole LearningConfig dict), seed, updates,
  versions {spot_vapor, torch},
  critic: {state_dict of a one-head TwinCritic = the shared encoder + the Q head with the lower training loss (Q_min,
           Sec. III.D), head (which of the twins it was), head_losses} or None (BC),
  policy: {kind: "critic-features" (the policy head reads the critic encoder's features: CQL-SAC, IQL) or
           "own-encoder" (BC's Actor), state_dict}.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch

from spot_vapor.config import from_dict
from spot_vapor.models.checkpoint import CheckpointError, atomic_torch_save, read_torch_file
from spot_vapor.config.learning import ABLATIONS, ALGORITHMS, NetworkConfig
from spot_vapor.models.networks import ActionFrame, Actor, PolicyHead, TwinCritic, Variant

MODEL_FORMAT = "spot-vapor-model/1"

# What a network key a model file lacks means: files written before the option existed were trained without it.
# Keys are added to NetworkConfig without a new format (every such file is spot-vapor-model/1), so the absence of
# a key, not the format, says how old the file is. These values are pinned here, NOT taken from NetworkConfig's
# defaults: those follow the shipped recipe (configs/default.yaml) and change with it (goal_relative and
# action_path are true there and in the shipped models; an older file read with them would be a different
# network, or not load). The other keys (the layer sizes, CBAM, log-std bounds) are in every file written.
NETWORK_KEYS_ADDED_LATER = {
    # The goal channel relative to the robot's cell: files without the key read the raw goal map.
    "goal_relative": False,
    "goal_contrast": 3.0,
    # The critic's action branch reading the maps along each action's path: files without it read (vx, vy, wz) alone.
    "action_path": False,
    "path_horizon_s": 4.0,
    "path_points": 8,
    "path_half_width_m": 0.3,
}


def package_version() -> str:
    try:
        from importlib.metadata import version

        return version("spot-vapor")
    except Exception:  # not installed (source tree on sys.path)
        return "unknown"


def write_model_file(path: str | Path, exported: dict, *, algo: str, ablation: str, map_size: int,
                     network: dict, action_scale, dataset_meta: dict, dataset_path: str, learning: dict,
                     seed: int, updates: int) -> None:
    atomic_torch_save({
        "format": MODEL_FORMAT, "algo": algo, "ablation": ablation, "map_size": int(map_size), "network": network,
        "action_scale": [float(x) for x in np.asarray(action_scale).reshape(3)],
        "perception": dataset_meta.get("perception"), "stability_model": dataset_meta.get("stability_model"),
        "dataset": {"path": str(dataset_path), "format": dataset_meta.get("format")},
        "learning": learning, "seed": int(seed), "updates": int(updates),
        "versions": {"spot_vapor": package_version(), "torch": str(torch.__version__)},
        "critic": exported["critic"], "policy": exported["policy"],
    }, path)


@dataclass
class LoadedModel:
    """A model file turned back into networks (eval mode, on ``device``).

    critic: one-head TwinCritic (Q_min) or None; policy: PolicyHead on critic features or an Actor, or None.
    """

    path: str
    meta: dict[str, Any]
    algo: str
    ablation: str
    action_scale: np.ndarray
    critic: TwinCritic | None
    policy: torch.nn.Module | None
    policy_kind: str | None
    device: torch.device

    def encode(self, maps: torch.Tensor, prop: torch.Tensor) -> torch.Tensor:
        return self.critic.encode(maps, prop)

    def q(self, features: torch.Tensor, actions: torch.Tensor, maps: torch.Tensor | None = None) -> torch.Tensor:
        """Q_min at actions (B, K, 3); ``maps`` (B, 3, n, n): the encoded state's (a critic with an action path
        reads them)."""
        return self.critic.q(features, actions, 0, maps)

    def mean_action(self, maps: torch.Tensor, prop: torch.Tensor) -> torch.Tensor:
        """Deterministic policy action tanh(mu) (B, 3) in [-1, 1]."""
        if self.policy_kind == "own-encoder":
            return self.policy.policy.mean_action(self.policy.encode(maps, prop))
        return self.policy.mean_action(self.critic.encode(maps, prop))


def stored_network_config(network: Any, source: str = "<model>") -> NetworkConfig:
    """The NetworkConfig a model file's ``network`` dict describes: a key the file lacks means what it meant when
    the file was written (NETWORK_KEYS_ADDED_LATER), not today's default. ConfigError naming ``source`` otherwise."""
    if network is None:
        network = {}
    if isinstance(network, Mapping):
        network = {**NETWORK_KEYS_ADDED_LATER, **network}
    return from_dict(NetworkConfig, network, source, "network")


def load_model_file(path: str | Path, device="cpu") -> LoadedModel:
    """Read and rebuild a model file; CheckpointError naming the file for anything wrong with it."""
    path = Path(path)
    device = torch.device(device)
    data = read_torch_file(path, MODEL_FORMAT, "model", map_location=device)
    source = str(path)
    for key in ("algo", "ablation", "map_size", "network", "action_scale", "critic", "policy"):
        if key not in data:
            raise CheckpointError(source, key, "missing from model file")
    if data["algo"] not in ALGORITHMS:
        raise CheckpointError(source, "algo", f"unknown algorithm {data['algo']!r}")
    if data["ablation"] not in ABLATIONS:
        raise CheckpointError(source, "ablation", f"unknown ablation {data['ablation']!r}")
    network = stored_network_config(data["network"], source)
    variant = Variant.from_ablation(data["ablation"])
    map_size = int(data["map_size"])
    critic = policy = None
    try:
        if data["critic"] is not None:
            frame = None
            if network.action_path:
                if not data.get("perception"):
                    raise CheckpointError(source, "perception", "missing: a critic with an action path needs the "
                                                                "maps' cell size")
                frame = ActionFrame.of(data["action_scale"], data["perception"])
            critic = TwinCritic(map_size, network, variant, n_heads=1, frame=frame)
            critic.load_state_dict(data["critic"]["state_dict"])
            critic.to(device).eval().requires_grad_(False)
        kind = data["policy"]["kind"] if data["policy"] is not None else None
        if kind == "own-encoder":
            policy = Actor(map_size, network, variant)
        elif kind == "critic-features":
            if critic is None:
                raise CheckpointError(source, "policy.kind", "policy on critic features but no critic stored")
            policy = PolicyHead(critic.feature_dim, network)
        elif kind is not None:
            raise CheckpointError(source, "policy.kind", f"unknown policy kind {kind!r}")
        if policy is not None:
            policy.load_state_dict(data["policy"]["state_dict"])
            policy.to(device).eval().requires_grad_(False)
    except (RuntimeError, KeyError, TypeError) as exc:
        if isinstance(exc, CheckpointError):
            raise
        raise CheckpointError(source, "", f"networks do not match the stored configuration ({str(exc).splitlines()[0]})") from None
    return LoadedModel(path=source, meta=data, algo=data["algo"], ablation=data["ablation"],
                       action_scale=np.asarray(data["action_scale"], dtype=np.float32), critic=critic,
                       policy=policy, policy_kind=kind, device=device)
