"""Goal-conditioned datasets from raw logs: relabelling 8-20 m ahead, terminals, rewards, bad logs, determinism,
and the sampler's batch contract. Synthetic logs written through the real RawLogWriter."""

import math

import numpy as np
import pytest
import torch

from spot_vapor.config import load_config
from spot_vapor.datasets.build import DatasetBuildWarning, build_dataset, default_action_scale
from spot_vapor.datasets.dataset import DatasetError, OfflineDataset
from spot_vapor.datasets.rewards import neighbourhood_masks, total_reward
from spot_vapor.perception.costmaps import goal_maps
from support import logs

N, SPEED, HZ, PERCEPTION = logs.N, logs.SPEED, logs.HZ, logs.PERCEPTION
_pose, _write_log = logs.pose, logs.write_log


@pytest.fixture()
def config():
    # One-tick transitions: the hand checks below compare each transition with the reward functions at one tick;
    # test_k_tick_transitions_are_sums_of_one_tick_transitions covers the default k. Driven transitions only: the
    # standing-still ones have tests of their own.
    return load_config(overrides={"learning.dataset.episodes_per_run": 12, "perception.map_size": N,
                                  "learning.dataset.ticks_per_transition": 1,
                                  "learning.dataset.standing_fraction": 0.0})


def _build(tmp_path, config, seed=0, name="ds.npz", **log_kw):
    logs = tmp_path / "logs"
    logs.mkdir(exist_ok=True)
    if not any(logs.iterdir()):
        _write_log(logs / "run-0000.vlog", **log_kw)
    out = tmp_path / name
    summary = build_dataset(sorted(logs.glob("*.vlog")), out, config, seed)
    return OfflineDataset.load(out), summary


def _positions(ds):
    """World xy of every global tick (single synthetic run: tick i is _pose(i))."""
    return np.array([_pose(i)[:2] for i in range(len(ds.arrays["prop"]))])


def test_goals_are_8_to_20_m_ahead_along_the_trajectory(tmp_path, config):
    ds, summary = _build(tmp_path, config)
    a = ds.arrays
    assert summary["episodes"] == 12 and len(ds) == summary["transitions"] > 0
    xy = _positions(ds)
    for ep in np.unique(a["episode"]):
        rows = np.flatnonzero(a["episode"] == ep)
        start = a["tick"][rows[0]]
        d_tot = a["d_tot"][rows[0]]
        assert 8.0 <= d_tot <= 20.0
        # the goal, recovered from the body-frame goal at the start tick, lies on the trajectory ahead
        x, y, yaw = _pose(start)
        gx = x + math.cos(yaw) * a["goal"][rows[0], 0] - math.sin(yaw) * a["goal"][rows[0], 1]
        gy = y + math.sin(yaw) * a["goal"][rows[0], 0] + math.cos(yaw) * a["goal"][rows[0], 1]
        assert math.hypot(gx - xy[start, 0], gy - xy[start, 1]) == pytest.approx(d_tot, abs=1e-3)
        ahead = np.linalg.norm(xy[start:] - [gx, gy], axis=1)
        assert ahead.min() < 1e-3               # the goal is a later point of the same trajectory
        # transitions are consecutive ticks from the start
        np.testing.assert_array_equal(a["tick"][rows], start + np.arange(len(rows)))
        np.testing.assert_array_equal(a["next_tick"][rows], a["tick"][rows] + 1)


def test_terminal_when_the_goal_is_reached(tmp_path, config):
    ds, summary = _build(tmp_path, config)
    a = ds.arrays
    d_th = config.learning.rewards.d_th_m
    assert summary["terminal_reached"] == 12 and summary["terminal_collision"] == 0
    for ep in np.unique(a["episode"]):
        rows = np.flatnonzero(a["episode"] == ep)
        assert a["done"][rows[-1]] and not a["done"][rows[:-1]].any()
        assert np.linalg.norm(a["next_goal"][rows[-1]]) <= d_th + 1e-5          # reached: within d_th
        assert np.all(np.linalg.norm(a["next_goal"][rows[:-1]], axis=1) > d_th)  # not before
        # the last reward holds the lambda2 branch of r_goal
        assert a["reward_terms"][rows[-1], 0] == pytest.approx(config.learning.rewards.lambda2)


