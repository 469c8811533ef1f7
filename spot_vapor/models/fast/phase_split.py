"""Phase-split convolution: the same convolution, run at half the resolution on four times the channels.

Why: the conv trunk's layers have 3-8 channels, and oneDNN's CPU kernels use a fraction of a vector register on
so few channels (about 9 GMAC/s per core, docs/learning.md). Splitting every map into its four 2 x 2 phases
("space to depth", ``F.pixel_unshuffle``) turns a C-channel n x n map into a 4C-channel n/2 x n/2 one, and a
k x k convolution into an exactly equivalent convolution on the split maps with a smaller kernel and four times
the channels on each side (the coarse weight below). That costs 1.4-2x the multiply-adds but runs 3-4x faster per
multiply-add: the trunk's convolutions, forward and backward, about 1.8x faster at batch 256 in float32.

Layout: a split tensor (B, 4C, n/2, n/2), channels-last, holds fine pixel (2I + a, 2J + b) of channel c at coarse
pixel (I, J), channel q C + c with phase q = 2a + b (phase-major). In memory each coarse pixel then holds its four
phases one after the other, each with all C channels, so the per-phase and per-channel operations of CBAM are
contiguous C-wide loops as they are at full resolution (``phases``). Everything here is plain autograd: the coarse
weight is gathered from the fine weight on every call, so gradients flow to the original parameters and the
model files keep the paper network's weights.
"""

from __future__ import annotations

from functools import lru_cache

import torch
import torch.nn.functional as F

PHASES = 4          # 2 x 2


@lru_cache(maxsize=None)
def _axis_plan(k: int, padding: int, stride: int) -> tuple[int, int, tuple]:
    """Along one axis: the coarse kernel size, the coarse padding, and for every (output phase q, input phase r,
    coarse tap d) the fine tap t it takes (or -1 for none).

    Stride 1: fine output o = 2 O + q reads fine input o + t - padding = 2 (O + d) + r. Stride 2: the fine output
    is already at the coarse resolution (one output phase, q = 0) and reads 2 O + t - padding."""
    out_phases = 2 if stride == 1 else 1
    taps = []
    for q in range(out_phases):
        for t in range(k):
            fine = (q if stride == 1 else 0) + t - padding
            taps.append((q, fine % 2, fine // 2, t))
    d_min = min(d for _, _, d, _ in taps)
    d_max = max(d for _, _, d, _ in taps)
    size = d_max - d_min + 1
    table = [[[-1] * size for _ in range(2)] for _ in range(out_phases)]
    for q, r, d, t in taps:
        table[q][r][d - d_min] = t
    return size, -d_min, tuple(tuple(tuple(row) for row in per_q) for per_q in table)


@lru_cache(maxsize=None)
def _gather_index(k: int, padding: int, stride: int) -> tuple[torch.Tensor, int, int, int]:
    """Index into the fine kernel flattened with a trailing zero (k * k taps + 1) that builds the coarse kernel
    (output phase q, input phase r, K, K); and K, the coarse padding, the number of output phases."""
    size, pad, table = _axis_plan(k, padding, stride)
    out_axis = len(table)
    zero = k * k
    index = torch.full((out_axis, out_axis, 2, 2, size, size), zero, dtype=torch.long)
    for qy in range(out_axis):
        for qx in range(out_axis):
            for ry in range(2):
                for rx in range(2):
                    for dy in range(size):
                        for dx in range(size):
                            ty, tx = table[qy][ry][dy], table[qx][rx][dx]
                            if ty >= 0 and tx >= 0:
                                index[qy, qx, ry, rx, dy, dx] = ty * k + tx
    return index.reshape(out_axis * out_axis, PHASES, size, size), size, pad, out_axis * out_axis


def coarse_weight(weight: torch.Tensor, padding: int, stride: int) -> tuple[torch.Tensor, int]:
    """The fine weight (C_out, C_in, k, k) as the weight of the equivalent convolution on split maps:
    (q C_out, 4 C_in, K, K) in the phase-major channel order, q = 4 output phases for stride 1 and 1 for stride 2;
    and its padding."""
    c_out, c_in, k, k2 = weight.shape
    if k != k2 or stride not in (1, 2):
        raise ValueError(f"phase split needs square kernels and stride 1 or 2, got {tuple(weight.shape)}, {stride}")
    index, size, pad, q = _gather_index(k, padding, stride)
    index = index.to(weight.device)
    flat = torch.cat([weight.reshape(c_out, c_in, k * k), weight.new_zeros(c_out, c_in, 1)], dim=2)
    # (C_out, C_in, q * 4 * K * K) -> (q, C_out, 4, C_in, K, K): output channel q C_out + c, input r C_in + c.
    w = flat[:, :, index.reshape(-1)].reshape(c_out, c_in, q, PHASES, size, size)
    w = w.permute(2, 0, 3, 1, 4, 5).reshape(q * c_out, PHASES * c_in, size, size)
    return w.contiguous(memory_format=torch.channels_last), pad


def conv2d(split: torch.Tensor, conv: torch.nn.Conv2d) -> torch.Tensor:
    """``conv`` applied to split maps (B, 4 C_in, h, w): split output (B, 4 C_out, h', w') for stride 1, plain
    output (B, C_out, h', w') for stride 2 (already at the coarse resolution)."""
    (padding, pad_w), (stride, stride_w) = conv.padding, conv.stride
    if padding != pad_w or stride != stride_w or conv.groups != 1 or conv.dilation != (1, 1):
        raise ValueError(f"phase split does not handle {conv}")
    weight, pad = coarse_weight(conv.weight, padding, stride)
    k, size, coarse = conv.kernel_size[0], 2 * split.shape[-1], split.shape[-1] + 2 * pad - weight.shape[-1] + 1
    fine = (size + 2 * padding - k) // stride + 1
    if fine != (2 * coarse if stride == 1 else coarse):
        raise ValueError(f"phase split cannot run {conv} on {size} x {size} maps: "
                         "the split output would not tile the fine one")
    bias = conv.bias
    if bias is not None and stride == 1:
        bias = bias.repeat(PHASES)
    return F.conv2d(split, weight, bias, padding=pad)


def split(x: torch.Tensor) -> torch.Tensor:
    """(B, C, n, n) -> (B, 4C, n/2, n/2), phase-major, channels-last; n must be even."""
    b, c, n, m = x.shape
    if n % 2 or m % 2:
        raise ValueError(f"phase split needs even map sizes, got {(n, m)}")
    channel_major = F.pixel_unshuffle(x, 2).view(b, c, PHASES, n // 2, m // 2)      # channel 4c + q
    return channel_major.transpose(1, 2).reshape(b, PHASES * c, n // 2, m // 2).contiguous(
        memory_format=torch.channels_last)


def phases(split_maps: torch.Tensor) -> torch.Tensor:
    """A channels-last split tensor (B, 4C, h, w) as the view (B, h, w, 4, C) of its memory."""
    b, c4, h, w = split_maps.shape
    return split_maps.permute(0, 2, 3, 1).view(b, h, w, PHASES, c4 // PHASES)


def unphases(view: torch.Tensor) -> torch.Tensor:
    """The inverse of ``phases``: (B, h, w, 4, C) contiguous -> the split tensor (B, 4C, h, w), channels-last."""
    b, h, w, q, c = view.shape
    return view.reshape(b, h, w, q * c).permute(0, 3, 1, 2)
