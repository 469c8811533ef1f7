"""CBAM in a few passes over memory: numba kernels for the attention block's elementwise work, forward and backward.

Why: at batch 256 CBAM's work is elementwise and memory-bound. Written as torch operations (networks.CBAM), a block
reads and writes its (B, C, n, n) activations about 9 times forward and 20 times backward, and the two CBAM blocks
took about half of a CQL-SAC update (docs/learning.md, Speed). Here the forward reads x three times and writes y
once; the backward reads x and the incoming gradient a few times and writes the input gradient once. The two small
learned parts, the channel MLP on the pooled (B, C) descriptors and the spatial convolution on the pooled (B, 2)
maps per pixel, stay in torch and are differentiated by autograd (re-run in the backward pass).

The kernels see the activations as (B, N, C): N pixels of C channels, contiguous, in any pixel order (a channels-
last tensor, full resolution or phase-split, is one). The maths is CBAM's: channel gate g_c = sigmoid(MLP(mean_n x)
+ MLP(max_n x)), spatial gate g_s = sigmoid(conv([mean_c, max_c] of x g_c)), y = x g_c g_s. Where several values
tie for a maximum, the gradient goes to the first of them (torch's amax shares it among them); in the trunk the
ties are the zeros of a ReLU, whose gradient the ReLU discards either way. Under bfloat16 autocast the block is
computed in float32 (the activations cast on the way in): cheaper than the torch operations in bfloat16. The
trunk folds the ReLU before each block into the kernels (``relu_input``: they read max(x, 0) and mask the input
gradient), so the ReLU's output is never written: 1-3 % of an update on the AMD EPYC machines.
"""

from __future__ import annotations

import functools
import threading

import numba
import numpy as np
import torch
from numba import njit, prange


@njit(parallel=True, cache=True, nogil=True)
def _channel_pool(x, floor, avg, mx, arg):
    """Per image and channel: mean, max and argmax over the pixels (of max(x, floor): see cbam)."""
    b_count, n_count, c_count = x.shape
    for b in prange(b_count):
        for c in range(c_count):
            avg[b, c] = max(x[b, 0, c], floor)
            mx[b, c] = max(x[b, 0, c], floor)
            arg[b, c] = 0
        for n in range(1, n_count):
            for c in range(c_count):
                v = max(x[b, n, c], floor)
                avg[b, c] += v
                if v > mx[b, c]:
                    mx[b, c] = v
                    arg[b, c] = n
        for c in range(c_count):
            avg[b, c] /= n_count


@njit(parallel=True, cache=True, nogil=True)
def _pixel_pool(x, floor, gate_c, pooled, arg):
    """Per pixel: mean and max over the channels of x g_c (pooled[..., 0], [..., 1]) and the argmax channel."""
    b_count, n_count, c_count = x.shape
    for b in prange(b_count):
        for n in range(n_count):
            best = max(x[b, n, 0], floor) * gate_c[b, 0]
            total, k = best, 0
            for c in range(1, c_count):
                v = max(x[b, n, c], floor) * gate_c[b, c]
                total += v
                if v > best:
                    best, k = v, c
            pooled[b, n, 0] = total / c_count
            pooled[b, n, 1] = best
            arg[b, n] = k


@njit(parallel=True, cache=True, nogil=True)
def _apply_gates(x, floor, gate_c, gate_s, y):
    b_count, n_count, c_count = x.shape
    for b in prange(b_count):
        for n in range(n_count):
            g = gate_s[b, n]
            for c in range(c_count):
                y[b, n, c] = max(x[b, n, c], floor) * gate_c[b, c] * g


@njit(parallel=True, cache=True, nogil=True)
def _gate_gradients(grad_y, x, floor, gate_c, gate_s, grad_s, grad_c):
    """dL/dg_s[b, n] = sum_c dy x g_c and dL/dg_c[b, c] = sum_n dy x g_s (the product y = x g_c g_s only)."""
    b_count, n_count, c_count = x.shape
    for b in prange(b_count):
        for c in range(c_count):
            grad_c[b, c] = 0.0
        for n in range(n_count):
            g = gate_s[b, n]
            total = 0.0
            for c in range(c_count):
                p = grad_y[b, n, c] * max(x[b, n, c], floor)
                total += p * gate_c[b, c]
                grad_c[b, c] += p * g
            grad_s[b, n] = total


