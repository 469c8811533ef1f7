"""Planner window, eq. 11 context switch, argmax, safety and the loop's logic (with a small kinematic test double;
the goal-reaching tests against the simulator are in test_control_sim.py)."""

import math
import os
import signal
import threading

import numpy as np
import pytest

from spot_vapor.config import Config, ConfigError, from_dict, load_config
from spot_vapor.control.context import ContextSwitch, a2_mask
from spot_vapor.control.loop import run_trial
from spot_vapor.control.safety import Safety
from spot_vapor.control.scorers import make_scorer, UnknownScorerError
from spot_vapor.control.scorers.base import Policy, Scorer, best_index
from spot_vapor.control.arcs import rollout
from spot_vapor.control.scorers.dwa import DwaScorer
from spot_vapor.control.telemetry import read_run_log
from spot_vapor.control.window import Planner
from spot_vapor.core.types import NUM_JOINTS, BackendError, RobotState, Scan
from spot_vapor.perception.observation import Observation

N, BETA = 40, 0.25


def config(**control):
    return from_dict(Config, {"control": control} if control else {})


def obs(stability=(0.0, 0.0), mean_intensity=None, intensity_valid=True, goal=(5.0, 0.0), t=0.0, maps=None):
    mi = np.full((N, N), np.nan, np.float32) if mean_intensity is None else mean_intensity
    return Observation(maps=np.zeros((3, N, N), np.float32) if maps is None else maps, mean_intensity=mi,
                       stability=np.asarray(stability, np.float32), goal_body=np.asarray(goal, float),
                       velocity=np.zeros(3), time_s=t, intensity_valid=intensity_valid)


# ------------------------------------------------------------------------------------------------ window


@pytest.mark.parametrize("holonomic", [True, False])
@pytest.mark.parametrize("current", [(0.0, 0.0, 0.0), (0.6, 0.2, -0.5), (-0.6, -0.5, 0.7), (0.3, 0.0, 0.1)])
def test_window_respects_acceleration_and_velocity_limits(current, holonomic):
    cfg = config().control
    cands = Planner(cfg).plan(None, current, holonomic)
    assert cands.dtype == np.float32 and cands.shape[1] == 3
    assert np.any(np.all(cands == 0, axis=1)), "zero velocity must always be a candidate"
    moving = cands[~np.all(cands == 0, axis=1)]
    a, alpha, dt = cfg.window.linear_accel, cfg.window.angular_accel, cfg.window.dt_s
    c = np.asarray(current)
    assert np.all(np.abs(moving[:, 0] - c[0]) <= a * dt + 1e-5)
    assert np.all((moving[:, 0] >= cfg.limits.vx_min - 1e-6) & (moving[:, 0] <= cfg.limits.vx_max + 1e-6))
    if holonomic:
        assert np.all(moving[:, 2] == 0)
        assert np.all(np.abs(moving[:, 1] - c[1]) <= a * dt + 1e-5)
        assert np.all(np.abs(moving[:, 1]) <= cfg.limits.vy_max + 1e-6)
    else:
        assert np.all(moving[:, 1] == 0)
        assert np.all(np.abs(moving[:, 2] - c[2]) <= alpha * dt + 1e-5)
        assert np.all(np.abs(moving[:, 2]) <= cfg.limits.wz_max + 1e-6)


def test_window_grid_resolution_comes_from_config():
    cfg = config(window={"samples_vx": 3, "samples_wz": 5}).control
    cands = Planner(cfg).plan(None, (0.0, 0.0, 0.0), False)
    assert len(np.unique(cands[:, 0])) == 3 and len(np.unique(cands[:, 2])) == 5


def test_window_from_standstill_spans_half_a_metre_per_second():
    cfg = config().control  # 1 m/s^2 * 0.5 s
    cands = Planner(cfg).plan(None, (0.0, 0.0, 0.0), True)
    assert cands[:, 0].max() == pytest.approx(0.5) and cands[:, 0].min() == pytest.approx(-0.5)


# --------------------------------------------------------------------------------------------- context


def vine_intensity(value=0.6 * 255, radius=1.5):
    mi = np.full((N, N), np.nan, np.float32)
    mi[a2_mask(N, BETA, radius)] = value
    return mi


def test_context_switch_needs_both_stability_and_intensity():
    cfg = config(context={"gamma": 1.0, "min_dwell_s": 0.0}).control.context
    sw = ContextSwitch(cfg, BETA)
    assert sw.update(obs((0.8, 0.8), vine_intensity())).holonomic          # |s| = 1.13 > 1, vine band
    assert not sw.update(obs((0.5, 0.5), vine_intensity())).holonomic      # unstable enough? no
    assert not sw.update(obs((0.8, 0.8), vine_intensity(0.9 * 255))).holonomic   # too bright (tree)
    assert not sw.update(obs((0.8, 0.8), vine_intensity(0.3 * 255))).holonomic   # too dim (grass)
    assert not sw.update(obs((0.8, 0.8), None)).holonomic                  # no returns at all


