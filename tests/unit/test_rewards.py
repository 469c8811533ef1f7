"""The paper's reward terms (eqs. 7-10) against hand computations."""

import math

import numpy as np
import pytest

from spot_vapor.config.learning import RewardConfig
from spot_vapor.datasets.rewards import neighbourhood_masks, r_energy, r_goal, r_progress, r_veg, total_reward

N, BETA = 40, 0.25


def _cells_within(radius):
    """Hand count: cell (l, m) has its centre at ((l - 20 + 0.5) * 0.25, (m - 20 + 0.5) * 0.25)."""
    cells = []
    for l in range(N):
        for m in range(N):
            x, y = (l - N / 2 + 0.5) * BETA, (m - N / 2 + 0.5) * BETA
            if math.sqrt(x * x + y * y) <= radius:
                cells.append((l, m))
    return cells


def test_r_goal_both_branches():
    cfg = RewardConfig(lambda1=0.1, lambda2=10.0, d_th_m=1.0)
    # far branch: lambda1 * d_tot / d_g = 0.1 * 12 / 4 = 0.3; near branch (d_g <= d_th): lambda2 = 10
    np.testing.assert_allclose(r_goal(np.array([4.0, 1.0, 0.2]), np.array([12.0, 12.0, 12.0]), cfg),
                               [0.3, 10.0, 10.0])
    # at the start of an episode d_g = d_tot: lambda1
    assert r_goal(np.array([15.0]), np.array([15.0]), cfg)[0] == pytest.approx(0.1)


def test_neighbourhoods_are_the_cells_within_each_radius():
    masks = neighbourhood_masks(N, BETA, (0.5, 1.5, 2.5))
    for k, radius in enumerate((0.5, 1.5, 2.5)):
        expected = np.zeros((N, N), bool)
        for l, m in _cells_within(radius):
            expected[l, m] = True
        np.testing.assert_array_equal(masks[k], expected)
    assert masks[0].sum() == 12      # centres at (+-0.125 | +-0.375)^2 within 0.5 m: 4 + 8 cells


def test_r_veg_matches_hand_computation():
    cfg = RewardConfig(eta=(0.03, 0.02, 0.01))
    masks = neighbourhood_masks(N, BETA, cfg.veg_radii_m)
    cmap = np.zeros((N, N))
    # 60 in the four cells touching the robot, 90 in a cell 2 m ahead (inside A_3 only)
    for l, m in ((19, 19), (19, 20), (20, 19), (20, 20)):
        cmap[l, m] = 60.0
    cmap[28, 20] = 90.0                   # centre (2.125, 0.125): 2.13 m
    a1, a2, a3 = (len(_cells_within(r)) for r in (0.5, 1.5, 2.5))
    expected = -(0.03 * 240 / a1 + 0.02 * 240 / a2 + 0.01 * (240 + 90) / a3)
    assert r_veg(cmap[None], masks, cfg)[0] == pytest.approx(expected)
    # a uniform map: -(eta1 + eta2 + eta3) * value
    assert r_veg(np.full((1, N, N), 50.0), masks, cfg)[0] == pytest.approx(-0.06 * 50)
    # denser nearby vegetation costs more than the same vegetation further out (eta1 > eta2 > eta3)
    near, far = np.zeros((N, N)), np.zeros((N, N))
    near[20, 20] = far[28, 20] = 100.0
    assert r_veg(near[None], masks, cfg)[0] < r_veg(far[None], masks, cfg)[0] < 0


def test_r_energy_and_total():
    cfg = RewardConfig(beta1=2.0, beta2=0.5, beta3=1.5, lambda1=0.1, lambda2=10.0, epsilon=0.05, collision_penalty=10.0)
    assert r_energy(np.array([10.0]), cfg)[0] == pytest.approx(-0.5)
    masks = neighbourhood_masks(N, BETA, cfg.veg_radii_m)
    maps = np.full((2, N, N), 20.0)
    total, terms = total_reward(np.array([4.0, 0.5]), np.array([12.0, 12.0]), maps, np.array([10.0, 10.0]),
                                np.array([False, True]), masks, cfg)
    veg = -sum(cfg.eta) * 20.0
    np.testing.assert_allclose(terms[0], [0.3, veg, -0.5, 0.0], rtol=1e-6)
    assert total[0] == pytest.approx(2.0 * 0.3 + 0.5 * veg + 1.5 * -0.5, rel=1e-6)
    assert total[1] == pytest.approx(2.0 * 10.0 + 0.5 * veg + 1.5 * -0.5 - 10.0, rel=1e-6)


