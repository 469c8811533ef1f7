"""Offline RL: CQL's conservatism, IQL / BC recovering the data's best action, exact resume, clear errors for bad
checkpoints, the vapor scorer encoding the state once, and a `spot-vapor train` smoke run. Tiny networks and maps,
one torch thread, so the whole file stays well under a minute or two on a shared 2-core machine."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from spot_vapor.config import ConfigError
from spot_vapor.models.fast import cbam_fused
from spot_vapor.models.fast import cbam_inference
from spot_vapor.models.fast import phase_split
from spot_vapor.models.checkpoint import CheckpointError, load_checkpoint
from spot_vapor.config.learning import LearningConfig, NetworkConfig, TrainConfig
from spot_vapor.datasets.dataset import DATASET_FORMAT, Batch, OfflineDataset, save_dataset
from spot_vapor.models.model_file import load_model_file
from spot_vapor.models.networks import CBAM, SPLIT_MIN_BATCH, TwinCritic, Variant, conv_trunk_output_size
from spot_vapor.training import trainer
from spot_vapor.training.trainer import PrecisionWarning, make_algorithm, train

torch.set_num_threads(1)

N = 14                                        # smallest map the conv trunk takes: 4 * 2 * 2 = 16 features
# The paper's networks (Fig. 4: the raw goal map, the action branch on (vx, vy, wz) alone), which these tests are
# written for; the shipped recipe (NetworkConfig's defaults) adds goal_relative and action_path on top.
PAPER_NET = NetworkConfig(goal_relative=False, action_path=False)
TINY_NET = dataclasses.replace(PAPER_NET, proprio_hidden=(16, 16), action_hidden=(16, 16), head_hidden=(64, 64))
BEST = np.array([0.6, -0.3, 0.2], dtype=np.float32)
ACTION_SCALE = np.array([1.0, 0.5, 0.8], dtype=np.float32)


def tiny_learning(**overrides) -> LearningConfig:
    learning = LearningConfig(batch_size=64, network=TINY_NET,
                              train=TrainConfig(updates=6, checkpoint_every=3, log_every=2, threads=1))
    for key, value in overrides.items():
        setattr(learning, key, value)
    return learning


class ToyDataset:
    """In-memory stand-in with OfflineDataset's sampling interface. Random maps (the state carries no information),
    actions from ``behaviour(rng, B)``, reward -||a - BEST||^2, every transition terminal (a one-step bandit, so
    Q(s, a) = r(a) and the best action is known)."""

    def __init__(self, behaviour, terminal: bool = True):
        self.behaviour, self.terminal = behaviour, terminal
        self.map_size = N
        self.action_scale = ACTION_SCALE
        self.meta = {"format": DATASET_FORMAT, "perception": {"map_size": N, "cell_size_m": 0.25, "goal_weight": 100.0},
                     "stability_model": None, "action_scale": ACTION_SCALE.tolist()}

    def sample(self, batch_size: int, rng: np.random.Generator, mirror: bool = False,
               terminal_fraction: float = 0.0, terminal_kind: str = "any") -> Batch:
        # mirror (the trainer's left-right augmentation) is ignored: the toy's best action is not symmetric
        a = np.clip(self.behaviour(rng, batch_size), -1, 1).astype(np.float32)
        r = -((a - BEST) ** 2).sum(axis=1).astype(np.float32)
        maps = torch.from_numpy(rng.uniform(0, 100, (batch_size, 3, N, N)).astype(np.float32))
        prop = torch.from_numpy(rng.uniform(0, 1, (batch_size, 2)).astype(np.float32))
        done = torch.full((batch_size,), 1.0 if self.terminal else 0.0)
        return Batch(maps, prop, torch.from_numpy(a), torch.from_numpy(r), maps, prop, done)


def uniform_actions(rng, b):
    return rng.uniform(-1, 1, (b, 3))


def narrow_actions(rng, b):                  # the data only ever shows actions close to one point
    return np.array([0.2, 0.0, 0.0]) + 0.05 * rng.standard_normal((b, 3))


def run_updates(algo, dataset, updates, seed=0):
    rng = np.random.default_rng(seed)
    metrics = {}
    for _ in range(updates):
        metrics = algo.update(dataset.sample(64, rng))
    return metrics


def test_conv_trunk_gives_900_features_for_40x40_maps():
    assert conv_trunk_output_size(40) == 900
    critic = TwinCritic(40, PAPER_NET, Variant())
    with torch.no_grad():
        f = critic.encode(torch.zeros(2, 3, 40, 40), torch.zeros(2, 2))
    assert f.shape == (2, 900 + 128)
    assert TwinCritic(40, PAPER_NET, Variant(proprio=False)).feature_dim == 900
    # the no-attention ablation really removes the CBAM blocks
    no_att = TwinCritic(40, PAPER_NET, Variant(attention=False))
    assert sum(p.numel() for p in no_att.parameters()) < sum(p.numel() for p in critic.parameters())


@pytest.mark.parametrize("kernel, padding, stride", [(3, 0, 1), (5, 0, 1), (5, 2, 1), (7, 3, 1), (5, 0, 2),
                                                     (3, 1, 1), (7, 0, 1), (3, 0, 2)])
def test_a_phase_split_convolution_is_the_convolution_it_splits(kernel, padding, stride):
    g = torch.Generator().manual_seed(kernel * 10 + padding + stride)
    conv = torch.nn.Conv2d(3, 5, kernel, padding=padding, stride=stride).double()
    x = torch.randn(2, 3, 16, 16, generator=g, dtype=torch.float64)
    out = phase_split.conv2d(phase_split.split(x), conv)
    want = conv(x)
    if stride == 1:
        want = phase_split.split(want)
    assert out.shape == want.shape
    assert torch.allclose(out, want, atol=1e-12)


def test_phase_split_refuses_what_it_cannot_split():
    with pytest.raises(ValueError, match="even map sizes"):
        phase_split.split(torch.zeros(1, 3, 15, 15))
    for conv in (torch.nn.Conv2d(3, 4, 4), torch.nn.Conv2d(3, 4, 3, padding=1, stride=2)):
        with pytest.raises(ValueError, match="cannot run Conv2d"):    # an odd output size; uneven padding
            phase_split.conv2d(phase_split.split(torch.zeros(1, 3, 16, 16)), conv)


@pytest.mark.parametrize("variant", [Variant(), Variant(attention=False)], ids=["cbam", "no-attention"])
def test_the_trunk_runs_phase_split_on_training_batches_with_the_same_features_and_gradients(variant, monkeypatch):
    torch.manual_seed(0)
    encoder = TwinCritic(40, PAPER_NET, variant).encoder.maps.double()
    maps = torch.rand(SPLIT_MIN_BATCH, 3, 40, 40, dtype=torch.float64) * 100
    calls, split_path = [], type(encoder).forward_split

    def counted(self, m):
        calls.append(len(m))
        return split_path(self, m)

    monkeypatch.setattr(type(encoder), "forward_split", counted)
    fast, reference = encoder(maps), encoder.forward_reference(maps)
    assert calls == [SPLIT_MIN_BATCH]                   # the training batch took the split path...
    encoder(maps[:1])
    assert calls == [SPLIT_MIN_BATCH]                   # ...the planner's batch of one did not
    encoder.phase_split = False
    encoder(maps)
    assert calls == [SPLIT_MIN_BATCH]                   # nor a batch with the split switched off (bench train)
    assert torch.allclose(fast, reference, rtol=0, atol=1e-12)
    params = list(encoder.parameters())
    weights = torch.rand(fast.shape, dtype=torch.float64)
    for g_fast, g_ref in zip(torch.autograd.grad((fast * weights).sum(), params),
                             torch.autograd.grad((reference * weights).sum(), params)):
        assert torch.allclose(g_fast, g_ref, rtol=1e-9, atol=1e-12)


def test_the_fused_cbam_kernels_compute_cbam_and_its_gradients():
    assert cbam_fused.supports(torch.zeros(1, 8, 2, 2))      # on this machine's numba (OpenMP threads) they run
    torch.manual_seed(1)
    block = CBAM(8, 2, 7).double()
    # ReLU'd activations, as in the trunk: exact zeros, which tie for the maxima
    x = torch.relu(torch.randn(6, 32, 9, 9, dtype=torch.float64)).contiguous(memory_format=torch.channels_last)
    x.requires_grad_(True)
    fused, reference = block.forward_split(x), block.forward_split_torch(x)
    assert torch.allclose(fused, reference, rtol=0, atol=1e-13)
    weights = torch.rand(fused.shape, dtype=torch.float64)
    inputs = [x] + list(block.parameters())
    g_fused = torch.autograd.grad((fused * weights).sum(), inputs)
    g_reference = torch.autograd.grad((reference * weights).sum(), inputs)
    # dL/dx where x > 0 (at the zeros the ties share the gradient differently, and the ReLU before drops it)
    assert torch.allclose(g_fused[0] * (x > 0), g_reference[0] * (x > 0), rtol=0, atol=1e-12)
    for a, b in zip(g_fused[1:], g_reference[1:]):
        assert torch.allclose(a, b, rtol=1e-10, atol=1e-12)
    with torch.autocast("cpu", dtype=torch.bfloat16):        # under autocast: computed in float32 from bfloat16
        block, x32 = block.float(), x.detach().float()
        fast = block.forward_split(x32.bfloat16())
        assert fast.dtype == torch.float32
        assert torch.allclose(fast, block.forward_split_torch(x32), rtol=0.02, atol=0.02)


def test_the_fused_cbam_folds_in_the_relu_before_it():
    """relu_input: the block computes CBAM(relu(z)) from the convolution's output z, forward and backward, without
    the ReLU's own pass (how the trunk calls it)."""
    torch.manual_seed(4)
    block = CBAM(8, 2, 7).double()
    z = torch.randn(5, 32, 9, 9, dtype=torch.float64).contiguous(memory_format=torch.channels_last)
    z.requires_grad_(True)
    fused, reference = block.forward_split(z, relu_input=True), block.forward_split_torch(torch.relu(z))
    assert torch.allclose(fused, reference, rtol=0, atol=1e-13)
    weights = torch.rand(fused.shape, dtype=torch.float64)
    inputs = [z] + list(block.parameters())
    for a, b in zip(torch.autograd.grad((fused * weights).sum(), inputs),
                    torch.autograd.grad((reference * weights).sum(), inputs)):
        assert torch.allclose(a, b, rtol=1e-10, atol=1e-12)


