"""The scorer interface: how the planner's velocity candidates are judged, and how an end-to-end policy plugs in.

Scorer (VAPOR's critic, DWA, the goal-only smoke-test scorer)::

    name: str
    score(obs: Observation, candidates: np.ndarray) -> np.ndarray

- ``obs`` is perception's Observation (spot_vapor.perception): ``maps`` (3, n, n) float32 [intensity, height, goal]
  in [0, 100], ``mean_intensity`` (n, n) 0..255 or NaN, ``stability`` (2,) = S_p, ``goal_body`` (2,) goal in the
  body frame (m, x forward, y left), ``velocity`` (3,) measured vx, vy, wz, ``time_s``, ``intensity_valid``.
- ``candidates`` is (K, 3) float32: vx, vy, wz in physical units (m/s, m/s, rad/s), body frame, from
  ``Planner.plan`` (always K >= 1, zero velocity included). ALL candidates arrive in one batch: a learned scorer
  encodes the state once and broadcasts it over the K actions.
- Returns (K,) float (any float dtype), HIGHER IS BETTER. The planner sends the ARGMAX (paper eq. 12; the official
  code's argmin of Q was a bug). Non-finite scores are treated as -inf; if every score is non-finite the loop
  sends zero velocity.

Policy (the end-to-end baselines CQL-SAC, IQL, BC): a scorer that ALSO has ``act(obs) -> np.ndarray (3,)``
(vx, vy, wz, physical units; the policy's mean/deterministic action). The loop then drives that action directly,
clipped to the velocity limits V_s only — not to the reachable window V_r nor to the context switch's space —
because the paper compares the critic-over-planner against the raw end-to-end policies. ``score`` must still work
on a Policy (e.g. its critic or -distance to its action) so that tools may compare scorers uniformly.

Optional hooks, called by ``run_trial`` when present:
- ``reset()`` at the start of every trial (clear recurrent state, caches).
- ``info() -> dict`` JSON-safe description (checkpoint path, algorithm) written into the telemetry header.

Optional attribute ``planning_mode``: "context" (default when absent: the eq. 11 switch picks the plane),
"nonholonomic" or "holonomic" (always plan in that plane; the classical DWA baseline uses "nonholonomic").

Every scorer and Policy gets the same goal: the route planner's sub-goal in the ``system`` setting, the goal itself
in the ``local`` one (control/loop.py).

Construct scorers through ``spot_vapor.control.scorers.make_scorer(name, config, model_path)``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Scorer(Protocol):
    name: str

    def score(self, obs: Any, candidates: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class Policy(Scorer, Protocol):
    def act(self, obs: Any) -> np.ndarray: ...


def is_policy(scorer: Any) -> bool:
    """True when the loop should drive ``scorer.act(obs)`` instead of scoring planner candidates."""
    return callable(getattr(scorer, "act", None))


def best_index(scores: np.ndarray) -> int | None:
    """Index of the highest finite score (the planner's argmax), or None when no score is finite."""
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    finite = np.isfinite(scores)
    if not finite.any():
        return None
    return int(np.argmax(np.where(finite, scores, -np.inf)))
