"""Actor, critic and value networks after the paper's Fig. 4, as the official code built them.

State s = [S_e, S_p] (Sec. III.C): S_e the three cost maps (B, 3, n, n) float32 in [0, 100] (intensity, height,
goal), S_p the stability vector (B, 2) (PCA variances, eq. 5). Actions (B, K, 3) are body velocities normalised to
[-1, 1] by the velocity limits.

Exteroception branch (the conv trunk), for n = 40:

    maps / 100 -> conv 3->8 k3           -> 38 x 38   ReLU, CBAM
               -> conv 8->8 k5           -> 34 x 34   ReLU, CBAM
               -> conv 8->4 k5 pad 2     -> 34 x 34   ReLU
               -> conv 4->4 k5 stride 2  -> 15 x 15   ReLU   -> flatten: 4 * 15 * 15 = 900 features

(The third conv keeps its size, "same" padding, so that the stride-2 conv lands on 15 x 15 = the 900 features the
official network had; all-valid convolutions would give 4 * 13 * 13 = 676.) CBAM = channel attention then spatial
attention (Woo et al. 2018). Proprioception branch 2 -> 64 -> 128; critic action branch 3 -> 64 -> 64 ("two linear
layers", Sec. III.D); every hidden linear layer is followed by LayerNorm and ReLU.

The state encoder is separate from the heads: it runs once per state and its features are broadcast over any
number K of actions (the planner's candidates, CQL's sampled actions). The twin critics share one encoder and the
actor reads its features (detached), see TwinCritic. The critic head's first layer acting on
concat(state_features, action_features) is split into a state part and an action part, W [s; a] = W_s s + W_a a,
which is the same linear map but lets W_s s be computed once per state instead of once per (state, action).

Not in the paper, off unless ``NetworkConfig.action_path``: the critic's action branch also reads the maps along
the path the action would drive (ActionPath). The paper's action branch sees only (vx, vy, wz), so whether an
action heads into a trunk has to be learned as an interaction between 900 flattened map features and three
numbers; the critics trained that way scored every state's actions alike (docs/learning.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from spot_vapor.models.fast import cbam_fused
from spot_vapor.models.fast import cbam_inference
from spot_vapor.models.fast import phase_split
from spot_vapor.config.learning import ABLATIONS, NetworkConfig

MAP_CHANNELS = 3          # intensity, height, goal
PROPRIO_DIM = 2           # sigma^2_PC1, sigma^2_PC2
ACTION_DIM = 3            # vx, vy, wz (normalised)
MAP_SCALE = 100.0         # maps arrive in [0, 100]; the network sees [0, 1]
SPLIT_MIN_BATCH = 64      # MapEncoder runs phase-split from this batch size (measured crossover 16-64)


@dataclass(frozen=True)
class Variant:
    """Which paper ablation a network is built for."""

    attention: bool = True
    proprio: bool = True

    @staticmethod
    def from_ablation(ablation: str) -> "Variant":
        if ablation not in ABLATIONS:
            raise ValueError(f"unknown ablation {ablation!r}; expected one of {list(ABLATIONS)}")
        return Variant(attention=ablation != "no-attention", proprio=ablation != "no-proprio")


def conv_trunk_output_size(map_size: int) -> int:
    """Number of features of the conv trunk for n x n maps (900 for n = 40)."""
    n = map_size - 2          # k3 valid
    n = n - 4                 # k5 valid
    # k5 pad 2 keeps n
    n = (n - 5) // 2 + 1      # k5 stride 2 valid
    if n < 1:
        raise ValueError(f"maps of {map_size} x {map_size} are too small for the conv trunk (need >= 13)")
    return 4 * n * n


def linear_stack(in_dim: int, sizes) -> tuple[nn.Sequential, int]:
    """Linear -> LayerNorm -> ReLU for each hidden size; returns the stack and its output width."""
    layers: list[nn.Module] = []
    for size in sizes:
        layers += [nn.Linear(in_dim, size), nn.LayerNorm(size), nn.ReLU()]
        in_dim = size
    return nn.Sequential(*layers), in_dim


class ChannelAttention(nn.Module):
    """CBAM channel attention: a shared MLP over average- and max-pooled channel descriptors, sigmoid gate.
    Learns correlations between the cost maps' features (Sec. III.D)."""

    def __init__(self, channels: int, reduction: int):
        super().__init__()
        hidden = max(channels // reduction, 1)
        self.mlp = nn.Sequential(nn.Linear(channels, hidden), nn.ReLU(), nn.Linear(hidden, channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # The pooling ops rather than mean/amax over (2, 3): the same values, but max pooling back-propagates
        # through its saved indices where amax rebuilds an equality mask - 11 -> 2 ms at batch 256 on 2 threads.
        gate = self.gate(F.adaptive_avg_pool2d(x, 1).flatten(1), F.adaptive_max_pool2d(x, 1).flatten(1))
        return x * gate[:, :, None, None]

    def gate(self, avg: torch.Tensor, mx: torch.Tensor) -> torch.Tensor:
        """The gate (B, C) from the channels' mean and max over the map, each (B, C)."""
        return torch.sigmoid(self.mlp(avg) + self.mlp(mx))

    def forward_split(self, x: torch.Tensor) -> torch.Tensor:
        """The same on phase-split maps (B, 4C, h, w) (phase_split.py): pool over all four phases of a channel."""
        b = x.shape[0]
        gate = self.gate(F.adaptive_avg_pool2d(x, 1).view(b, phase_split.PHASES, -1).mean(dim=1),
                         F.adaptive_max_pool2d(x, 1).view(b, phase_split.PHASES, -1).amax(dim=1))
        return phase_split.unphases(phase_split.phases(x) * gate[:, None, None, None, :])


class SpatialAttention(nn.Module):
    """CBAM spatial attention: conv over [mean, max] across channels, sigmoid gate per cell.
    Encodes spatial neighbourhood properties within the maps (Sec. III.D)."""

    def __init__(self, kernel: int):
        super().__init__()
        self.conv = nn.Conv2d(2, 1, kernel, padding=kernel // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        pooled = torch.cat([x.mean(dim=1, keepdim=True), x.amax(dim=1, keepdim=True)], dim=1)
        return x * torch.sigmoid(self.conv(pooled))

    def forward_split(self, x: torch.Tensor) -> torch.Tensor:
        """The same on phase-split maps (B, 4C, h, w): the channel mean and max of each phase as the split
        2-channel map (B, 8, h, w), the convolution phase-split, and each phase's gate applied to its channels."""
        view = phase_split.phases(x)                                            # (B, h, w, 4, C)
        pooled = torch.stack([view.mean(dim=4), view.amax(dim=4)], dim=4)     # (B, h, w, 4, 2)
        gate = self.gate_split(phase_split.unphases(pooled))                    # (B, 4, h, w)
        return phase_split.unphases(view * gate.permute(0, 2, 3, 1)[..., None])

    def gate_split(self, pooled: torch.Tensor) -> torch.Tensor:
        """The gate on phase-split maps: the split [mean, max] map (B, 8, h, w) -> (B, 4, h, w)."""
        return torch.sigmoid(phase_split.conv2d(pooled, self.conv))


class CBAM(nn.Module):
    def __init__(self, channels: int, reduction: int, kernel: int):
        super().__init__()
        self.channel = ChannelAttention(channels, reduction)
        self.spatial = SpatialAttention(kernel)
        cbam_inference.compile_kernel()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Without autograd (the planner's tick) the block is one numba kernel (cbam_inference.py): 310 -> 70 us
        # at batch 1. forward_torch is the definition, and what autograd differentiates.
        if cbam_inference.supports(x, self):
            return cbam_inference.cbam(x, self)
        return self.forward_torch(x)

    def forward_torch(self, x: torch.Tensor) -> torch.Tensor:
        return self.spatial(self.channel(x))

    def forward_split(self, x: torch.Tensor, relu_input: bool = False) -> torch.Tensor:
        """CBAM on phase-split maps (B, 4C, h, w): the numba kernels of cbam_fused.py on the CPU (1.2x a whole
        CQL-SAC update in float32, 1.25x under bfloat16), else the torch operations (forward_split_torch).
        ``relu_input``: CBAM(relu(x)), the ReLU before the block folded into the kernels."""
        if not cbam_fused.supports(x):
            return self.forward_split_torch(F.relu(x) if relu_input else x)
        view = phase_split.phases(x)                                            # (B, h, w, 4, C)
        b, h, w, q, c = view.shape

        def spatial_gate(pooled):                  # (B, N, 2), N in the split memory order -> (B, N)
            gate = self.spatial.gate_split(phase_split.unphases(pooled.view(b, h, w, q, 2)))
            return phase_split.phases(gate).reshape(b, h * w * q)

        y = cbam_fused.cbam(view.reshape(b, h * w * q, c), self.channel.gate, spatial_gate,
                            self.channel.parameters(), self.spatial.parameters(), relu_input)
        return phase_split.unphases(y.view(b, h, w, q, c))

    def forward_split_torch(self, x: torch.Tensor) -> torch.Tensor:
        return self.spatial.forward_split(self.channel.forward_split(x))


@dataclass(frozen=True)
class ActionFrame:
    """What turns a normalised action into a path on the maps: the velocity of one unit of action and the maps'
    cell size. Both come from the dataset (its action_scale and perception config)."""

    action_scale: tuple[float, float, float]    # m/s, m/s, rad/s per unit action
    cell_size_m: float

    @staticmethod
    def of(action_scale, perception: dict) -> "ActionFrame":
        """From an action_scale (3,) and a perception config dict (a dataset's or model file's meta)."""
        return ActionFrame(tuple(float(x) for x in action_scale), float(perception["cell_size_m"]))


class ActionPath(nn.Module):
    """The prepared maps (B, 3, n, n) sampled along the path of each action (B, K, 3) -> (B, K, out_dim).

    The action, in physical units, is held from the robot's pose (the map centre, heading +x) and the maps are
    read bilinearly at ``path_points`` times up to ``path_horizon_s``, on the centre line and ``path_half_width_m``
    to either side of it. The features are differentiable in the action (the actor's gradient sees them)."""

    def __init__(self, map_size: int, config: NetworkConfig, frame: ActionFrame):
        super().__init__()
        self.map_size, self.cell = map_size, float(frame.cell_size_m)
        self.register_buffer("scale", torch.tensor(frame.action_scale, dtype=torch.float32), persistent=False)
        times = config.path_horizon_s * torch.arange(1, config.path_points + 1) / config.path_points
        self.register_buffer("times", times.float(), persistent=False)
        w = config.path_half_width_m
        self.register_buffer("offsets", torch.tensor([-w, 0.0, w]), persistent=False)
        self.out_dim = MAP_CHANNELS * config.path_points * 3

    def points(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Body-frame x, y (B, K, P, 3) in metres of the path points of each action."""
        v = actions * self.scale
        vx, vy, wz = (v[..., i, None] for i in range(3))                    # (B, K, 1)
        theta = wz * self.times                                             # heading at each time (B, K, P)
        # Constant body velocity from the origin: x = vx S - vy C, y = vx C + vy S with S = sin(theta) / wz and
        # C = (1 - cos theta) / wz; their wz -> 0 limits (t, wz t^2 / 2) where turning is negligible. 1 - cos theta
        # is computed as 2 sin^2(theta / 2): the same number without the cancellation that costs float32 1 - cos
        # three digits at theta = 0.01 (the runtimes' last-bit differences in cos then moved the path visibly).
        small = wz.abs() < 1e-3
        safe = torch.where(small, torch.ones_like(wz), wz)
        s = torch.where(small, self.times.expand_as(theta), torch.sin(theta) / safe)
        c = torch.where(small, wz * self.times ** 2 / 2, 2 * torch.sin(theta / 2) ** 2 / safe)
        x, y = vx * s - vy * c, vx * c + vy * s
        # Points to either side of the heading: (x, y) + d (-sin theta, cos theta).
        d = self.offsets
        return (x[..., None] - d * torch.sin(theta)[..., None], y[..., None] + d * torch.cos(theta)[..., None])

    def forward(self, maps: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        b, k = actions.shape[:2]
        x, y = self.points(actions)
        # Cell (l, m) centres sit at x = (l - n/2 + 1/2) beta (perception/costmaps.py); grid_sample with
        # align_corners=True puts -1 and +1 on the first and last cell centres. Grid x is the column (y) axis.
        n = self.map_size
        to_grid = lambda u: (u / self.cell + n / 2 - 0.5) * (2.0 / (n - 1)) - 1.0
        grid = torch.stack([to_grid(y), to_grid(x)], dim=-1).reshape(b, k, -1, 2)
        sampled = F.grid_sample(maps, grid, mode="bilinear", padding_mode="border", align_corners=True)
        return sampled.permute(0, 2, 1, 3).reshape(b, k, self.out_dim)       # (B, C, K, P*3) -> (B, K, C*P*3)


class MapEncoder(nn.Module):
    """The exteroception branch: (B, 3, n, n) maps in [0, 100] -> (B, 900) features for n = 40."""

    def __init__(self, map_size: int, config: NetworkConfig, attention: bool):
        super().__init__()
        attend = (lambda c: CBAM(c, config.cbam_reduction, config.spatial_kernel)) if attention else (lambda c: nn.Identity())
        self.layers = nn.Sequential(
            nn.Conv2d(MAP_CHANNELS, 8, 3), nn.ReLU(), attend(8),
            nn.Conv2d(8, 8, 5), nn.ReLU(), attend(8),
            nn.Conv2d(8, 4, 5, padding=2), nn.ReLU(),
            nn.Conv2d(4, 4, 5, stride=2), nn.ReLU(),
            nn.Flatten(),
        )
        self.out_dim = conv_trunk_output_size(map_size)
        self.goal_relative, self.goal_contrast = config.goal_relative, float(config.goal_contrast)
        self.phase_split = True     # False: always the plain full-resolution path (the comparison in bench train)
        # Channels-last (NHWC) weights and activations: the CPU (oneDNN) kernels for these few-channel convolutions
        # run 2-4x faster in that layout, mostly in the backward pass; the maths and the flattened feature order are
        # unchanged (flatten follows the logical NCHW order). Measured: encoder forward+backward at batch 256 on 2
        # threads 382 -> 187 ms (`spot-vapor bench train`).
        self.to(memory_format=torch.channels_last)

    def prepare(self, maps: torch.Tensor) -> torch.Tensor:
        """The maps as the network reads them: / 100, and the goal channel relative to the robot's cell."""
        x = maps / MAP_SCALE
        if self.goal_relative:
            # The goal map relative to the robot's cell (n/2, n/2), scaled (NetworkConfig.goal_relative).
            c = x.shape[-1] // 2
            goal = (x[:, 2:3] - x[:, 2:3, c:c + 1, c:c + 1]) * self.goal_contrast
            x = torch.cat([x[:, :2], goal], dim=1)
        return x

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        # Large batches (training) run phase-split, small ones (the planner's batch of 1) at full resolution:
        # splitting costs a few fixed steps per layer that only pay off from about 64 maps (the same value either
        # way, to float32 rounding; test_learning). Odd map sizes cannot be split. The split answers oneDNN's
        # CPU kernels; on a GPU it is unmeasured, so there the trunk runs as defined.
        if (self.phase_split and maps.shape[0] >= SPLIT_MIN_BATCH and maps.shape[-1] % 2 == 0
                and maps.device.type == "cpu"):
            return self.forward_split(maps)
        return self.forward_reference(maps)

    def forward_reference(self, maps: torch.Tensor) -> torch.Tensor:
        """The trunk run layer by layer at full resolution: the definition forward_split must equal."""
        return self.layers(self.prepare(maps).contiguous(memory_format=torch.channels_last))

    def forward_split(self, maps: torch.Tensor) -> torch.Tensor:
        """The same trunk on phase-split maps (phase_split.py), about 1.25x faster for a whole CQL-SAC update at
        batch 256: its convolutions run on 12-32 channels instead of 3-8."""
        x = phase_split.split(self.prepare(maps))
        layers = list(self.layers)
        for i, layer in enumerate(layers):
            if isinstance(layer, nn.Conv2d):
                x = phase_split.conv2d(x, layer)
            elif isinstance(layer, CBAM):
                x = layer.forward_split(x, relu_input=i > 0 and isinstance(layers[i - 1], nn.ReLU))
            elif isinstance(layer, nn.ReLU) and i + 1 < len(layers) and isinstance(layers[i + 1], CBAM):
                continue                # folded into the CBAM kernels: a pass over the activations each way saved
            else:
                x = layer(x)            # ReLU, Identity, and Flatten after the stride-2 conv (full order again)
        return x


class StateEncoder(nn.Module):
    """s = [S_e, S_p] -> (B, out_dim) features. Without proprioception (ablation) the S_p branch is absent and
    S_p is ignored."""

    def __init__(self, map_size: int, config: NetworkConfig, variant: Variant):
        super().__init__()
        self.maps = MapEncoder(map_size, config, variant.attention)
        self.out_dim = self.maps.out_dim
        self.proprio = None
        if variant.proprio:
            self.proprio, width = linear_stack(PROPRIO_DIM, config.proprio_hidden)
            self.out_dim += width

    def forward(self, maps: torch.Tensor, prop: torch.Tensor) -> torch.Tensor:
        features = self.maps(maps)
        if self.proprio is not None:
            # S_p holds raw PCA variances (>= 0, unbounded): log1p keeps their scale O(1) for the first layer.
            features = torch.cat([features, self.proprio(torch.log1p(prop.clamp_min(0.0)))], dim=-1)
        return features


class QHead(nn.Module):
    """Q(s, a) from state features (B, F) and actions (B, K, 3) -> (B, K)."""

    def __init__(self, state_dim: int, config: NetworkConfig, path_dim: int = 0):
        super().__init__()
        self.action_branch, action_dim = linear_stack(ACTION_DIM + path_dim, config.action_hidden)
        first, *rest = config.head_hidden
        # First head layer on concat(state, action), split so the state part is computed once per state.
        self.first_state = nn.Linear(state_dim, first)
        self.first_action = nn.Linear(action_dim, first, bias=False)
        self.first_norm = nn.LayerNorm(first)
        self.rest, width = linear_stack(first, rest)
        self.out = nn.Linear(width, 1)

    def forward(self, state_features: torch.Tensor, actions: torch.Tensor,
                path: torch.Tensor | None = None) -> torch.Tensor:
        """path: (B, K, path_dim) ActionPath features, for a head built with path_dim > 0."""
        if path is not None:
            actions = torch.cat([actions, path], dim=-1)
        s = self.first_state(state_features)[:, None, :]               # (B, 1, H)
        a = self.first_action(self.action_branch(actions))             # (B, K, H)
        h = F.relu(self.first_norm(s + a))
        return self.out(self.rest(h)).squeeze(-1)                      # (B, K)


class TwinCritic(nn.Module):
    """Twin Q networks Q1, Q2 on one shared state encoder (as in image-based SAC: SAC-AE, DrQ). The encoder is
    trained by the critic loss only; the actor and IQL's value head read its features detached. Sharing it is
    what makes an update affordable on a CPU: one encoder pass with gradients per batch instead of one per
    network, and the planner encodes the state once per tick."""

    def __init__(self, map_size: int, config: NetworkConfig, variant: Variant, n_heads: int = 2,
                 frame: ActionFrame | None = None):
        super().__init__()
        self.encoder = StateEncoder(map_size, config, variant)
        self.path = None
        if config.action_path:
            if frame is None:
                raise ValueError("network.action_path needs the action frame (action_scale, cell size)")
            self.path = ActionPath(map_size, config, frame)
        path_dim = self.path.out_dim if self.path is not None else 0
        self.heads = nn.ModuleList(QHead(self.encoder.out_dim, config, path_dim) for _ in range(n_heads))

    @property
    def feature_dim(self) -> int:
        return self.encoder.out_dim

    def encode(self, maps: torch.Tensor, prop: torch.Tensor) -> torch.Tensor:
        return self.encoder(maps, prop)

    def q(self, features: torch.Tensor, actions: torch.Tensor, head: int, maps: torch.Tensor | None = None):
        """Q_head: features (B, F), actions (B, K, 3) -> (B, K); actions (B, 3) -> (B,). ``maps`` (B, 3, n, n),
        the encoded state's maps, are needed by a critic with an action path."""
        return self.q_all(features, actions, maps, heads=[head])[0]

    def q_all(self, features: torch.Tensor, actions: torch.Tensor, maps: torch.Tensor | None = None,
              heads=None) -> torch.Tensor:
        """Every head (or those listed) stacked: (n_heads, B, K) or (n_heads, B)."""
        single = actions.ndim == 2
        if single:
            actions = actions[:, None, :]
        path = None
        if self.path is not None:
            if maps is None:
                raise ValueError("this critic reads the maps along each action's path: pass the state's maps")
            path = self.path(self.encoder.maps.prepare(maps), actions)
        heads = range(len(self.heads)) if heads is None else heads
        q = torch.stack([self.heads[i](features, actions, path) for i in heads])
        return q[:, :, 0] if single else q


class ValueHead(nn.Module):
    """V(s) for IQL on state features, with a real hidden size (the official baseline's was 3)."""

    def __init__(self, feature_dim: int, hidden):
        super().__init__()
        self.body, width = linear_stack(feature_dim, hidden)
        self.out = nn.Linear(width, 1)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.out(self.body(features)).squeeze(-1)


class PolicyHead(nn.Module):
    """Tanh-squashed Gaussian policy pi(a|s) on state features (mean mu_theta, std sigma_theta, Sec. III.D);
    actions in [-1, 1]."""

    def __init__(self, feature_dim: int, config: NetworkConfig):
        super().__init__()
        self.body, width = linear_stack(feature_dim, config.head_hidden)
        self.mean = nn.Linear(width, ACTION_DIM)
        self.log_std = nn.Linear(width, ACTION_DIM)
        self.log_std_min, self.log_std_max = config.log_std_min, config.log_std_max

    def distribution(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Pre-tanh mean and log std, each (B, 3)."""
        h = self.body(features)
        log_std = self.log_std(h).clamp(self.log_std_min, self.log_std_max)
        return self.mean(h), log_std

    def sample(self, features: torch.Tensor, n: int, generator: torch.Generator | None = None):
        """n reparameterised samples per state: actions (B, n, 3) in (-1, 1) and their log-densities (B, n)."""
        mean, log_std = self.distribution(features)
        mean, log_std = mean[:, None, :], log_std[:, None, :]
        noise = torch.randn((features.shape[0], n, ACTION_DIM), generator=generator,
                            device=features.device, dtype=features.dtype)
        pre_tanh = mean + log_std.exp() * noise
        return torch.tanh(pre_tanh), tanh_gaussian_log_prob(pre_tanh, mean, log_std)

    def log_prob(self, features: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Log-density of given actions (B, 3) in [-1, 1] -> (B,)."""
        mean, log_std = self.distribution(features)
        clipped = actions.clamp(-1 + 1e-5, 1 - 1e-5)
        return tanh_gaussian_log_prob(torch.atanh(clipped), mean, log_std)

    def mean_action(self, features: torch.Tensor) -> torch.Tensor:
        """Deterministic action tanh(mu) (B, 3)."""
        return torch.tanh(self.distribution(features)[0])


class Actor(nn.Module):
    """A policy with its own state encoder (behaviour cloning has no critic to borrow features from)."""

    def __init__(self, map_size: int, config: NetworkConfig, variant: Variant):
        super().__init__()
        self.encoder = StateEncoder(map_size, config, variant)
        self.policy = PolicyHead(self.encoder.out_dim, config)

    def encode(self, maps, prop):
        return self.encoder(maps, prop)


def tanh_gaussian_log_prob(pre_tanh: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log pi(tanh(u)) with u ~ N(mean, std), summed over the action dimension (change of variables; the
    log(1 - tanh^2) term written in the numerically stable softplus form)."""
    gauss = -0.5 * ((pre_tanh - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    squash = 2.0 * (math.log(2.0) - pre_tanh - F.softplus(-2.0 * pre_tanh))
    return (gauss - squash).sum(dim=-1)