@njit(parallel=True, cache=True, nogil=True)
def _add_pool_gradient_to_gate(x, floor, grad_pooled, arg, grad_c):
    """dL/dg_c += the pixel pooling's share: sum_n x (dmean / C + [c = argmax] dmax)."""
    b_count, n_count, c_count = x.shape
    for b in prange(b_count):
        for n in range(n_count):
            d_mean = grad_pooled[b, n, 0] / c_count
            for c in range(c_count):
                grad_c[b, c] += max(x[b, n, c], floor) * d_mean
            k = arg[b, n]
            grad_c[b, k] += max(x[b, n, k], floor) * grad_pooled[b, n, 1]


@njit(parallel=True, cache=True, nogil=True)
def _input_gradient(grad_y, x, floor, gate_c, gate_s, grad_pooled, arg_pixel, grad_avg, grad_max, arg_channel,
                    grad_x):
    """dL/dx: through the gates, the pixel pooling and the channel pooling, in one pass; with a ReLU folded in
    (floor 0), through it too: zero where x <= 0."""
    b_count, n_count, c_count = grad_y.shape
    for b in prange(b_count):
        for n in range(n_count):
            g = gate_s[b, n]
            d_mean = grad_pooled[b, n, 0] / c_count
            for c in range(c_count):
                grad_x[b, n, c] = gate_c[b, c] * (grad_y[b, n, c] * g + d_mean) + grad_avg[b, c] / n_count
            k = arg_pixel[b, n]
            grad_x[b, n, k] += gate_c[b, k] * grad_pooled[b, n, 1]
        for c in range(c_count):
            grad_x[b, arg_channel[b, c], c] += grad_max[b, c]
        if floor == 0.0:
            for n in range(n_count):
                for c in range(c_count):
                    if not x[b, n, c] > 0.0:
                        grad_x[b, n, c] = 0.0


def _array(t: torch.Tensor) -> np.ndarray:
    return t.detach().contiguous().numpy()


# Parallel kernels one at a time: numba's workqueue layer aborts on concurrent launches, and CBAM blocks called
# from two threads would only compete for the same cores.
_KERNELS = threading.Lock()


def _grad(output, inputs, params, grad_output) -> list:
    """d output / d (inputs + params) against grad_output; None for parameters that do not require gradients."""
    wanted = [p for p in params if p.requires_grad]
    grads = iter(torch.autograd.grad(output, inputs + wanted, grad_output))
    in_grads = [next(grads) for _ in inputs]
    return in_grads + [next(grads) if p.requires_grad else None for p in params]


def _match_threads():
    """Use as many numba threads as torch does (`train --threads 1` beside another run must stay on one core)."""
    numba.set_num_threads(max(1, min(torch.get_num_threads(), numba.config.NUMBA_NUM_THREADS)))