def test_the_fused_cbam_backward_leaves_frozen_parameters_alone():
    block = CBAM(8, 2, 7)
    block.spatial.conv.requires_grad_(False)
    x = torch.relu(torch.randn(4, 32, 5, 5)).contiguous(memory_format=torch.channels_last).requires_grad_(True)
    block.forward_split(x).sum().backward()
    assert block.spatial.conv.weight.grad is None and block.channel.mlp[0].weight.grad is not None
    assert x.grad is not None and x.grad.shape == x.shape


@pytest.mark.parametrize("channels, reduction, kernel, size, batch", [(8, 2, 7, 38, 1), (8, 2, 7, 34, 3),
                                                                     (6, 3, 3, 9, 2), (4, 1, 5, 11, 1)])
def test_cbam_without_autograd_is_one_kernel_computing_the_same_block(channels, reduction, kernel, size, batch,
                                                                      monkeypatch):
    """The planner's tick (no autograd): CBAM runs as the cbam_inference kernel, and gives what the torch
    operations give, in float32, for channels-last and plain activations; with autograd it stays torch."""
    torch.manual_seed(2)
    block = CBAM(channels, reduction, kernel).to(memory_format=torch.channels_last)
    calls = []
    kernel_cbam = cbam_inference.cbam
    monkeypatch.setattr(cbam_inference, "cbam", lambda x, b: calls.append(x.shape) or kernel_cbam(x, b))
    x = torch.relu(torch.randn(batch, channels, size, size))
    for layout in (torch.channels_last, torch.contiguous_format):
        x = x.contiguous(memory_format=layout)
        with torch.inference_mode():
            fast, reference = block(x), block.forward_torch(x)
        assert fast.shape == reference.shape and fast.dtype == torch.float32
        torch.testing.assert_close(fast, reference, rtol=1e-5, atol=1e-6)
    assert len(calls) == 2
    with torch.no_grad():
        block(x)
    assert len(calls) == 3
    y = block(x.requires_grad_(True))                # autograd: the torch operations
    assert len(calls) == 3 and y.requires_grad