def test_terminal_on_collision_with_a_solid_object(tmp_path, config):
    contact = set(range(300, 306))
    ds, summary = _build(tmp_path, config, contact=contact)
    a = ds.arrays
    rc = config.learning.rewards
    assert summary["terminal_collision"] >= 1
    crossing = 0
    for ep in np.unique(a["episode"]):
        rows = np.flatnonzero(a["episode"] == ep)
        ticks = a["next_tick"][rows]
        assert not np.isin(a["tick"][rows], list(contact)).any()    # no transition starts in or after contact
        if ticks[-1] == 300:
            crossing += 1
            assert a["done"][rows[-1]]
            r, _ = total_reward(np.linalg.norm(a["next_goal"][rows[-1:]], axis=1), a["d_tot"][rows[-1:]],
                                np.full((1, N, N), np.float16((300 % 50) / 5), np.float32), np.array([6.0 + 300 % 7]),
                                np.array([True]), neighbourhood_masks(N, 0.25, rc.veg_radii_m), rc,
                                d_prev=np.linalg.norm(a["goal"][rows[-1:]], axis=1))
            assert a["reward"][rows[-1]] == pytest.approx(r[0], rel=1e-5)
    assert crossing == summary["terminal_collision"]


def test_rewards_match_the_reward_functions_at_the_next_tick(tmp_path, config):
    ds, _ = _build(tmp_path, config)
    a = ds.arrays
    rc = config.learning.rewards
    nt = a["next_tick"]
    masks = neighbourhood_masks(N, 0.25, rc.veg_radii_m)
    r, terms = total_reward(np.linalg.norm(a["next_goal"], axis=1), a["d_tot"], (nt % 50 / 5).astype(np.float16)[:, None, None] *
                            np.ones((1, N, N)), 6.0 + nt % 7, np.zeros(len(nt), bool), masks, rc,
                            d_prev=np.linalg.norm(a["goal"], axis=1))
    np.testing.assert_allclose(a["reward"], r, rtol=1e-4, atol=1e-5)
    # O(1)-O(10) per step, never thousands; the one-off terminals (lambda2, the collision penalty) aside
    terminal = a["done"]
    assert np.abs(a["reward"][~terminal]).max() <= 10.0
    assert np.abs(a["reward"]).max() <= max(rc.lambda2, rc.collision_penalty) + 10.0


def test_k_tick_transitions_are_sums_of_one_tick_transitions(tmp_path, config):
    """The default k-tick transitions (0.5 s) span t -> min(t + k, terminal): the reward is the sum of the one-tick
    rewards over the span, the action the mean command, done only at the terminal; the same episodes are drawn."""
    k = 5
    contact = set(range(300, 306))
    one, _ = _build(tmp_path, config, name="k1.npz", contact=contact)
    multi, _ = _build(tmp_path, load_config(overrides={"learning.dataset.episodes_per_run": 12,
                                                       "perception.map_size": N,
                                                       "learning.dataset.standing_fraction": 0.0}), name="k5.npz")
    assert load_config().learning.dataset.ticks_per_transition == k
    a1, a5 = one.arrays, multi.arrays
    np.testing.assert_array_equal(a1["tick"], a5["tick"])          # a transition starts at every tick
    for ep in np.unique(a5["episode"]):
        rows = np.flatnonzero(a5["episode"] == ep)
        end = a1["next_tick"][rows[-1]]
        np.testing.assert_array_equal(a5["next_tick"][rows], np.minimum(a5["tick"][rows] + k, end))
        assert a5["done"][rows[-1]] and not a5["done"][rows[:-k]].any()
        np.testing.assert_array_equal(a5["done"][rows], a5["next_tick"][rows] == end)
        for j, row in enumerate(rows):
            span = rows[j:j + min(k, len(rows) - j)]
            assert a5["reward"][row] == pytest.approx(a1["reward"][span].sum(), rel=1e-4, abs=1e-4)
            np.testing.assert_allclose(a5["reward_terms"][row], a1["reward_terms"][span].sum(axis=0), rtol=1e-4,
                                       atol=1e-4)
            np.testing.assert_allclose(a5["action"][row], a1["action"][span].mean(axis=0), atol=1e-6)
            np.testing.assert_allclose(a5["next_goal"][row], a1["next_goal"][span[-1]], atol=1e-5)


