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

Every scorer derives from ``Scorer`` (a Policy from ``Policy``), whose lifecycle ``run_trial`` calls in this order
(after Nav2 DWB's critics):
- ``reset()`` at the start of every trial (clear recurrent state, caches); the default does nothing.
- ``info() -> dict`` JSON-safe description (checkpoint path, algorithm), written into the telemetry header; default
  empty.
- ``score(obs, candidates)`` (a Policy: ``act(obs)``) at every decision.

Attribute ``planning_mode``: "context" (the default: the eq. 11 switch picks the plane), "nonholonomic" or
"holonomic" (always plan in that plane; the classical DWA baseline uses "nonholonomic").

Every scorer and Policy gets the same goal: the route planner's sub-goal in the ``system`` setting, the goal itself
in the ``local`` one (control/loop.py).

Construct scorers through ``spot_vapor.control.scorers.make_scorer(name, config, model_path)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

PLANNING_MODES = ("context", "nonholonomic", "holonomic")


class Scorer:
    """Judges the planner's candidates: (K,) scores, higher is better (see the module docstring)."""

    name: str = "scorer"
    planning_mode: str = "context"

    def reset(self) -> None:
        """Called at the start of every trial."""

    def info(self) -> dict:
        """JSON-safe description for the telemetry header."""
        return {}

    def score(self, obs: Any, candidates: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class Policy(Scorer):
    """An end-to-end policy: the loop drives ``act(obs)`` (3,) vx, vy, wz instead of scoring candidates."""

    def act(self, obs: Any) -> np.ndarray:
        raise NotImplementedError


def is_policy(scorer: Scorer) -> bool:
    """True when the loop should drive ``scorer.act(obs)`` instead of scoring planner candidates."""
    return isinstance(scorer, Policy)


def check_scorer(scorer: Any) -> Scorer:
    """``scorer`` itself, or a TypeError naming what it is instead of a Scorer."""
    if not isinstance(scorer, Scorer):
        raise TypeError(f"expected a Scorer (spot_vapor.control.scorers.base), got {type(scorer).__name__}")
    if scorer.planning_mode not in PLANNING_MODES:
        raise ValueError(f"{scorer.name}: planning_mode must be one of {', '.join(PLANNING_MODES)}, got "
                         f"{scorer.planning_mode!r}")
    return scorer


def best_index(scores: np.ndarray) -> int | None:
    """Index of the highest finite score (the planner's argmax), or None when no score is finite."""
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    finite = np.isfinite(scores)
    if not finite.any():
        return None
    return int(np.argmax(np.where(finite, scores, -np.inf)))