def test_building_a_cbam_compiles_its_tick_kernel_for_the_layouts_the_encoder_uses():
    """The first control tick must not wait about a second for numba: building the block compiled the kernel for
    a channels-last block (MapEncoder's; its 7 x 7 weight is a strided view) and a plain one. In a fresh
    interpreter, so that no earlier test has compiled them already."""
    script = """
import torch
from spot_vapor.models.fast import cbam_inference
from spot_vapor.models.networks import CBAM
channels_last = CBAM(8, 2, 7).to(memory_format=torch.channels_last)
compiled = set(cbam_inference._cbam.signatures)
with torch.no_grad():
    channels_last(torch.rand(1, 8, 10, 10))
    CBAM(8, 2, 7)(torch.rand(1, 8, 10, 10))
assert len(compiled) >= 2 and set(cbam_inference._cbam.signatures) == compiled, cbam_inference._cbam.signatures
"""
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120)


def test_cbam_kernel_sees_the_blocks_current_weights():
    """The kernel reads numpy views of the parameters, made once per block: an optimizer step or load_state_dict
    (in place) and new parameter tensors must all show in its output."""
    torch.manual_seed(3)
    block = CBAM(8, 2, 7)
    x = torch.relu(torch.randn(1, 8, 12, 12))

    def agrees():
        with torch.no_grad():
            return torch.allclose(block(x), block.forward_torch(x), rtol=1e-5, atol=1e-6)

    assert agrees()
    optimizer = torch.optim.SGD(block.parameters(), lr=0.5)
    block.forward_torch(x).pow(2).sum().backward()
    optimizer.step()                                                   # in place
    assert agrees()
    other = CBAM(8, 2, 7)
    block.load_state_dict(other.state_dict())                          # in place
    assert agrees()
    block.spatial.conv.bias = torch.nn.Parameter(torch.tensor([3.0]))  # a new tensor
    block.channel.mlp[0].weight = torch.nn.Parameter(torch.randn(4, 8))
    assert agrees()


def test_the_fused_cbam_kernels_can_be_called_from_several_threads():
    # each call has its own buffers, and the kernels run one launch at a time (numba's workqueue layer would abort)
    from concurrent.futures import ThreadPoolExecutor
    torch.manual_seed(2)
    block = CBAM(8, 2, 7)
    x = torch.relu(torch.randn(32, 32, 9, 9)).contiguous(memory_format=torch.channels_last)
    with torch.no_grad():
        want = block.forward_split(x)
        with ThreadPoolExecutor(4) as pool:
            outs = list(pool.map(lambda _: block.forward_split(x), range(16)))
    assert all(torch.equal(out, want) for out in outs)


def test_maps_of_odd_size_run_at_full_resolution():
    critic = TwinCritic(41, PAPER_NET, Variant())
    with torch.no_grad():
        f = critic.encode(torch.rand(SPLIT_MIN_BATCH, 3, 41, 41) * 100, torch.zeros(SPLIT_MIN_BATCH, 2))
    assert f.shape == (SPLIT_MIN_BATCH, conv_trunk_output_size(41) + 128)


def test_cql_lowers_q_on_out_of_distribution_actions_relative_to_sac():
    dataset = ToyDataset(narrow_actions, terminal=False)
    probe = dataset.sample(64, np.random.default_rng(99))
    gaps, ood = {}, {}
    for cql_alpha in (0.0, 5.0):
        learning = tiny_learning(gamma=0.9)
        learning.cql = dataclasses.replace(learning.cql, cql_alpha=cql_alpha)
        algo = make_algorithm("cql-sac", "none", N, learning, seed=0)
        run_updates(algo, dataset, 80)
        with torch.no_grad():
            f = algo.critic.encode(probe.maps, probe.prop)
            q_data = algo.critic.q_all(f, probe.action).mean().item()
            random_actions = torch.rand((64, 20, 3), generator=torch.Generator().manual_seed(1)) * 2 - 1
            q_ood = algo.critic.q_all(f, random_actions).mean().item()
        gaps[cql_alpha] = q_data - q_ood
        ood[cql_alpha] = q_ood
    # Plain SAC has no reason to rank unseen actions below seen ones; CQL pushes them down by a clear margin.
    assert gaps[5.0] > gaps[0.0] + 1.0, gaps
    assert ood[5.0] < ood[0.0] - 1.0, ood