def test_context_switch_boundaries_are_exactly_as_documented():
    cfg = config(context={"gamma": 1.0, "min_dwell_s": 0.0, "min_fraction": 0.5}).control.context
    sw = ContextSwitch(cfg, BETA)
    # stability: strict >
    assert not sw.condition(obs((1.0, 0.0), vine_intensity())).condition
    assert sw.condition(obs((1.0 + 1e-4, 0.0), vine_intensity())).condition
    # intensity band inclusive at both ends
    assert sw.condition(obs((2, 0), vine_intensity(0.5 * 255))).condition
    assert sw.condition(obs((2, 0), vine_intensity(0.75 * 255))).condition
    assert not sw.condition(obs((2, 0), vine_intensity(0.5 * 255 - 0.01))).condition
    assert not sw.condition(obs((2, 0), vine_intensity(0.75 * 255 + 0.01))).condition
    # fraction >= min_fraction over the A_2 cells with returns: exactly half in band holds, one fewer does not
    mask = a2_mask(N, BETA, 1.5)
    cells = np.argwhere(mask)
    mi = np.full((N, N), np.nan, np.float32)
    half = len(cells) // 2
    for k, (l, m) in enumerate(cells):
        mi[l, m] = 0.6 * 255 if k < half else 0.95 * 255
    assert len(cells) % 2 == 0
    assert sw.condition(obs((2, 0), mi)).intensity_fraction == pytest.approx(0.5)
    assert sw.condition(obs((2, 0), mi)).condition
    l, m = cells[0]
    mi[l, m] = 0.95 * 255
    assert not sw.condition(obs((2, 0), mi)).condition
    # cells outside A_2 do not count
    outside = np.full((N, N), 0.95 * 255, np.float32)
    outside[mask] = 0.6 * 255
    assert sw.condition(obs((2, 0), outside)).intensity_fraction == 1.0