def test_actions_normalised_by_the_velocity_limits(tmp_path, config):
    ds, _ = _build(tmp_path, config)
    scale = default_action_scale(config)
    np.testing.assert_allclose(ds.action_scale, scale)
    np.testing.assert_allclose(ds.arrays["action"][0], np.clip(np.array([0.35, -0.25, 0.7]) / scale, -1, 1),
                               rtol=1e-6)
    assert ds.meta["action_order"] == ["vx", "vy", "wz"]


def test_logs_without_commands_use_the_measured_velocity(tmp_path, config):
    ds, summary = _build(tmp_path, config, source="real", commands=False)
    np.testing.assert_allclose(ds.arrays["action"][:, 0], SPEED / ds.action_scale[0], rtol=1e-6)
    assert summary["transitions_with_measured_action"] > 0


def test_dataset_is_deterministic_under_seed(tmp_path, config):
    a, _ = _build(tmp_path, config, seed=5, name="a.npz")
    b, _ = _build(tmp_path, config, seed=5, name="b.npz")
    c, _ = _build(tmp_path, config, seed=6, name="c.npz")
    for name in a.arrays:
        np.testing.assert_array_equal(a.arrays[name], b.arrays[name])
    assert not np.array_equal(a.arrays["tick"][:50], c.arrays["tick"][:50])
    ba = a.sample(64, np.random.default_rng(1))
    bb = b.sample(64, np.random.default_rng(1))
    assert torch.equal(ba.maps, bb.maps) and torch.equal(ba.reward, bb.reward)


def test_truncated_and_corrupt_logs_are_skipped_counted_or_named(tmp_path, config):
    logs = tmp_path / "logs"
    logs.mkdir()
    _write_log(logs / "run-0000.vlog")
    _write_log(logs / "run-0001.vlog", ticks=50, footer=False)
    data = (logs / "run-0001.vlog").read_bytes()
    (logs / "run-0001.vlog").write_bytes(data[:-5])
    (logs / "run-0002.vlog").write_bytes(b"garbage that is not a raw log at all.....")
    with pytest.warns(DatasetBuildWarning) as record:
        summary = build_dataset(sorted(logs.glob("*.vlog")), tmp_path / "ds.npz", config, 0)
    assert summary["logs_used"] == 1 and summary["logs_skipped"] == 2
    assert {s["path"].rsplit("/", 1)[-1] for s in summary["skipped"]} == {"run-0001.vlog", "run-0002.vlog"}
    assert any("run-0001.vlog" in str(w.message) and "truncated" in str(w.message) for w in record)
    assert OfflineDataset.load(tmp_path / "ds.npz").meta["counts"]["logs_skipped"] == 2
    strict = load_config(overrides={"learning.dataset.on_bad_log": "error", "perception.map_size": N})
    with pytest.raises(DatasetError, match="run-0001.vlog"):
        build_dataset(sorted(logs.glob("*.vlog")), tmp_path / "ds2.npz", strict, 0)
    assert not (tmp_path / "ds2.npz").exists()       # never a half-dataset


