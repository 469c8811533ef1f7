"""The paper's reward (section III.D, eqs. 7-10), vectorised over transitions.

    r_tot    = beta1 r_goal + beta2 r_veg + beta3 r_energy                                 (eq. 7)
    r_goal   = lambda1 d_tot / d_g   if d_g > d_th,   lambda2 otherwise                    (eq. 8)
    r_veg    = -sum_k eta_k / |A_k| sum_{(l,m) in A_k} C_i(l, m),  k = 1, 2, 3             (eq. 9)
    r_energy = -epsilon I_b                                                                (eq. 10)
    r_prog   = kappa (d_g(t) - d_g(t+1))                   (not in the paper, kappa = 0 removes it)

r_prog is potential-based shaping (Ng et al. 1999, with Phi = -kappa d_g), so it leaves the optimal policy unchanged
while giving each decision an immediate, action-dependent goal signal: eq. 8's r_goal changes by only
lambda1 d_tot / d_g^2 per metre, far below the noise of a fitted Q at the action-gap scale the planner must resolve.

A_k are the intensity-map cells whose centres lie within radius r_k (0.5, 1.5, 2.5 m) of the robot. The robot sits at
the map centre (n/2, n/2): cell (l, m) covers body x in [(l - n/2) beta, (l - n/2 + 1) beta) and likewise y, so its
centre is at ((l - n/2 + 0.5) beta, (m - n/2 + 0.5) beta). The masks are symmetric, so the axis order does not matter.

Every quantity is evaluated at the state the action led to (the transition's next tick): the reward scores where an
action took the robot. Weights live in RewardConfig (config/learning.py).
"""

from __future__ import annotations

import numpy as np

from spot_vapor.config.learning import RewardConfig


def neighbourhood_masks(map_size: int, cell_size_m: float, radii_m) -> np.ndarray:
    """(K, n, n) bool: mask k holds the cells whose centres are within radii_m[k] of the robot (eq. 9's A_k)."""
    centres = (np.arange(map_size) - map_size / 2 + 0.5) * cell_size_m
    dist = np.hypot(centres[:, None], centres[None, :])
    masks = np.stack([dist <= r for r in radii_m])
    if not masks.reshape(len(radii_m), -1).any(axis=1).all():
        raise ValueError(f"a vegetation radius in {list(radii_m)} m covers no cell of {cell_size_m} m")
    return masks


def r_goal(d_g: np.ndarray, d_tot: np.ndarray, cfg: RewardConfig) -> np.ndarray:
    """Eq. 8. d_g: distance (m) from the robot to the goal; d_tot: start-to-goal distance (m). Shapes (B,)."""
    d_g = np.asarray(d_g, dtype=np.float64)
    d_tot = np.asarray(d_tot, dtype=np.float64)
    far = d_g > cfg.d_th_m
    # d_g > d_th > 0 where the first branch applies, so the division is safe.
    return np.where(far, cfg.lambda1 * d_tot / np.where(far, d_g, 1.0), cfg.lambda2)


def r_veg(intensity_maps: np.ndarray, masks: np.ndarray, cfg: RewardConfig) -> np.ndarray:
    """Eq. 9. intensity_maps: (B, n, n) C_i in [0, 100]; masks: (3, n, n) from neighbourhood_masks. Returns (B,)."""
    maps = np.asarray(intensity_maps, dtype=np.float64).reshape(len(intensity_maps), -1)
    flat = masks.reshape(len(masks), -1).astype(np.float64)
    means = maps @ (flat / flat.sum(axis=1, keepdims=True)).T        # (B, K): mean C_i over each A_k
    return -(means @ np.asarray(cfg.eta, dtype=np.float64))


def r_energy(battery_current_a: np.ndarray, cfg: RewardConfig) -> np.ndarray:
    """Eq. 10. battery_current_a: (B,) in A, positive when discharging."""
    return -cfg.epsilon * np.asarray(battery_current_a, dtype=np.float64)


def r_progress(d_prev: np.ndarray, d_g: np.ndarray, cfg: RewardConfig) -> np.ndarray:
    """Goal progress shaping: kappa (d_prev - d_g), metres gained towards the goal over the step. Shapes (B,)."""
    return cfg.progress_weight * (np.asarray(d_prev, dtype=np.float64) - np.asarray(d_g, dtype=np.float64))


TERM_NAMES = ("r_goal", "r_veg", "r_energy", "r_progress")


def total_reward(d_g, d_tot, intensity_maps, battery_current_a, collided, masks, cfg: RewardConfig, d_prev=None):
    """Eq. 7 plus progress shaping and the collision penalty, for one tick each. Returns (r_tot (B,) float32,
    terms (B, 4) float32: r_goal, r_veg, r_energy, r_progress unweighted). ``collided``: (B,) bool, the step ended in
    contact with a solid object; ``d_prev``: (B,) distance to the goal before the step (None: no progress term)."""
    d_g = np.asarray(d_g, dtype=np.float64)
    progress = np.zeros_like(d_g) if d_prev is None else r_progress(d_prev, d_g, cfg)
    terms = np.stack([r_goal(d_g, d_tot, cfg), r_veg(intensity_maps, masks, cfg),
                      r_energy(battery_current_a, cfg), progress], axis=1)
    total = terms @ np.array([cfg.beta1, cfg.beta2, cfg.beta3, 1.0])
    total = total - cfg.collision_penalty * np.asarray(collided, dtype=np.float64)
    return total.astype(np.float32), terms.astype(np.float32)