def test_context_switch_a2_is_the_1_5_m_disc():
    mask = a2_mask(N, BETA, 1.5)
    xs = (np.arange(N) - N / 2 + 0.5) * BETA
    l, m = np.nonzero(mask)
    assert np.all(np.hypot(xs[l], xs[m]) <= 1.5)
    assert mask[N // 2 + 5, N // 2] and not mask[N // 2 + 6, N // 2]   # 1.375 m in, 1.625 m out


def test_context_switch_without_intensity_falls_back_to_stability():
    cfg = config(context={"gamma": 1.0, "min_dwell_s": 0.0}).control.context
    assert ContextSwitch(cfg, BETA).update(obs((2, 0), None, intensity_valid=False)).holonomic
    assert not ContextSwitch(cfg, BETA).update(obs((0.5, 0), None, intensity_valid=False)).holonomic
    cfg2 = config(context={"gamma": 1.0, "min_dwell_s": 0.0, "no_intensity": "nonholonomic"}).control.context
    assert not ContextSwitch(cfg2, BETA).update(obs((2, 0), None, intensity_valid=False)).holonomic


def test_context_switch_dwell_time_holds_a_mode():
    cfg = config(context={"gamma": 1.0, "min_dwell_s": 1.0}).control.context
    sw = ContextSwitch(cfg, BETA)
    assert not sw.update(obs((0, 0), t=0.0)).holonomic
    assert sw.update(obs((2, 0), vine_intensity(), t=1.0)).holonomic      # held non-holonomic for 1 s: may switch
    assert sw.update(obs((0, 0), t=1.5)).holonomic                        # must dwell until t = 2.0
    assert not sw.update(obs((0, 0), t=2.0)).holonomic


def test_context_config_rejects_bad_band():
    with pytest.raises(ConfigError, match="control.context.intensity_low"):
        config(context={"intensity_low": 0.8, "intensity_high": 0.7})


# ------------------------------------------------------------------------------------------------ scorers


def test_best_index_is_argmax_and_ignores_non_finite():
    assert best_index(np.array([1.0, 5.0, -2.0])) == 1
    assert best_index(np.array([np.nan, 0.5, np.inf * 0])) == 1
    assert best_index(np.array([np.nan, np.nan])) is None


def test_registry_builds_builtins_and_rejects_unknown():
    cfg = config()
    assert make_scorer("dwa", cfg).name == "dwa"
    assert make_scorer("goal", cfg).name == "goal"
    with pytest.raises(UnknownScorerError):
        make_scorer("teleport", cfg)


def test_rollout_turns_a_quarter_circle():
    xy, yaw = rollout(np.array([[math.pi / 4, 0, math.pi / 4]]), 2.0, 200)   # r = 1 m, 90 degrees in 2 s
    assert yaw[0, -1] == pytest.approx(math.pi / 2)
    assert xy[0, -1] == pytest.approx([1.0, 1.0], abs=1e-3)


def height_map_with_wall(x_m=1.5, half_width_m=1.0, height_m=1.0, full_scale=2.0):
    maps = np.zeros((3, N, N), np.float32)
    l = int(math.floor(x_m / BETA)) + N // 2
    m0, m1 = int(math.floor(-half_width_m / BETA)) + N // 2, int(math.floor(half_width_m / BETA)) + N // 2
    maps[1, l, m0:m1 + 1] = 100.0 * height_m / full_scale
    return maps


def test_dwa_goes_straight_on_open_ground_and_avoids_a_wall():
    cfg = config()
    dwa = DwaScorer(cfg)
    planner = Planner(cfg.control)
    cands = planner.plan(None, (0.5, 0, 0), False)
    best = cands[best_index(dwa.score(obs(goal=(6, 0)), cands))]
    assert best[0] > 0.4 and abs(best[2]) < 0.2
    scores = dwa.score(obs(goal=(6, 0), maps=height_map_with_wall()), cands)
    best = cands[best_index(scores)]
    straight = np.argmin(np.abs(cands[:, 2]) + np.abs(cands[:, 0] - 0.7))
    assert scores[straight] < -1e5, "driving straight into the wall must score as a collision"
    assert abs(best[2]) > 0.2 or best[0] < 0.3
    # a low obstacle (below the 2D-LiDAR threshold) is invisible to DWA
    low = dwa.score(obs(goal=(6, 0), maps=height_map_with_wall(height_m=0.2)), cands)
    assert low[straight] > 0


def test_goal_scorer_prefers_progress():
    cfg = config()
    cands = Planner(cfg.control).plan(None, (0, 0, 0), True)
    best = cands[best_index(make_scorer("goal", cfg).score(obs(goal=(0, 5)), cands))]
    assert best[1] == pytest.approx(0.5) and best[0] == pytest.approx(0.0)


# ------------------------------------------------------------------------------------------------ admissible (V_a)

def intensity_with_trunk(x_m=1.5, y_m=0.0, value=230.0, background=60.0):
    """Mean-intensity map: grass-like returns everywhere, one 0.5 m trunk block centred at (x_m, y_m)."""
    mi = np.full((N, N), background, np.float32)
    r, c = int(math.floor(x_m / BETA)) + N // 2, int(math.floor(y_m / BETA)) + N // 2
    mi[r - 1:r + 1, c - 1:c + 1] = value
    return mi


def test_planner_drops_candidates_that_reach_a_trunk_before_stopping():
    cfg = config()
    planner = Planner(cfg.control, BETA)
    bare = planner.plan(None, (0.5, 0, 0), False)
    cands = planner.plan(obs(mean_intensity=intensity_with_trunk()), (0.5, 0, 0), False)
    straight = lambda c: [tuple(v) for v in c if v[0] > 0.6 and abs(v[2]) < 1e-6]  # noqa: E731
    assert straight(bare) and not straight(cands), "full speed at a trunk 1.5 m ahead cannot stop in time"
    assert len(cands) < len(bare)
    assert any(np.all(np.abs(v) < 1e-9) for v in cands), "stopping is always admissible"
    # the same block at bush or vine intensity (below 0.75 i_m) is vegetation: nothing is dropped
    soft = planner.plan(obs(mean_intensity=intensity_with_trunk(value=160.0)), (0.5, 0, 0), False)
    assert len(soft) == len(bare)
    # far enough away, full speed is admissible again (0.5 s + 0.7 s of braking at 0.7 m/s is < 1 m)
    far = planner.plan(obs(mean_intensity=intensity_with_trunk(x_m=3.5)), (0.5, 0, 0), False)
    assert straight(far)


def test_admissibility_lets_the_robot_back_away_from_a_trunk_it_already_touches():
    cfg = config()
    cands = Planner(cfg.control, BETA).plan(obs(mean_intensity=intensity_with_trunk(x_m=0.6)), (0, 0, 0), False)
    assert any(v[0] < -0.2 for v in cands)
    assert not any(v[0] > 0.2 for v in cands)


def test_admissible_overlap_is_the_exact_distance_to_every_solid_cell_also_at_the_map_edge():
    """The filter searches only the cells near each traced point (90 ms -> 2 ms a tick); it must agree with the
    brute-force distance from every footprint centre to every solid cell centre, also where an arc runs off a
    small map past solid cells on its edge."""
    from spot_vapor.control.admissible import SOLID_CELL_RADIUS, AdmissibleFilter
    from spot_vapor.perception.costmaps import cell_centers

    cfg = config()
    adm = AdmissibleFilter(cfg.control, BETA)
    reach = SOLID_CELL_RADIUS * BETA + cfg.control.admissible.footprint_radius_m
    rng = np.random.default_rng(0)
    edge = np.ones((8, 8), bool)
    edge[1:-1, 1:-1] = False
    for n, where, density in ((N, np.ones((N, N), bool), 0.03), (N, np.ones((N, N), bool), 0.1), (8, edge, 0.3)):
        solid = where & (rng.random((n, n)) < density)
        cands = np.c_[rng.uniform(-0.5, 0.8, 300), rng.uniform(-0.5, 0.5, 300), rng.uniform(-0.7, 0.7, 300)]
        along, now = adm.overlap(solid, cands)
        xs, ys = cell_centers(n, BETA)
        rows, cols = np.nonzero(solid)
        centres_xy = np.stack([xs[rows], ys[cols]], axis=1)                                     # (S, 2)

        def brute(points):                                                                      # (..., 2)
            d = np.sqrt(((points[..., None, :] - centres_xy) ** 2).sum(-1)).min(-1)
            return np.maximum(reach - d, 0.0)

        xy, yaw = rollout(cands, adm.stopping_horizon(cands), 20.0)
        ox = adm.offsets[None, None, :]
        traced = np.stack([xy[..., :1] + ox * np.cos(yaw)[..., None], xy[..., 1:] + ox * np.sin(yaw)[..., None]], -1)
        expected = brute(traced)                                                                # (K, T, C)
        finite = np.isfinite(along)          # +inf: the arc enters a solid cell (a separate rule)
        assert finite.sum() >= 100 and (along[finite] > 0).sum() >= 5     # overlapping arcs among them
        np.testing.assert_array_equal(along[finite], expected.max(axis=(1, 2))[finite])
        here = np.stack([adm.offsets, np.zeros_like(adm.offsets)], axis=-1)
        assert now == brute(here).max()
    off_map = (np.abs(traced) >= 4 * BETA).any(axis=-1)
    decided_off_map = expected.max(axis=(1, 2)) > np.where(off_map, 0.0, expected).max(axis=(1, 2))
    assert (decided_off_map & finite).any(), "some arcs come closest to an edge cell after leaving the map"
    along, now = adm.overlap(solid, np.zeros((0, 3)))                  # no candidates: nothing to trace
    assert along.shape == (0,) and now == brute(here).max()


def test_admissibility_can_be_switched_off():
    cfg = from_dict(Config, {"control": {"admissible": {"enabled": False}}})
    planner = Planner(cfg.control, BETA)
    assert len(planner.plan(obs(mean_intensity=intensity_with_trunk()), (0.5, 0, 0), False)) == \
        len(planner.plan(None, (0.5, 0, 0), False))
    with pytest.raises(ConfigError, match="control.admissible.solid_intensity"):
        from_dict(Config, {"control": {"admissible": {"solid_intensity": 1.5}}})


# ------------------------------------------------------------------------------------------------ safety


def state(t=0.0, **kw):
    base = dict(time_s=t, x=0.0, y=0.0, yaw=0.0, vx=0.0, vy=0.0, wz=0.0, joint_position=np.zeros(NUM_JOINTS),
                joint_velocity=np.zeros(NUM_JOINTS), joint_load=np.zeros(NUM_JOINTS),
                foot_contact=np.ones(4, bool), battery_current_a=5.0, battery_voltage_v=58.0)
    base.update(kw)
    return RobotState(**base)


def test_safety_zeroes_on_stale_nan_or_missing_data_and_clamps_otherwise():
    s = Safety(config().control)
    scan = Scan(np.zeros((1, 4)), time_s=10.0)
    assert s.input_problem(state(10.0), scan, 10.1) is None
    assert s.input_problem(state(9.0), scan, 10.0) == "stale_state"
    assert s.input_problem(state(10.0), Scan(np.zeros((1, 4)), time_s=9.0), 10.0) == "stale_scan"
    assert s.input_problem(state(10.0), None, 10.0) == "no_scan"
    assert s.input_problem(state(10.0, vx=math.nan), scan, 10.0) == "nonfinite_state"
    cmd, why = s.filter([0.5, 0.1, 0.2], "stale_scan")
    assert np.all(cmd == 0) and why == "stale_scan"
    cmd, why = s.filter([math.nan, 0.1, 0.2])
    assert np.all(cmd == 0) and why == "nonfinite_command"
    cmd, why = s.filter([5.0, -5.0, 5.0])
    assert why is None and list(cmd) == pytest.approx([0.7, -0.5, 0.7])


# ----------------------------------------------------------------------------------- loop (test double)


class KinematicBackend:
    """Test double: a point robot that follows the last command exactly until it expires; time passes on sleep.

    Knobs: ``scan_lag_s`` (scan timestamps lag behind), ``nan_after`` (state turns NaN after t), ``fail_after``
    (read_state raises BackendError after t), ``stall`` (measured speed stays 0: entrapment), ``solid_at_x``,
    ``soft_wall_at_x`` (the body cannot pass x, yet reports the commanded speeds: pressed into a bush, trotting).
    """

    name = "kinematic-double"
    velocity_limits = (1.0, 0.6, 1.2)   # what it clamps a command to, as both backends do

    def __init__(self, scan_lag_s=0.0, nan_after=None, fail_after=None, stall=False, solid_at_x=None, on_tick=None,
                 soft_wall_at_x=None):
        self.t, self.x, self.y, self.yaw = 0.0, 0.0, 0.0, 0.0
        self.cmd, self.expiry = np.zeros(3), 0.0
        self.sent, self.stops = [], 0
        self.scan_lag_s, self.nan_after, self.fail_after = scan_lag_s, nan_after, fail_after
        self.stall, self.solid_at_x, self.on_tick = stall, solid_at_x, on_tick
        self.soft_wall_at_x = soft_wall_at_x

    def stand(self):
        pass

    def send_velocity(self, vx, vy, wz, duration_s):
        limits = np.array(self.velocity_limits)
        self.cmd, self.expiry = np.clip([vx, vy, wz], -limits, limits), self.t + duration_s
        self.sent.append((self.t, vx, vy, wz))

    def _vel(self):
        return np.zeros(3) if (self.stall or self.t >= self.expiry) else self.cmd

    def read_state(self):
        if self.fail_after is not None and self.t >= self.fail_after:
            raise BackendError("lost the robot")
        v = self._vel()
        vx = math.nan if (self.nan_after is not None and self.t >= self.nan_after) else v[0]
        solid = "tree" if (self.solid_at_x is not None and self.x >= self.solid_at_x) else None
        return state(self.t, x=self.x, y=self.y, yaw=self.yaw, vx=vx, vy=v[1], wz=v[2], solid_contact=solid)

    def read_scan(self):
        return Scan(np.array([[3.0, 3.0, 0.0, 20.0]]), time_s=self.t - self.scan_lag_s)

    def now(self):
        return self.t

    def sleep(self, d):
        steps = max(1, int(round(d / 0.01)))
        for _ in range(steps):
            v = self._vel()
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            self.x += (c * v[0] - s * v[1]) * d / steps
            self.y += (s * v[0] + c * v[1]) * d / steps
            self.yaw += v[2] * d / steps
            self.t += d / steps
            if self.soft_wall_at_x is not None:
                self.x = min(self.x, self.soft_wall_at_x)
        if self.on_tick:
            self.on_tick(self)

    def stop(self):
        self.stops += 1
        self.cmd = np.zeros(3)

    def close(self):
        self.stop()


class RandomScores(Scorer):
    """Random scores each tick, remembered, so the test knows which candidate the argmax is."""

    name = "random"

    def __init__(self):
        self.rng = np.random.default_rng(0)
        self.calls = []

    def score(self, o, candidates):
        scores = self.rng.normal(size=len(candidates))
        self.calls.append((candidates.copy(), scores))
        return scores


def test_loop_sends_the_argmax_candidate():
    be = KinematicBackend()
    scorer = RandomScores()
    run_trial(be, (100.0, 0.0), scorer, config(decision_period_s=0.0), time_limit_s=2.0, handle_signals=False)
    sent = np.array([s[1:] for s in be.sent])
    assert len(sent) == len(scorer.calls) >= 15
    for (cands, scores), cmd in zip(scorer.calls, sent):
        assert cmd == pytest.approx(cands[np.argmax(scores)].astype(float), abs=1e-6)
        assert not cmd == pytest.approx(cands[np.argmin(scores)].astype(float), abs=1e-6)


def test_loop_holds_each_decision_for_one_transition():
    """The critic scores 0.5 s actions: at 10 Hz a decision is made every 5th tick and held in between."""
    be = KinematicBackend()
    scorer = RandomScores()
    run_trial(be, (100.0, 0.0), scorer, config(), time_limit_s=3.0, handle_signals=False)
    sent = np.array([s[1:] for s in be.sent])
    assert len(sent) >= 25 and len(scorer.calls) == pytest.approx(len(sent) / 5, abs=1)
    for k, (cands, scores) in enumerate(scorer.calls):
        block = sent[5 * k:5 * k + 5]
        assert np.all(block == block[0]) and block[0] == pytest.approx(cands[np.argmax(scores)], abs=1e-6)


def test_a_held_decision_ends_early_when_it_stops_being_admissible_or_the_plane_changes():
    from spot_vapor.control.loop import HeldDecision

    planner = Planner(config().control, BETA)
    hold = HeldDecision(np.array([0.7, 0.0, 0.0]), "nonholonomic", False, until_s=1.0)
    assert hold.still_valid(0.5, False, obs(), planner, policy=False)
    assert not hold.still_valid(1.0, False, obs(), planner, policy=False)            # the period is over
    assert not hold.still_valid(0.5, True, obs(), planner, policy=False)             # the switch went holonomic
    trunk = obs(mean_intensity=intensity_with_trunk())
    assert not hold.still_valid(0.5, False, trunk, planner, policy=False)            # a trunk appeared ahead


def test_loop_reaches_a_goal_and_reports_metrics(tmp_path):
    be = KinematicBackend()
    res = run_trial(be, (4.0, 0.0), make_scorer("goal", config()), config(), log_dir=tmp_path, seed=3,
                    handle_signals=False)
    assert res.outcome == "reached"
    assert res.final_goal_distance_m <= 1.0
    assert 3.0 <= res.path_length_m <= 3.5 and res.normalized_path_length == pytest.approx(res.path_length_m / 4)
    assert res.mean_current_a == pytest.approx(5.0)
    assert be.stops >= 1
    header, ticks, result = read_run_log(res.log_path)
    assert header["seed"] == 3 and header["config"]["control"]["rate_hz"] == 10.0
    assert len(ticks) == res.ticks and result["outcome"] == "reached"
    assert {"cmd", "mode", "score", "ms", "x", "y"} <= set(ticks[0])
    assert res.plot_path and os.path.getsize(res.plot_path) > 1000


def test_loop_uses_backend_time_only():
    be = KinematicBackend()
    res = run_trial(be, (100.0, 0.0), make_scorer("goal", config()), config(), time_limit_s=3.0,
                    handle_signals=False)
    assert res.outcome == "timeout" and res.time_s == pytest.approx(3.0, abs=0.11)
    times = np.array([s[0] for s in be.sent])
    assert np.allclose(np.diff(times), 0.1)   # 10 Hz in backend time


def test_loop_zeroes_commands_on_stale_scan():
    be = KinematicBackend(scan_lag_s=1.0)
    res = run_trial(be, (5.0, 0.0), make_scorer("goal", config()), config(), time_limit_s=1.0, handle_signals=False)
    assert all(s[1:] == (0.0, 0.0, 0.0) for s in be.sent)
    assert res.safety_stops.get("stale_scan", 0) == len(be.sent)


def test_loop_zeroes_commands_on_nan_state():
    be = KinematicBackend(nan_after=0.5)
    run_trial(be, (50.0, 0.0), make_scorer("goal", config()), config(), time_limit_s=1.5, handle_signals=False)
    after = [s for s in be.sent if s[0] >= 0.55]
    assert after and all(s[1:] == (0.0, 0.0, 0.0) for s in after)
    assert any(s[1] > 0 for s in be.sent if s[0] < 0.5)


def test_loop_stops_on_backend_error():
    be = KinematicBackend(fail_after=0.5)
    res = run_trial(be, (50.0, 0.0), make_scorer("goal", config()), config(), handle_signals=False)
    assert res.outcome == "error" and "lost the robot" in res.message
    assert be.stops >= 1


def test_loop_collision_and_entrapment_outcomes():
    res = run_trial(KinematicBackend(solid_at_x=1.0), (5.0, 0.0), make_scorer("goal", config()), config(),
                    handle_signals=False)
    assert res.outcome == "collision"
    res = run_trial(KinematicBackend(stall=True), (5.0, 0.0), make_scorer("goal", config()), config(),
                    handle_signals=False)
    assert res.outcome == "entrapped" and res.time_s < 4.0


def test_a_robot_pressed_into_vegetation_is_entrapped_though_its_speeds_look_normal():
    """Trotting against a bush: the measured speeds are the commanded ones, the body goes nowhere. Entrapment is
    judged on where the body got to, so the trial ends entrapped after the 2 s window (before recovery's 3 s)."""
    res = run_trial(KinematicBackend(soft_wall_at_x=1.0), (5.0, 0.0), make_scorer("goal", config()), config(),
                    handle_signals=False, time_limit_s=12.0)
    assert res.outcome == "entrapped" and res.recoveries == 0, res.message
    assert "commanded motion" in res.message


def test_entrapment_is_judged_on_net_motion_not_on_jittering_rates():
    """Turning in place held by vines: the gait's yaw jitter (1.5 Hz, +-0.1 rad) keeps the instantaneous rate well
    above 10 % of the command while the body turns by 5 %."""
    from spot_vapor.control.outcome import EntrapmentDetector

    command, dt = (0.0, 0.0, 0.6), 0.1

    def run(net_rate, detector=None):
        detector = detector or EntrapmentDetector()
        return [detector.update(k * dt, command, (0.0, 0.0, net_rate * k * dt + 0.1 * math.sin(3 * math.pi * k * dt)))
                for k in range(40)]

    held = run(0.03)
    assert not any(held[:20]) and held[-1]                     # judged once the 2 s window is full
    assert not any(run(0.55))
    still = EntrapmentDetector()                                # no command: nothing to judge
    assert not any(still.update(k * dt, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) for k in range(40))
    assert not EntrapmentDetector().update(0.0, command, (math.nan, 0.0, 0.0))


def test_a_robot_that_follows_a_turn_and_a_turn_back_is_not_entrapped():
    """Commanded right at 0.7 rad/s, then left, then backing off: the body does just that. The commands ask for
    little net turn and the body gives it; what they ask for is their dead reckoning, not their mean magnitude."""
    from spot_vapor.control.outcome import EntrapmentDetector

    detector, yaw, x, dt = EntrapmentDetector(), 0.0, 0.0, 0.1
    commands = [(0.0, 0.0, -0.7)] * 10 + [(0.0, 0.0, 0.14)] * 10 + [(-0.38, 0.0, 0.56)] * 5 + [(0.0, 0.0, 0.0)] * 20
    for k, (vx, _, wz) in enumerate(commands, 1):
        yaw, x = yaw + wz * dt, x + vx * dt
        assert not detector.update(k * dt, (vx, 0.0, wz), (x, 0.0, yaw)), k


def test_drive_clamps_the_command_to_the_backend_s_limits_and_judges_entrapment_on_what_it_sent():
    from spot_vapor.commands.drive import drive

    summary = drive(KinematicBackend(), (100.0, 0.0, -5.0), 3.0)
    assert summary["command"] == {"vx": 1.0, "vy": 0.0, "wz": -1.2} and summary["clamped"]
    assert summary["requested"] == {"vx": 100.0, "vy": 0.0, "wz": -5.0}
    assert not summary["entrapped"] and summary["distance_m"] > 2.0
    assert not drive(KinematicBackend(), (0.5, 0.0, 0.0), 1.0)["clamped"]
    assert drive(KinematicBackend(stall=True), (0.5, 0.0, 0.0), 3.0)["entrapped"]


def test_a_robot_pressed_into_vegetation_backs_away_and_marks_the_spot():
    """Trotting against a bush: speeds look normal, the body goes nowhere. The loop's recovery backs away (here with
    an entrapment window longer than the trial, so that the recovery shows)."""
    from spot_vapor.perception.observation import Perception

    be, perception = KinematicBackend(soft_wall_at_x=1.0), Perception(config().perception)
    patient = config(entrapment_window_s=60.0)
    res = run_trial(be, (5.0, 0.0), make_scorer("goal", patient), patient, handle_signals=False,
                    time_limit_s=12.0, perception=perception)
    assert res.outcome == "timeout" and res.recoveries >= 1
    memory = perception.memory
    (j, i, _), (fj, fi, _) = memory.frame.index(1.8, 0.0), memory.frame.index(3.0, 0.0)
    assert memory.stuck[j, i] and not memory.stuck[fj, fi], "the strip just ahead of the body is remembered"
    sent = np.array([s[1:] for s in be.sent])
    backing = sent[np.array(res.modes) == "recovery"]
    assert len(backing) >= 10 and np.all(backing[:, 0] < 0) and np.all(backing[:, 2] == 0)
    off = run_trial(KinematicBackend(soft_wall_at_x=1.0), (5.0, 0.0), make_scorer("goal", config()),
                    config(recovery={"enabled": False}, entrapment_window_s=60.0), handle_signals=False,
                    time_limit_s=12.0)
    assert off.recoveries == 0 and "recovery" not in off.modes


def test_in_the_system_setting_every_method_follows_the_route_and_in_the_local_one_none():
    class GoalSeen(Scorer):
        name = "goal-seen"

        def __init__(self):
            self.goals = []

        def score(self, o, candidates):
            self.goals.append(o.goal_body.copy())
            return np.zeros(len(candidates))

    class PolicyGoalSeen(GoalSeen):
        def act(self, o):
            self.goals.append(o.goal_body.copy())
            return np.zeros(3)

    lookahead = config().control.route.lookahead_m
    for setting in ("system", "local"):
        planner_method, policy = GoalSeen(), PolicyGoalSeen()
        results = [run_trial(KinematicBackend(), (20.0, 0.0), scorer, config(), time_limit_s=0.5,
                             handle_signals=False, setting=setting) for scorer in (planner_method, policy)]
        for scorer, result in zip((planner_method, policy), results):
            if setting == "system":     # the route's sub-goal, and the route for the plot: robot to goal
                assert np.hypot(*scorer.goals[0]) == pytest.approx(lookahead, abs=0.3)
                route = result.route
                assert len(route) >= 2 and np.hypot(*(route[-1] - [20.0, 0.0])) < 0.3 and np.hypot(*route[0]) < 0.3
            else:
                assert scorer.goals[0] == pytest.approx([20.0, 0.0], abs=1e-6)
                assert len(result.route) == 0
    with pytest.raises(ValueError, match="setting"):
        run_trial(KinematicBackend(), (20.0, 0.0), GoalSeen(), config(), handle_signals=False, setting="global")


def test_a_method_that_chooses_to_stand_still_is_counted_as_freezing():
    class StandStill(Scorer):
        name = "stand"

        def score(self, o, candidates):
            return -np.abs(candidates).sum(axis=1)

    frozen = run_trial(KinematicBackend(), (5.0, 0.0), StandStill(), config(), handle_signals=False, time_limit_s=3.0)
    assert frozen.outcome == "timeout" and frozen.freezing_fraction == pytest.approx(1.0)
    assert frozen.summary()["freezing_fraction"] == pytest.approx(1.0)
    walking = run_trial(KinematicBackend(), (5.0, 0.0), make_scorer("goal", config()), config(), handle_signals=False)
    assert walking.outcome == "reached" and walking.freezing_fraction < 0.1


def test_no_planner_method_leaves_the_geofence_even_for_a_goal_beyond_it():
    """A goal 20 m ahead, the fence 4 m ahead of the start: the planner stops short of the fence in both settings,
    where without the fence it walks on."""
    from spot_vapor.perception.geofence import Geofence

    fence = Geofence(np.array([[-3.0, -3.0], [4.0, -3.0], [4.0, 3.0], [-3.0, 3.0]]))
    for setting in ("system", "local"):
        be = KinematicBackend()
        res = run_trial(be, (20.0, 0.0), make_scorer("goal", config()), config(), handle_signals=False,
                        time_limit_s=12.0, setting=setting, geofence=fence)
        assert res.outcome == "timeout" and res.trajectory[:, 0].max() < 4.0 - 0.3
        assert res.trajectory[:, 0].max() > 2.0, "it went as far as it could"
    free = run_trial(KinematicBackend(), (20.0, 0.0), make_scorer("goal", config()), config(), handle_signals=False,
                     time_limit_s=12.0)
    assert free.trajectory[:, 0].max() > 6.0


def test_loop_policy_action_is_clipped_to_limits_not_window():
    class Bang(Policy):
        name = "bang"

        def score(self, o, c):
            return np.zeros(len(c))

        def act(self, o):
            return np.array([3.0, 0.0, -3.0])

    be = KinematicBackend()
    res = run_trial(be, (50.0, 0.0), Bang(), config(), time_limit_s=0.5, handle_signals=False)
    assert be.sent[1][1:] == pytest.approx((0.7, 0.0, -0.7))
    assert set(res.modes) <= {"policy", "stopped"} and res.mode_switches == 0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_stop_the_robot_cleanly(signum):
    before = signal.getsignal(signum)

    def interrupt(be):
        if be.t > 0.5 and not getattr(be, "sent_signal", False):
            be.sent_signal = True
            os.kill(os.getpid(), signum)

    be = KinematicBackend(on_tick=interrupt)
    assert threading.current_thread() is threading.main_thread()
    res = run_trial(be, (50.0, 0.0), make_scorer("goal", config()), config())
    assert res.outcome == "stopped" and signal.Signals(signum).name in res.message
    assert be.stops >= 1 and res.time_s < 1.0
    assert be.cmd.tolist() == [0.0, 0.0, 0.0]          # the last thing the robot heard was stop()
    assert signal.getsignal(signum) is before            # handler restored


def test_a_scorer_exception_still_stops_the_robot(tmp_path):
    class Broken(Scorer):
        name = "broken"

        def score(self, o, c):
            raise ZeroDivisionError("bug")

    be = KinematicBackend()
    with pytest.raises(ZeroDivisionError):
        run_trial(be, (5.0, 0.0), Broken(), config(), log_dir=tmp_path, handle_signals=False)
    assert be.stops >= 1
    _, _, result = read_run_log(next(tmp_path.glob("*.jsonl")))
    assert result["outcome"] == "error"


def test_goal_relative_to_a_rotated_start():
    be = KinematicBackend()
    be.x, be.y, be.yaw = 2.0, 1.0, math.pi / 2
    res = run_trial(be, (3.0, 0.0), make_scorer("goal", config()), config(), handle_signals=False)
    assert res.outcome == "reached"
    assert res.goal_xy == pytest.approx((2.0, 4.0))   # 3 m "forward" = +y in odom


def test_run_log_survives_a_torn_last_line_and_never_overwrites(tmp_path):
    be = KinematicBackend()
    first = run_trial(be, (2.0, 0.0), make_scorer("goal", config()), config(), log_dir=tmp_path, log_name="trial",
                      handle_signals=False, plot=False)
    second = run_trial(KinematicBackend(), (2.0, 0.0), make_scorer("goal", config()), config(), log_dir=tmp_path,
                       log_name="trial", handle_signals=False, plot=False)
    assert first.log_path != second.log_path and second.log_path.endswith("trial-2.jsonl")
    with open(first.log_path, "a") as f:
        f.write('{"type":"tick","tick":99,"x":')          # a crash mid-write
    header, ticks, result = read_run_log(first.log_path)
    assert header["format"] == "spot-vapor-run-log/1" and len(ticks) == first.ticks and result["outcome"] == "reached"
    bad = tmp_path / "other.jsonl"
    bad.write_text('{"type":"header","format":"something-else/1"}\n')
    with pytest.raises(ConfigError, match="other.jsonl"):
        read_run_log(bad)


def test_suggested_gamma_clears_every_bare_ground_reading_and_the_margin_over_its_p95():
    """docs/control.md's calibration rule: Gamma = 1.5 x the highest bare-ground p95 of |S_p|, raised above the
    highest bare-ground |S_p| seen at all, rounded up to a 0.05 step. Vine readings never move it."""
    from spot_vapor.control.calibration import suggest_gamma

    def result(world, p95, peak):
        return {"world": world, "norm_p95": p95, "norm_max": peak}

    vines = result("test-vine", 73.0, 120.0)
    # The documented measurement: p95 0.55 (1.5 x -> 0.83), a 0.92 peak on turning from standing -> 0.95.
    assert suggest_gamma([result("test-bare", 0.55, 0.92), result("test-bush", 0.35, 0.6), vines]) == 0.95
    # Without a high peak the margin over p95 decides: 1.5 x 0.4 = 0.6 -> the next step above, 0.65.
    assert suggest_gamma([result("test-bare", 0.4, 0.5), vines]) == 0.65
    # The bush world's bare start area counts as bare ground.
    assert suggest_gamma([result("test-bare", 0.2, 0.3), result("test-bush", 0.3, 1.31), vines]) == 1.35
    with pytest.raises(ValueError, match="bare-ground"):
        suggest_gamma([vines])