def test_logs_whose_intensity_maps_mean_something_else_are_not_mixed(tmp_path, config):
    """A log made with `intensity_map: mean` is skipped, named, in a dataset of eq.-4 logs; a log written before the
    key existed counts as eq. 4's sum."""
    config.perception.intensity_map = "sum"          # as the logs kept: no warning that they differ
    logs = tmp_path / "logs"
    logs.mkdir()
    _write_log(logs / "run-0000.vlog", perception={**PERCEPTION, "intensity_map": "sum"})
    _write_log(logs / "run-0001.vlog", perception={k: v for k, v in PERCEPTION.items() if k != "intensity_map"})
    _write_log(logs / "run-0002.vlog", perception={**PERCEPTION, "intensity_map": "mean"})
    with pytest.warns(DatasetBuildWarning, match="run-0002.vlog.*'mean'.*intensity_map"):
        summary = build_dataset(sorted(logs.glob("*.vlog")), tmp_path / "ds.npz", config, 0)
    assert summary["logs_used"] == 2 and [s["path"].rsplit("/", 1)[-1] for s in summary["skipped"]] == ["run-0002.vlog"]
    assert OfflineDataset.load(tmp_path / "ds.npz").meta["perception"]["intensity_map"] == "sum"


def test_sampler_batch_shapes_ranges_and_goal_maps(tmp_path, config):
    ds, _ = _build(tmp_path, config)
    batch = ds.sample(32, np.random.default_rng(0))
    assert batch.maps.shape == batch.next_maps.shape == (32, 3, N, N)
    assert batch.prop.shape == batch.next_prop.shape == (32, 2)
    assert batch.action.shape == (32, 3) and batch.reward.shape == batch.done.shape == (32,)
    for t in (batch.maps, batch.prop, batch.action, batch.reward, batch.next_maps, batch.next_prop, batch.done):
        assert t.dtype == torch.float32
    assert batch.maps.min() >= 0 and batch.maps.max() <= 100
    assert batch.action.abs().max() <= 1.0 and set(batch.done.unique().tolist()) <= {0.0, 1.0}
    assert (batch.prop >= 0).all()
    # the goal channel is perception's goal map of the stored goal
    idx = np.arange(5)
    b = ds.batch(idx)
    a = ds.arrays
    expected = goal_maps(a["goal"][idx], a["d_tot"][idx], N, 0.25, 100.0)
    np.testing.assert_allclose(b.maps[:, 2].numpy(), expected)
    np.testing.assert_allclose(b.maps[:, 0].numpy(), a["intensity"][a["tick"][idx]].astype(np.float32))
    assert len(ds) == len(a["tick"]) and ds.meta["format"] == "spot-vapor-dataset/2"
    assert ds.meta["stability_model"]["format"] == "spot-vapor-stability-pca/1"


def test_corrupt_dataset_file_is_a_clear_error(tmp_path, config):
    ds, _ = _build(tmp_path, config)
    bad = tmp_path / "bad.npz"
    bad.write_bytes((tmp_path / "ds.npz").read_bytes()[:1000])
    with pytest.raises(DatasetError, match="bad.npz"):
        OfflineDataset.load(bad)
    with pytest.raises(DatasetError, match="missing.npz"):
        OfflineDataset.load(tmp_path / "missing.npz")


