"""CBAM without autograd, the whole block in one numba kernel: the planner's batch of one.

Why: in a control tick the encoder sees one state. There a CBAM block (networks.CBAM) is some 20 small torch
operations - two poolings, the channel MLP called twice, a sigmoid, the 2 -> 1 channel 7 x 7 convolution,
products - and each costs its dispatch more than its arithmetic: 220-330 us per block on one
thread of an AVX2 AMD EPYC, about half of the encoder's 1.2 ms. This kernel does the same in one pass per stage and
runs in a few tens of microseconds. Training keeps the autograd paths (networks.CBAM, cbam_fused.py).

The maths is CBAM's (Woo et al. 2018) as networks.CBAM defines it, on channels-last activations (B, H, W, C):
  channel gate  g_c = sigmoid(MLP(mean_hw x) + MLP(max_hw x)),  MLP(v) = W2 relu(W1 v + b1) + b2
  spatial gate  g_s = sigmoid(conv_kxk([mean_c, max_c] of x g_c) + b), zero padding k // 2
  output        y = x g_c g_s
in float32, the poolings and the channel MLP summed in float64 (the torch operations sum in float32 in their own
order: the two agree to about 1e-6 relative, tested).
"""

from __future__ import annotations

import math
import weakref

import numpy as np
import torch
from numba import njit


@njit(cache=True, nogil=True)
def _cbam(x, w1, b1, w2, b2, conv_w, conv_b, y):
    """x, y (B, H, W, C) float32; w1 (Hd, C), b1 (Hd,), w2 (C, Hd), b2 (C,); conv_w (2, k, k), conv_b (1,)."""
    b_count, h_count, w_count, c_count = x.shape
    hidden = w1.shape[0]
    k = conv_w.shape[1]
    pad = k // 2
    n = h_count * w_count
    gate_c = np.empty(c_count, np.float32)
    pooled = np.zeros((2, h_count + 2 * pad, w_count + 2 * pad), np.float32)    # zero border = the conv's padding
    for b in range(b_count):
        # Channel gate: mean and max over the pixels, the shared MLP on each, summed, sigmoid.
        total = np.zeros(c_count)
        peak = np.empty(c_count, np.float32)
        for c in range(c_count):
            peak[c] = x[b, 0, 0, c]
        for i in range(h_count):
            for j in range(w_count):
                for c in range(c_count):
                    v = x[b, i, j, c]
                    total[c] += v
                    if v > peak[c]:
                        peak[c] = v
        logits = np.zeros(c_count)
        for descriptor in range(2):
            h = np.empty(hidden)
            for r in range(hidden):
                s = np.float64(b1[r])
                for c in range(c_count):
                    s += w1[r, c] * (np.float32(total[c] / n) if descriptor == 0 else peak[c])
                h[r] = max(s, 0.0)
            for c in range(c_count):
                s = np.float64(b2[c])
                for r in range(hidden):
                    s += w2[c, r] * h[r]
                logits[c] += s
        for c in range(c_count):
            gate_c[c] = np.float32(1.0 / (1.0 + math.exp(-logits[c])))
        # Spatial gate: mean and max over the channels of x g_c per pixel, the k x k convolution, sigmoid.
        for i in range(h_count):
            for j in range(w_count):
                v = x[b, i, j, 0] * gate_c[0]
                s, best = np.float64(v), v
                for c in range(1, c_count):
                    v = x[b, i, j, c] * gate_c[c]
                    s += v
                    if v > best:
                        best = v
                pooled[0, i + pad, j + pad] = np.float32(s / c_count)
                pooled[1, i + pad, j + pad] = best
        # The convolution as k x k x 2 shifted planes added to the output plane: the inner loop runs along a
        # row (vectorised), not along one pixel's 2 k^2 terms (a serial chain of adds, 4x slower).
        logit_s = np.full((h_count, w_count), conv_b[0])
        for ch in range(2):
            for u in range(k):
                for v_ in range(k):
                    weight = conv_w[ch, u, v_]
                    for i in range(h_count):
                        for j in range(w_count):
                            logit_s[i, j] += weight * pooled[ch, i + u, j + v_]
        for i in range(h_count):
            for j in range(w_count):
                g = np.float32(1.0 / (1.0 + math.exp(-logit_s[i, j])))
                for c in range(c_count):
                    y[b, i, j, c] = x[b, i, j, c] * gate_c[c] * g


def _weights(block) -> tuple:
    """The block's parameters as float32 numpy views (w1, b1, w2, b2, conv_w (2, k, k), conv_b (1,)), made once per
    block: views share the tensors' memory, so in-place updates (an optimizer step, load_state_dict) show through;
    they are made again when a parameter is a new tensor (the cache is keyed on the data pointers)."""
    first, _, second = block.channel.mlp
    conv = block.spatial.conv
    params = (first.weight, first.bias, second.weight, second.bias, conv.weight, conv.bias)
    key = tuple(p.data_ptr() for p in params)
    cached = _VIEWS.get(block)
    if cached is None or cached[0] != key:
        views = tuple(p.detach().numpy() for p in params)
        cached = _VIEWS[block] = (key, views[:4] + (views[4][0], views[5]))
    return cached[1]


_VIEWS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def supports(x: torch.Tensor, block) -> bool:
    """CPU float32 activations with no gradient wanted, and a block of float32 parameters (a CBAM of networks.py
    with ReLU between its two MLP layers). Never while torch traces the network (the ONNX export,
    models/onnx_export.py, traces it): a numba kernel is no graph operation, the torch operations are."""
    if torch.jit.is_tracing():
        return False
    return (not torch.is_grad_enabled() and x.device.type == "cpu" and x.dtype == torch.float32 and x.ndim == 4
            and block.spatial.conv.weight.dtype == torch.float32 and block.spatial.conv.weight.device.type == "cpu")


def cbam(x: torch.Tensor, block) -> torch.Tensor:
    """networks.CBAM ``block`` on x (B, C, H, W) without autograd; returns y (B, C, H, W) in channels-last memory."""
    nhwc = x.permute(0, 2, 3, 1)
    if not nhwc.is_contiguous():
        nhwc = nhwc.contiguous()
    out = torch.empty_like(nhwc)
    _cbam(nhwc.numpy(), *_weights(block), out.numpy())
    return out.permute(0, 3, 1, 2)


def compile_kernel() -> None:
    """Compile the kernel now, for both layouts a block's convolution weight comes in (plain, and channels-last as
    MapEncoder keeps it: a strided view), so the first control tick does not wait on it (about a second once,
    milliseconds from numba's disk cache; nothing once compiled in this process)."""
    if _COMPILED:
        return
    x = np.zeros((1, 2, 2, 2), np.float32)
    plain = np.zeros((2, 2, 2), np.float32)
    strided = np.zeros((2, 2, 2), np.float32).transpose(0, 2, 1)       # not contiguous, as numba types it
    for conv_w in (plain, strided):
        _cbam(x, np.zeros((1, 2), np.float32), np.zeros(1, np.float32), np.zeros((2, 1), np.float32),
              np.zeros(2, np.float32), conv_w, np.zeros(1, np.float32), np.empty_like(x))
    _COMPILED.append(True)


_COMPILED: list = []