class _FusedCBAM(torch.autograd.Function):
    """y (B, N, C) from x (B, N, C). ``channel_gate(avg, max)`` (B, C), (B, C) -> (B, C) and ``spatial_gate(pooled)``
    (B, N, 2) -> (B, N) are the learned parts; ``params`` their parameters, the first ``n_channel`` the channel
    gate's."""

    @staticmethod
    @torch.autocast("cpu", enabled=False)          # the gates in float32 like the kernels, under bfloat16 too
    def forward(ctx, x_t, channel_gate, spatial_gate, relu_input, n_channel, *params):
        with _KERNELS:
            return _FusedCBAM._forward(ctx, x_t, channel_gate, spatial_gate, relu_input, n_channel, params)

    @staticmethod
    def _forward(ctx, x_t, channel_gate, spatial_gate, relu_input, n_channel, params):
        _match_threads()
        x = _array(x_t)
        b, n, c = x.shape
        # Every kernel reads max(x, floor): floor 0 is the ReLU before the block, folded in; -inf reads x as it is.
        floor = x.dtype.type(0.0 if relu_input else -np.inf)
        avg, mx, arg_c = np.empty((b, c), x.dtype), np.empty((b, c), x.dtype), np.empty((b, c), np.int64)
        _channel_pool(x, floor, avg, mx, arg_c)
        avg_t, max_t = torch.from_numpy(avg), torch.from_numpy(mx)
        gate_c = channel_gate(avg_t, max_t).contiguous()
        g_c = _array(gate_c)
        pooled, arg_s = np.empty((b, n, 2), x.dtype), np.empty((b, n), np.int64)
        _pixel_pool(x, floor, g_c, pooled, arg_s)
        pooled_t = torch.from_numpy(pooled)
        gate_s = spatial_gate(pooled_t).contiguous()
        y = np.empty_like(x)
        _apply_gates(x, floor, g_c, _array(gate_s), y)
        ctx.save_for_backward(x_t, avg_t, max_t, pooled_t, gate_c, gate_s, torch.from_numpy(arg_c),
                              torch.from_numpy(arg_s))
        ctx.gates, ctx.floor = (channel_gate, spatial_gate), floor
        ctx.params = (list(params[:n_channel]), list(params[n_channel:]))
        return torch.from_numpy(y)

    @staticmethod
    @torch.autocast("cpu", enabled=False)
    def backward(ctx, grad_y_t):
        with _KERNELS:
            return _FusedCBAM._backward(ctx, grad_y_t)

    @staticmethod
    def _backward(ctx, grad_y_t):
        _match_threads()
        x_t, avg_t, max_t, pooled_t, gate_c, gate_s, arg_c, arg_s = ctx.saved_tensors
        channel_gate, spatial_gate = ctx.gates
        channel_params, spatial_params = ctx.params
        x, grad_y, g_c, g_s, arg_pixel = (_array(t) for t in (x_t, grad_y_t, gate_c, gate_s, arg_s))
        b, n, c = x.shape
        grad_s, grad_c = np.empty((b, n), x.dtype), np.empty((b, c), x.dtype)
        floor = ctx.floor
        _gate_gradients(grad_y, x, floor, g_c, g_s, grad_s, grad_c)
        with torch.enable_grad():                  # the spatial gate, re-run to differentiate it
            pooled_leaf = pooled_t.detach().requires_grad_(True)
            grads = _grad(spatial_gate(pooled_leaf), [pooled_leaf], spatial_params, torch.from_numpy(grad_s))
        grad_pooled, grad_spatial = _array(grads[0]), grads[1:]
        _add_pool_gradient_to_gate(x, floor, grad_pooled, arg_pixel, grad_c)
        with torch.enable_grad():                  # the channel gate, likewise
            avg_leaf, max_leaf = avg_t.detach().requires_grad_(True), max_t.detach().requires_grad_(True)
            grads = _grad(channel_gate(avg_leaf, max_leaf), [avg_leaf, max_leaf], channel_params,
                          torch.from_numpy(grad_c))
        grad_avg, grad_max, grad_channel = _array(grads[0]), _array(grads[1]), grads[2:]
        grad_x = np.empty_like(x)
        _input_gradient(grad_y, x, floor, g_c, g_s, grad_pooled, arg_pixel, grad_avg, grad_max, _array(arg_c),
                        grad_x)
        return (torch.from_numpy(grad_x), None, None, None, None, *grad_channel, *grad_spatial)


def cbam(x: torch.Tensor, channel_gate, spatial_gate, channel_params, spatial_params,
         relu_input: bool = False) -> torch.Tensor:
    """CBAM on activations (B, N, C) (see the module docstring); returns y (B, N, C), float32 for bfloat16 x (the
    kernels compute in float32; under autocast the next layer casts back). ``relu_input``: x is the output of the
    convolution before the block and the ReLU between them is folded in, CBAM(relu(x)) with relu(x) never
    materialised (a pass over the activations each way that the torch ReLU would take)."""
    channel_params, spatial_params = list(channel_params), list(spatial_params)
    if x.dtype == torch.bfloat16:
        x = x.float()
    return _FusedCBAM.apply(x, channel_gate, spatial_gate, relu_input, len(channel_params), *channel_params,
                            *spatial_params)


@functools.lru_cache(maxsize=None)
def _threads_share_torchs_pool() -> bool:
    """Whether numba runs its parallel loops on the OpenMP runtime (the layer it picks here, as torch's threads do).
    Only then are the kernels faster than the torch operations: with numba's own workqueue threads the two pools
    fight over the cores (a whole update 290 -> 323 ms, against 283 -> 224 ms on OpenMP)."""
    probe = np.zeros((1, 1, 1), np.float32)
    _channel_pool(probe, np.float32(0), np.empty((1, 1), np.float32), np.empty((1, 1), np.float32),
                  np.empty((1, 1), np.int64))
    return numba.threading_layer() == "omp"


def supports(x: torch.Tensor) -> bool:
    """The kernels run CPU tensors of float32 and float64, and bfloat16 ones (autocast) computed in float32, where
    numba's threads are OpenMP's."""
    return (x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64, torch.bfloat16)
            and _threads_share_torchs_pool())