def test_dataset_command_writes_the_file_and_reports(tmp_path, capsys):
    import json

    from spot_vapor.cli import main

    logs = tmp_path / "logs"
    logs.mkdir()
    _write_log(logs / "run-0000.vlog")
    (logs / "run-0001.vlog").write_bytes(b"not a log, definitely not a log")
    out = tmp_path / "cli.npz"
    assert main(["dataset", "--logs", str(logs), "--out", str(out), "--episodes-per-run", "3", "--seed", "2"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["episodes"] == 3 and summary["logs_skipped"] == 1
    assert "run-0001.vlog" in captured.err and "skipped" in captured.err
    assert len(OfflineDataset.load(out)) == summary["transitions"]
    assert main(["dataset", "--logs", str(logs), "--out", str(tmp_path / "strict.npz"), "--strict"]) == 2
    assert "run-0001.vlog" in capsys.readouterr().err


def test_sampler_oversamples_terminal_transitions_on_request(tmp_path, config):
    ds, _ = _build(tmp_path, config)
    done = ds.arrays["done"]
    assert 0 < done.mean() < 0.1
    uniform = ds.sample(400, np.random.default_rng(3))
    # 0 (the default) draws exactly the uniform indices it drew before the option existed
    idx = np.random.default_rng(3).integers(0, len(ds), size=400)
    np.testing.assert_array_equal(uniform.reward.numpy(), ds.arrays["reward"][idx])
    assert ds.sample(400, np.random.default_rng(3), terminal_fraction=0.0).reward.equal(uniform.reward)
    rich = ds.sample(400, np.random.default_rng(3), terminal_fraction=0.25)
    assert rich.done[:100].eq(1.0).all() and rich.done.mean() >= 0.25
    assert uniform.done.mean() < 0.1


def test_oversampling_terminals_of_a_dataset_without_any_is_a_clear_error(tmp_path, config):
    ds, _ = _build(tmp_path, config)
    ds.arrays["done"] = np.zeros_like(ds.arrays["done"])         # e.g. logs that never reach a goal or a trunk
    assert ds.sample(8, np.random.default_rng(0)).done.eq(0.0).all()   # uniform sampling still works
    with pytest.raises(DatasetError, match=r"\.npz: done: holds no terminal transitions .*terminal_fraction 0\.25"):
        ds.sample(8, np.random.default_rng(0), terminal_fraction=0.25)


def test_sampler_can_oversample_only_the_transitions_that_end_in_a_collision(tmp_path, config):
    ds, _ = _build(tmp_path, config)
    terminal = np.flatnonzero(ds.arrays["done"])
    assert len(terminal) >= 2
    # Half the terminal transitions made collisions (goal 5 m off at s', reward -150), half goal arrivals.
    crash, arrival = terminal[::2], terminal[1::2]
    ds.arrays["next_goal"][crash] = [5.0, 0.0]
    ds.arrays["next_goal"][arrival] = [0.2, 0.0]
    ds.arrays["reward"][crash], ds.arrays["reward"][arrival] = -150.0, 40.0
    np.testing.assert_array_equal(ds.terminal_indices("collision"), crash)
    np.testing.assert_array_equal(ds.terminal_indices("any"), terminal)
    batch = ds.sample(400, np.random.default_rng(3), terminal_fraction=0.25, terminal_kind="collision")
    assert batch.done[:100].eq(1.0).all() and batch.reward[:100].eq(-150.0).all()
    mixed = ds.sample(400, np.random.default_rng(3), terminal_fraction=0.25)
    assert set(mixed.reward[:100].tolist()) == {-150.0, 40.0}


def test_oversampling_collisions_of_a_dataset_without_any_is_a_clear_error(tmp_path, config):
    ds, _ = _build(tmp_path, config)
    ds.arrays["next_goal"][ds.arrays["done"]] = [0.2, 0.0]      # every episode ends at its goal
    assert len(ds.terminal_indices("any")) > 0
    reward_config = ds.meta.pop("reward_config")                  # a meta record without the goal radius
    with pytest.raises(DatasetError, match=r"reward_config\.d_th_m: missing"):
        ds.sample(8, np.random.default_rng(0), terminal_fraction=0.25, terminal_kind="collision")
    ds.meta["reward_config"] = reward_config
    with pytest.raises(DatasetError, match=r"\.npz: done: holds no terminal transitions ending in a collision"):
        ds.sample(8, np.random.default_rng(0), terminal_fraction=0.25, terminal_kind="collision")


def test_mirrored_transitions_are_the_left_right_reflection(tmp_path, config):
    """Mirror augmentation: the reflected transition is what the robot would have seen and done in the mirrored
    world - maps flipped across the body x axis (goal map included), vy and wz negated, the rest unchanged."""
    ds, _ = _build(tmp_path, config)
    idx = np.arange(0, len(ds), max(len(ds) // 16, 1))[:16]
    flip = np.arange(len(idx)) % 2 == 0
    plain, mirrored = ds.batch(idx), ds.batch(idx, flip)
    for name in ("maps", "next_maps"):
        a, b = getattr(plain, name), getattr(mirrored, name)
        torch.testing.assert_close(b[flip], a[flip].flip(-1))            # all three channels, the goal map too
        torch.testing.assert_close(b[~flip], a[~flip])
    expected = plain.action.clone()
    expected[torch.from_numpy(flip), 1:] *= -1
    torch.testing.assert_close(mirrored.action, expected)
    for name in ("prop", "next_prop", "reward", "done"):
        torch.testing.assert_close(getattr(mirrored, name), getattr(plain, name))
    # sampling with mirror=True reflects about half the batch, deterministically under the rng
    b1 = ds.sample(64, np.random.default_rng(3), mirror=True)
    b2 = ds.sample(64, np.random.default_rng(3), mirror=True)
    torch.testing.assert_close(b1.maps, b2.maps)
    assert not torch.equal(b1.maps, ds.sample(64, np.random.default_rng(3)).maps)


def test_standing_still_transitions_stay_put_cost_their_ticks_and_leave_the_driven_ones_alone(tmp_path):
    """Holding zero velocity for 0.5 s: s' = s, a = 0, the reward of k ticks where s is (no progress, the standing
    current), never terminal; about standing_fraction of each episode's transitions; the driven transitions are the
    same as without them."""
    k, share = 5, 0.2
    overrides = {"learning.dataset.episodes_per_run": 12, "perception.map_size": N}
    plain, _ = _build(tmp_path, load_config(overrides={**overrides, "learning.dataset.standing_fraction": 0.0}),
                      name="plain.npz")
    cfg = load_config(overrides={**overrides, "learning.dataset.standing_fraction": share})
    ds, summary = _build(tmp_path, cfg, name="standing.npz")
    a, p = ds.arrays, plain.arrays
    standing = a["tick"] == a["next_tick"]
    assert summary["standing_transitions"] == standing.sum() > 0
    for name in p:
        if name in ("tick", "next_tick", "goal", "next_goal", "d_tot", "action", "reward", "done", "episode"):
            np.testing.assert_array_equal(a[name][~standing], p[name], err_msg=name)
    for ep in np.unique(a["episode"]):
        driven = np.sum((a["episode"] == ep) & ~standing)
        assert np.sum((a["episode"] == ep) & standing) == round(share * driven)
    np.testing.assert_array_equal(a["action"][standing], 0.0)
    np.testing.assert_array_equal(a["goal"][standing], a["next_goal"][standing])
    assert not a["done"][standing].any()
    rc = cfg.learning.rewards
    ticks = a["tick"][standing]
    one, _ = total_reward(np.linalg.norm(a["goal"][standing], axis=1), a["d_tot"][standing],
                          (ticks % 50 / 5).astype(np.float16)[:, None, None] * np.ones((1, N, N)),
                          np.full(len(ticks), cfg.sim.power.idle_current_a), np.zeros(len(ticks), bool),
                          neighbourhood_masks(N, 0.25, rc.veg_radii_m), rc,
                          d_prev=np.linalg.norm(a["goal"][standing], axis=1))
    np.testing.assert_allclose(a["reward"][standing], k * one, rtol=1e-4, atol=1e-4)
    np.testing.assert_array_equal(a["reward_terms"][standing][:, 3], 0.0)       # no progress
    batch = ds.batch(np.flatnonzero(standing)[:8])
    torch.testing.assert_close(batch.maps, batch.next_maps)
    torch.testing.assert_close(batch.prop, batch.next_prop)


def test_standing_fraction_outside_zero_to_one_is_named():
    from spot_vapor.config import ConfigError

    with pytest.raises(ConfigError, match="standing_fraction"):
        load_config(overrides={"learning.dataset.standing_fraction": 1.5})