def test_progress_shaping_pays_metres_gained_towards_the_goal():
    cfg = RewardConfig(lambda1=0.1, lambda2=10.0, progress_weight=3.0, epsilon=0.0)
    # 0.2 m closer: +0.6; 0.1 m further: -0.3; standing still: 0
    np.testing.assert_allclose(r_progress(np.array([5.0, 5.0, 5.0]), np.array([4.8, 5.1, 5.0]), cfg),
                               [0.6, -0.3, 0.0], atol=1e-12)
    masks = neighbourhood_masks(N, BETA, cfg.veg_radii_m)
    total, terms = total_reward(np.array([4.8]), np.array([12.0]), np.zeros((1, N, N)), np.array([0.0]),
                                np.array([False]), masks, cfg, d_prev=np.array([5.0]))
    np.testing.assert_allclose(terms[0], [0.1 * 12 / 4.8, 0.0, 0.0, 0.6], rtol=1e-6)
    assert total[0] == pytest.approx(0.25 + 0.6, rel=1e-6)


def test_default_rewards_make_a_crash_the_worst_outcome_and_reaching_beat_hovering():
    """The scale argument of RewardConfig's docstring, on its defaults: the collision penalty exceeds the discounted
    cost of 5 s through the heaviest vegetation of the sim dataset (C_i 25 all round: r_veg -10 per transition, the
    dataset's worst) - long enough to leave a patch - and lambda2 (reaching) exceeds hovering just
    outside d_th at the start of a 20 m episode, net of the vegetation-free energy cost of standing (4.3 A)."""
    from spot_vapor.config import load_config

    config = load_config()
    rc, gamma, k = config.learning.rewards, config.learning.gamma, config.learning.dataset.ticks_per_transition
    masks = neighbourhood_masks(N, BETA, rc.veg_radii_m)
    heavy = -k * r_veg(np.full((1, N, N), 25.0), masks, rc)[0] - k * r_energy(np.array([8.0]), rc)[0]
    assert rc.collision_penalty > heavy * (1 - gamma ** 10) / (1 - gamma)
    hover = k * (r_goal(np.array([1.05]), np.array([20.0]), rc)[0] + r_energy(np.array([4.3]), rc)[0])
    assert rc.lambda2 > hover / (1 - gamma)


def test_config_rejects_the_wrong_eta_ordering():
    from spot_vapor.config import ConfigError, from_dict

    with pytest.raises(ConfigError, match="eta"):
        from_dict(RewardConfig, {"eta": [0.01, 0.02, 0.03]}, "cfg.yaml", "learning.rewards")


def _straight_line_return(rc, gamma, k, speed_at, goal_x, band, intensity, rate_hz=10, max_ticks=1500):
    """Discounted return (learning.gamma per k-tick transition, as `spot-vapor dataset` sums and discounts) of
    driving a straight line from x = 0 towards a goal at goal_x, at speed_at(x) m/s, past a band of vegetation
    between world x band[0] and band[1] whose intensity-map cells read ``intensity``. Ends on reaching d_th."""
    masks = neighbourhood_masks(N, BETA, rc.veg_radii_m)
    centres = (np.arange(N) - N / 2 + 0.5) * BETA
    x, total, discount, pending = 0.0, 0.0, 1.0, []
    for _ in range(max_ticks):
        speed = speed_at(x)
        x_next = x + speed / rate_hz
        world_x = centres[:, None] + x_next + 0.0 * centres[None, :]      # cell centres, robot facing +x
        maps = np.where((world_x >= band[0]) & (world_x < band[1]), intensity, 0.0)[None]
        r, _ = total_reward(np.array([goal_x - x_next]), np.array([goal_x]), maps,
                            np.array([7.0 if speed > 0 else 4.3]), np.array([False]), masks, rc,
                            d_prev=np.array([goal_x - x]))
        pending.append(float(r[0]))
        x = x_next
        reached = goal_x - x <= rc.d_th_m
        if len(pending) == k or reached:
            total, discount, pending = total + discount * sum(pending), discount * gamma, []
            if reached:
                break
    return total


def test_default_rewards_pay_for_crossing_dense_vines_to_the_goal_rather_than_waiting_at_their_edge():
    """What stops a trained critic from freezing in front of vegetation: with the shipped weights, crossing a 3 m
    band of vines as dense as the densest 1 % of the sim dataset (C_i 18 all round: r_veg -7 per transition) at
    0.3 m/s, to a goal 10 m beyond it, is worth more than standing 1 m before the band for ever. Pushing 2 m through
    a bush (C_i 30, 0.1 m/s) still loses to a 3 m detour over open ground, so vegetation keeps its price."""
    from spot_vapor.config import load_config

    config = load_config()
    rc, gamma, k = config.learning.rewards, config.learning.gamma, config.learning.dataset.ticks_per_transition
    vines = (1.0, 4.0)
    cross = _straight_line_return(rc, gamma, k, lambda x: 0.3 if vines[0] <= x < vines[1] else 0.5, 14.0, vines, 18.0)
    wait = _straight_line_return(rc, gamma, k, lambda x: 0.0, 14.0, vines, 18.0)
    assert cross > wait + 10.0
    bush = (1.0, 3.0)
    through = _straight_line_return(rc, gamma, k, lambda x: 0.1 if bush[0] <= x < bush[1] else 0.5, 12.0, bush, 30.0)
    around = _straight_line_return(rc, gamma, k, lambda x: 0.5, 15.0, (100.0, 101.0), 0.0)
    assert around > through + 10.0