def test_iql_recovers_the_best_action_from_uniform_data():
    learning = tiny_learning()
    learning.iql = dataclasses.replace(learning.iql, beta=10.0, expectile=0.9)
    algo = make_algorithm("iql", "none", N, learning, seed=0)
    dataset = ToyDataset(uniform_actions)
    run_updates(algo, dataset, 300)
    probe = dataset.sample(64, np.random.default_rng(5))
    with torch.no_grad():
        action = algo.policy.mean_action(algo.critic.encode(probe.maps, probe.prop)).mean(0).numpy()
    assert np.abs(action - BEST).max() < 0.2, action


@pytest.mark.parametrize("loss", ["mse", "gaussian"])
def test_bc_recovers_the_demonstrated_action_and_it_is_not_zero(loss):
    learning = tiny_learning()
    learning.bc = dataclasses.replace(learning.bc, loss=loss)
    algo = make_algorithm("bc", "none", N, learning, seed=0)
    dataset = ToyDataset(lambda rng, b: BEST + 0.05 * rng.standard_normal((b, 3)))
    run_updates(algo, dataset, 200)
    probe = dataset.sample(64, np.random.default_rng(5))
    with torch.no_grad():
        action = algo.actor.policy.mean_action(algo.actor.encode(probe.maps, probe.prop)).mean(0).numpy()
    assert np.abs(action - BEST).max() < 0.15, action
    assert np.abs(action).min() > 0.1


@pytest.mark.filterwarnings("ignore::spot_vapor.training.trainer.PrecisionWarning")   # AVX2-only machines
def test_bfloat16_training_learns_the_same_and_resumes_only_in_bfloat16(tmp_path):
    """learning.train.precision bfloat16: the updates really run in mixed precision (other weights than float32),
    the model still recovers the demonstrated action, and a float32 resume of its checkpoint is refused."""
    dataset = ToyDataset(lambda rng, b: BEST + 0.05 * rng.standard_normal((b, 3)))
    probe = dataset.sample(64, np.random.default_rng(5))
    actions = {}
    for precision in ("float32", "bfloat16"):
        learning = tiny_learning()
        learning.train = dataclasses.replace(learning.train, updates=200, checkpoint_every=100, log_every=50,
                                             precision=precision)
        train(dataset, "toy", tmp_path / precision, "bc", "none", learning, seed=0, progress=False, plot=False)
        model = load_model_file(tmp_path / precision / "model.pt")
        with torch.no_grad():
            actions[precision] = model.mean_action(probe.maps, probe.prop).mean(0).numpy()
        assert model.meta["learning"]["train"]["precision"] == precision
    assert not np.array_equal(actions["float32"], actions["bfloat16"])
    assert np.abs(actions["bfloat16"] - BEST).max() < 0.15, actions
    with pytest.raises(CheckpointError, match=r"learning\.train\.precision"):
        train(dataset, "toy", tmp_path / "bfloat16", "bc", "none", tiny_learning(), seed=0, updates=300,
              resume=True, progress=False, plot=False)


@pytest.mark.parametrize("native", [True, False])
def test_bfloat16_on_a_cpu_without_bfloat16_kernels_warns_and_still_trains(tmp_path, monkeypatch, native):
    """On an AVX2-only CPU oneDNN has no bfloat16 kernels and mixed precision runs about 10x slower than float32:
    train says so (naming the key and the way out) and still trains; with the kernels it says nothing."""
    monkeypatch.setattr(trainer, "cpu_has_bfloat16_kernels", lambda: native)
    learning = tiny_learning()
    learning.train = dataclasses.replace(learning.train, updates=2, checkpoint_every=2, log_every=1,
                                         precision="bfloat16")
    dataset = ToyDataset(lambda rng, b: BEST + 0.05 * rng.standard_normal((b, 3)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = train(dataset, "toy", tmp_path, "bc", "none", learning, seed=0, progress=False, plot=False)
    ours = [w for w in caught if issubclass(w.category, PrecisionWarning)]
    if native:
        assert not ours
    else:
        assert len(ours) == 1
        assert "learning.train.precision" in str(ours[0].message) and "float32" in str(ours[0].message)
    assert result.updates == 2 and (tmp_path / "model.pt").is_file()


def _weights(path):
    return load_checkpoint(path)["algorithm"]["modules"]


@pytest.mark.parametrize("algo", ["cql-sac", "iql"])
def test_resume_after_interruption_gives_the_same_weights_as_an_uninterrupted_run(tmp_path, algo):
    dataset = ToyDataset(uniform_actions, terminal=False)
    learning = tiny_learning()
    straight = train(dataset, "toy", tmp_path / "a", algo, "none", learning, seed=3, updates=6, progress=False,
                     plot=False)
    train(dataset, "toy", tmp_path / "b", algo, "none", learning, seed=3, updates=3, progress=False, plot=False)
    resumed = train(dataset, "toy", tmp_path / "b", algo, "none", learning, seed=3, updates=6, resume=True,
                    progress=False, plot=False)
    assert straight.updates == resumed.updates == 6 and resumed.resumed_from == 3
    a, b = _weights(tmp_path / "a" / "checkpoint.pt"), _weights(tmp_path / "b" / "checkpoint.pt")
    for module in a:
        for name, tensor in a[module].items():
            assert torch.equal(tensor, b[module][name]), f"{module}.{name} differs after resume"
    # metrics: every log_every updates plus the end of each run, never a row twice
    rows = [json.loads(line) for line in (tmp_path / "b" / "metrics.jsonl").read_text().splitlines()]
    assert [r["update"] for r in rows] == [2, 3, 4, 6]


def test_a_fresh_run_starts_its_metrics_afresh_after_a_run_killed_before_its_first_checkpoint(tmp_path):
    """The killed run left metrics rows and a torn last line, but no checkpoint: the new run's rows were appended
    to them, glued onto the torn line."""
    (tmp_path / "metrics.jsonl").write_text('{"update": 50, "critic_loss": 1.0}\n{"update": 100, "crit')
    train(ToyDataset(uniform_actions), "toy", tmp_path, "bc", "none", tiny_learning(), updates=4, progress=False,
          plot=False)
    rows = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["update"] for r in rows] == [2, 4]


def test_fresh_run_refuses_to_overwrite_an_existing_checkpoint(tmp_path):
    dataset = ToyDataset(uniform_actions)
    train(dataset, "toy", tmp_path, "bc", "none", tiny_learning(), updates=2, progress=False, plot=False)
    with pytest.raises(CheckpointError, match="--resume"):
        train(dataset, "toy", tmp_path, "bc", "none", tiny_learning(), updates=4, progress=False, plot=False)
    with pytest.raises(CheckpointError, match="algo"):
        train(dataset, "toy", tmp_path, "iql", "none", tiny_learning(), updates=4, resume=True, progress=False)
    other = tiny_learning()
    other.bc = dataclasses.replace(other.bc, loss="gaussian")
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt: learning\.bc"):
        train(dataset, "toy", tmp_path, "bc", "none", other, updates=4, resume=True, progress=False)
    flipped = tiny_learning()
    flipped.train = dataclasses.replace(flipped.train, mirror_augment=not flipped.train.mirror_augment)
    with pytest.raises(CheckpointError, match="mirror_augment"):
        train(dataset, "toy", tmp_path, "bc", "none", flipped, updates=4, resume=True, progress=False)
    richer = tiny_learning()
    richer.train = dataclasses.replace(richer.train, terminal_fraction=0.25)
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt: learning\.train\.terminal_fraction"):
        train(dataset, "toy", tmp_path, "bc", "none", richer, updates=4, resume=True, progress=False)
    crashes = tiny_learning()
    crashes.train = dataclasses.replace(crashes.train, terminal_kind="collision")
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt: learning\.train\.terminal_kind"):
        train(dataset, "toy", tmp_path, "bc", "none", crashes, updates=4, resume=True, progress=False)


def test_resume_with_nothing_to_resume_says_so(tmp_path):
    with pytest.warns(UserWarning, match="no checkpoint to resume from"):
        result = train(ToyDataset(uniform_actions), "toy", tmp_path, "bc", "none", tiny_learning(), updates=2,
                       resume=True, progress=False, plot=False)
    assert result.updates == 2 and result.resumed_from == 0


def test_corrupted_or_wrong_version_checkpoint_and_model_give_a_clear_error(tmp_path):
    dataset = ToyDataset(uniform_actions)
    train(dataset, "toy", tmp_path, "cql-sac", "none", tiny_learning(), updates=2, progress=False, plot=False)
    ckpt, model = tmp_path / "checkpoint.pt", tmp_path / "model.pt"

    data = torch.load(ckpt, weights_only=True)
    data["format"] = "spot-vapor-checkpoint/0"
    torch.save(data, tmp_path / "old.pt")
    with pytest.raises(CheckpointError, match=r"old\.pt: format: expected 'spot-vapor-checkpoint/1'"):
        load_checkpoint(tmp_path / "old.pt")

    raw = ckpt.read_bytes()
    ckpt.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt: corrupt or unreadable checkpoint file"):
        train(dataset, "toy", tmp_path, "cql-sac", "none", tiny_learning(), updates=4, resume=True,
              progress=False, plot=False)

    model.write_bytes(b"not a torch file at all")
    with pytest.raises(CheckpointError, match=r"model\.pt: corrupt or unreadable model file"):
        load_model_file(model)
    assert issubclass(CheckpointError, ConfigError)   # the CLI reports it as `error: <file>: ...`, exit 2


def _trained_model(tmp_path, algo="cql-sac", ablation="none"):
    dataset = ToyDataset(uniform_actions)
    train(dataset, "toy", tmp_path, algo, ablation, tiny_learning(), updates=4, progress=False, plot=False)
    return tmp_path / "model.pt"


def _observation(seed=0):
    rng = np.random.default_rng(seed)
    return SimpleNamespace(maps=rng.uniform(0, 100, (3, N, N)).astype(np.float32),
                           stability=np.array([0.3, 0.1], dtype=np.float32))


def _config_for_toy():
    from spot_vapor.config import Config
    from spot_vapor.config.perception import PerceptionConfig

    # ToyDataset's perception record has no intensity_map, i.e. eq. 4's sum maps (as files older than the key)
    return Config(perception=PerceptionConfig(map_size=N, cell_size_m=0.25, goal_weight=100.0, intensity_map="sum"))


def test_vapor_scorer_encodes_the_state_once_and_matches_per_candidate_encoding(tmp_path):
    from spot_vapor.control.scorers.vapor import build

    scorer = build("vapor", _config_for_toy(), str(_trained_model(tmp_path)))
    calls = []
    scorer.model.critic.encoder.register_forward_hook(lambda m, inp, out: calls.append(inp[0].shape[0]))
    rng = np.random.default_rng(1)
    candidates = (rng.uniform(-1, 1, (250, 3)) * ACTION_SCALE).astype(np.float32)
    obs = _observation()
    scores = scorer.score(obs, candidates)
    assert calls == [1], "the state must be encoded once per tick, not once per candidate"
    assert scores.shape == (250,) and np.isfinite(scores).all()
    np.testing.assert_allclose(scores, scorer.score_reencoded(obs, candidates), rtol=1e-4, atol=1e-4)
    assert calls[1] == 250
    assert np.ptp(scores) > 0      # the candidates are really told apart


def test_vapor_scorer_refuses_a_model_of_another_ablation_or_without_critic(tmp_path):
    from spot_vapor.control.scorers.vapor import build

    with pytest.raises(ConfigError, match="ablation"):
        build("vapor-no-proprio", _config_for_toy(), str(_trained_model(tmp_path / "a")))
    with pytest.raises(ConfigError, match="no critic"):
        build("vapor", _config_for_toy(), str(_trained_model(tmp_path / "b", algo="bc")))


def test_learned_scorers_refuse_a_model_trained_on_intensity_maps_made_another_way():
    from spot_vapor.config import Config
    from spot_vapor.control.scorers.model_checks import check_perception
    from spot_vapor.config.perception import PerceptionConfig

    def model(**perception):
        return SimpleNamespace(path="m.pt", meta={"perception": {"map_size": 40, "cell_size_m": 0.25, **perception}})

    eq4, mean = (Config(perception=PerceptionConfig(intensity_map=kind)) for kind in ("sum", "mean"))
    check_perception(model(), eq4)                                  # older files: eq. 4's sum
    check_perception(model(intensity_map="mean"), mean)
    with pytest.raises(ConfigError, match="m.pt.*perception.intensity_map.*trained with sum.*has mean"):
        check_perception(model(), mean)
    with pytest.raises(ConfigError, match="perception.intensity_map"):
        check_perception(model(intensity_map="mean"), eq4)
    with pytest.raises(ConfigError, match="perception.intensity_full_scale.*1000000"):
        check_perception(model(intensity_full_scale=1e6), eq4)
    check_perception(model(intensity_map="mean", intensity_full_scale=1e6), mean)   # the scale of sums only


def test_policy_scorer_drives_the_actor_mean_within_the_limits(tmp_path):
    from spot_vapor.control.scorers.policy import build

    scorer = build("bc", _config_for_toy(), str(_trained_model(tmp_path, algo="bc")))
    obs = _observation()
    action = scorer.act(obs)
    assert action.shape == (3,) and np.all(np.abs(action) <= ACTION_SCALE + 1e-6)
    candidates = np.stack([action, np.zeros(3), ACTION_SCALE])
    assert int(np.argmax(scorer.score(obs, candidates))) == 0


def _tiny_dataset_file(path, transitions=40, ticks=30):
    rng = np.random.default_rng(0)
    tick = rng.integers(0, ticks - 1, transitions)
    arrays = {
        "intensity": rng.uniform(0, 100, (ticks, N, N)).astype(np.float16),
        "height": rng.uniform(0, 100, (ticks, N, N)).astype(np.float16),
        "prop": rng.uniform(0, 1, (ticks, 2)).astype(np.float32),
        "tick": tick.astype(np.int64), "next_tick": (tick + 1).astype(np.int64),
        "goal": rng.uniform(-10, 10, (transitions, 2)).astype(np.float32),
        "next_goal": rng.uniform(-10, 10, (transitions, 2)).astype(np.float32),
        "d_tot": np.full(transitions, 12.0, np.float32),
        "action": rng.uniform(-1, 1, (transitions, 3)).astype(np.float32),
        "reward": rng.uniform(-1, 1, transitions).astype(np.float32),
        "done": rng.uniform(size=transitions) < 0.1,
        "reward_terms": np.zeros((transitions, 4), np.float32),
        "episode": np.zeros(transitions, np.int64),
    }
    meta = {"format": DATASET_FORMAT, "perception": {"map_size": N, "cell_size_m": 0.25, "goal_weight": 100.0},
            "action_scale": ACTION_SCALE.tolist(), "stability_model": None}
    save_dataset(path, arrays, meta)
    return OfflineDataset.load(path)


def test_train_cli_smoke_run(tmp_path, capsys):
    from spot_vapor.cli import main

    _tiny_dataset_file(tmp_path / "data.npz")
    config = tmp_path / "tiny.yaml"
    config.write_text("learning:\n  batch_size: 16\n  network: {head_hidden: [32, 32], proprio_hidden: [16, 16], "
                      "action_hidden: [16, 16]}\n  train: {checkpoint_every: 2, log_every: 1}\n")
    out = tmp_path / "run"
    args = ["train", "--dataset", str(tmp_path / "data.npz"), "--algo", "cql-sac", "--out", str(out),
            "--updates", "3", "--threads", "1", "--config", str(config)]
    assert main(args) == 0
    for name in ("checkpoint.pt", "metrics.jsonl", "curves.png", "model.pt"):
        assert (out / name).stat().st_size > 0, name
    assert "3/3" in capsys.readouterr().err          # the progress bar
    assert main(args[:-4] + ["--updates", "5", "--resume", "--threads", "1", "--config", str(config)]) == 0
    model = load_model_file(out / "model.pt")
    assert model.meta["updates"] == 5 and model.algo == "cql-sac"
    assert model.meta["action_scale"] == pytest.approx(ACTION_SCALE.tolist())
    assert model.meta["perception"]["map_size"] == N and "versions" in model.meta
    assert model.meta["critic"]["head"] in (0, 1)
    # a bad checkpoint through the CLI: exit 2 and the file named
    (out / "checkpoint.pt").write_bytes(b"garbage")
    assert main(args[:-4] + ["--updates", "6", "--resume", "--config", str(config)]) == 2
    assert "checkpoint.pt" in capsys.readouterr().err


def test_tanh_gaussian_log_density_matches_torch_distributions():
    from torch.distributions import Normal, TransformedDistribution
    from torch.distributions.transforms import TanhTransform

    from spot_vapor.models.networks import PolicyHead

    torch.manual_seed(0)
    head = PolicyHead(8, TINY_NET)
    features = torch.randn(5, 8)
    actions, log_pi = head.sample(features, 4, torch.Generator().manual_seed(0))
    mean, log_std = head.distribution(features)
    reference = TransformedDistribution(Normal(mean[:, None], log_std.exp()[:, None]), [TanhTransform()])
    torch.testing.assert_close(log_pi, reference.log_prob(actions).sum(-1), rtol=1e-3, atol=1e-3)
    assert actions.abs().max() < 1


def test_relative_goal_channel_sees_the_goal_direction_not_its_offset():
    """goal_relative: the encoder sees the goal map relative to the robot's cell, so a goal map shifted by a constant
    (the same bearing, a different distance scale offset) encodes identically, while the raw variant (models written
    before the option) does not."""
    from spot_vapor.config import load_config
    from spot_vapor.models.model_file import stored_network_config

    net = dataclasses.replace(load_config().learning.network, action_path=False)   # the encoder alone
    assert net.goal_relative
    torch.manual_seed(0)
    critic = TwinCritic(N, net, Variant())
    maps = torch.rand(4, 3, N, N) * 60
    shifted = maps.clone()
    shifted[:, 2] += 25.0
    prop = torch.rand(4, 2)
    with torch.no_grad():
        torch.testing.assert_close(critic.encode(shifted, prop), critic.encode(maps, prop))
        raw = TwinCritic(N, dataclasses.replace(net, goal_relative=False), Variant())
        assert not torch.allclose(raw.encode(maps, torch.zeros(4, 2)), raw.encode(shifted, torch.zeros(4, 2)))
    # a model file's network dict without the key (older models) means the raw goal map
    assert stored_network_config({"head_hidden": [256, 128]}, "m.pt").goal_relative is False


def _path_net(**overrides):
    return dataclasses.replace(TINY_NET, action_path=True, **overrides)


def test_action_path_points_follow_the_arc_the_velocity_drives():
    """The critic's action path (network.action_path) is where Spot would be holding (vx, vy, wz) from the map
    centre: compared with a fine Euler integration, for straight, turning, strafing and a pure rotation."""
    from spot_vapor.models.networks import ActionFrame, ActionPath

    net = _path_net(path_horizon_s=2.0, path_points=4, path_half_width_m=0.3)
    path = ActionPath(40, net, ActionFrame((0.7, 0.5, 0.7), 0.25))
    physical = np.array([[0.6, 0.0, 0.0], [0.5, 0.0, 0.6], [0.0, 0.4, 0.0], [0.0, 0.0, -0.7], [0.3, -0.2, 5e-4]])
    x, y = path.points(torch.tensor(physical / [0.7, 0.5, 0.7], dtype=torch.float32)[None])
    for k, (vx, vy, wz) in enumerate(physical):
        px = py = heading = 0.0
        dt = 1e-4
        for step in range(1, 20001):
            px += (vx * np.cos(heading) - vy * np.sin(heading)) * dt
            py += (vx * np.sin(heading) + vy * np.cos(heading)) * dt
            heading += wz * dt
            if step % 5000 == 0:
                i = step // 5000 - 1
                assert x[0, k, i, 1].item() == pytest.approx(px, abs=1e-3), (k, i)
                assert y[0, k, i, 1].item() == pytest.approx(py, abs=1e-3), (k, i)
                # the side points are 0.3 m to the left and right of the heading
                assert x[0, k, i, 2].item() == pytest.approx(px - 0.3 * np.sin(heading), abs=1e-3)
                assert y[0, k, i, 0].item() == pytest.approx(py - 0.3 * np.cos(heading), abs=1e-3)


def test_action_path_sees_a_trunk_ahead_on_the_straight_path_only_and_mirrors_consistently():
    from spot_vapor.models.networks import ActionFrame, ActionPath

    path = ActionPath(40, _path_net(), ActionFrame((0.7, 0.5, 0.7), 0.25))
    maps = torch.zeros(1, 3, 40, 40)
    maps[0, :2, 27:29, 19:21] = 1.0                    # a tall, bright 0.5 m cell block centred 2 m straight ahead
    actions = torch.tensor([[[0.6 / 0.7, 0, 0], [0.6 / 0.7, 0, 1.0], [0.6 / 0.7, 0, -1.0]]])
    f = path(maps, actions).reshape(1, 3, 3, -1)       # (B, K, channel, points x offsets)
    assert f[0, 0, :2].max() > 0.9                     # straight on runs into it
    assert f[0, 1:, :2].max() < 0.1                    # turning at 0.7 rad/s passes it
    assert f[0, :, 2].abs().max() == 0                 # nothing in the goal channel
    # Mirror augmentation (maps flipped across the body x axis, vy and wz negated) mirrors the features exactly.
    rng = torch.Generator().manual_seed(0)
    maps, actions = torch.rand((2, 3, 40, 40), generator=rng), torch.rand((2, 5, 3), generator=rng) * 2 - 1
    mirrored = actions * torch.tensor([1.0, -1.0, -1.0])
    left = path(maps, actions).reshape(2, 5, 3, -1, 3)
    right = path(maps.flip(-1), mirrored).reshape(2, 5, 3, -1, 3)
    torch.testing.assert_close(right, left.flip(-1), atol=1e-5, rtol=1e-5)


def test_a_critic_with_an_action_path_needs_its_frame_and_the_maps(tmp_path):
    with pytest.raises(ValueError, match="action frame"):
        TwinCritic(N, _path_net(), Variant())
    from spot_vapor.models.networks import ActionFrame

    critic = TwinCritic(N, _path_net(), Variant(), frame=ActionFrame((1.0, 0.5, 0.8), 0.25))
    f = critic.encode(torch.zeros(2, 3, N, N), torch.zeros(2, 2))
    with pytest.raises(ValueError, match="pass the state's maps"):
        critic.q_all(f, torch.zeros(2, 4, 3))
    assert critic.q_all(f, torch.zeros(2, 4, 3), torch.zeros(2, 3, N, N)).shape == (2, 2, 4)
    # model files written before the option have no such key: they load with the paper's action branch
    from spot_vapor.models.model_file import stored_network_config

    assert stored_network_config({"head_hidden": [256, 128]}, "m.pt").action_path is False


@pytest.mark.parametrize("lacks", [("goal_relative", "goal_contrast", "action_path", "path_horizon_s", "path_points",
                                    "path_half_width_m"),
                                   ("action_path", "path_horizon_s", "path_points", "path_half_width_m")],
                         ids=["first-models", "before-action-path"])
def test_a_model_file_without_the_later_network_keys_loads_as_it_was_trained(tmp_path, lacks):
    """Model files written before network.goal_relative (the first shipped models) or network.action_path (the
    second) lack those keys. They were trained with the raw goal map / the paper's action branch and must load so,
    whatever NetworkConfig's defaults (which follow configs/default.yaml, where both are true)."""
    from spot_vapor.config import to_dict
    from spot_vapor.models.model_file import write_model_file

    trained = dataclasses.replace(TINY_NET, goal_relative="goal_relative" not in lacks, action_path=False)
    torch.manual_seed(0)
    critic = TwinCritic(N, trained, Variant(), n_heads=1).eval()
    network = {key: value for key, value in to_dict(trained).items() if key not in lacks}
    perception = {"map_size": N, "cell_size_m": 0.25, "goal_weight": 100.0}
    write_model_file(tmp_path / "old.pt", {"critic": {"state_dict": critic.state_dict(), "head": 0}, "policy": None},
                     algo="cql-sac", ablation="none", map_size=N, network=network, action_scale=ACTION_SCALE,
                     dataset_meta={"perception": perception}, dataset_path="old.npz", learning={}, seed=0, updates=1)
    model = load_model_file(tmp_path / "old.pt")
    assert model.critic.path is None
    assert model.critic.encoder.maps.goal_relative is trained.goal_relative
    g = torch.Generator().manual_seed(1)
    maps, prop = torch.rand(2, 3, N, N, generator=g) * 100, torch.rand(2, 2, generator=g)
    actions = torch.rand(2, 4, 3, generator=g) * 2 - 1
    with torch.no_grad():
        want = critic.q(critic.encode(maps, prop), actions, 0)
        torch.testing.assert_close(model.q(model.encode(maps, prop), actions, maps), want, rtol=0, atol=0)


def test_a_critic_with_an_action_path_trains_exports_and_scores_its_candidates_once_encoded(tmp_path):
    from spot_vapor.control.scorers.vapor import build

    learning = tiny_learning(network=_path_net())
    train(ToyDataset(uniform_actions), "toy", tmp_path, "cql-sac", "none", learning, updates=4, progress=False,
          plot=False)
    scorer = build("vapor", _config_for_toy(), str(tmp_path / "model.pt"))
    assert scorer.model.critic.path is not None
    # Without the perception record the path has no cell size: a clear error naming the file and key.
    data = torch.load(tmp_path / "model.pt", weights_only=True)
    data["perception"] = None
    torch.save(data, tmp_path / "no-perception.pt")
    with pytest.raises(CheckpointError, match="no-perception.pt.*perception"):
        load_model_file(tmp_path / "no-perception.pt")
    rng = np.random.default_rng(1)
    candidates = (rng.uniform(-1, 1, (50, 3)) * ACTION_SCALE).astype(np.float32)
    obs = _observation()
    scores = scorer.score(obs, candidates)
    np.testing.assert_allclose(scores, scorer.score_reencoded(obs, candidates), rtol=1e-4, atol=1e-4)
    # With the state's encoding held fixed, Q still reads the maps along each path: brightening the cells ahead
    # changes straight on's Q.
    critic = scorer.model.critic
    maps = torch.as_tensor(obs.maps)[None]
    ahead = maps.clone()
    ahead[:, :2, N // 2 + 1:, N // 2 - 2:N // 2 + 2] = 100.0
    straight = torch.tensor([[[0.6, 0.0, 0.0]]]) / torch.as_tensor(ACTION_SCALE)
    with torch.no_grad():
        f = critic.encode(maps, torch.as_tensor(obs.stability)[None])
        assert critic.q(f, straight, 0, ahead).item() != pytest.approx(critic.q(f, straight, 0, maps).item(), abs=1e-6)
