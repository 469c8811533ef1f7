"""What the critic sees where it freezes: one eval trial (vapor, local setting, seed 0) rerun with the scorer
wrapped, recording every decision's candidates and Q. For the decisions whose best candidate is under 0.05 in every
axis (standing still), it prints how many candidates the window offered, how many move forward, Q(0) against the
best moving candidate, and the distance the maps put to the nearest solid ahead.

    python docs/results/vapor-standing/frozen_states.py [WORLD] [TRIAL] [MODEL]     # default scenario1 0 shipped
"""
import sys

import numpy as np

from spot_vapor.config import load_config
from spot_vapor.control.loop import run_trial
from spot_vapor.control.scorers import make_scorer
from spot_vapor.control.scorers.base import Scorer
from spot_vapor.driver.sim_backend import SimBackend
from spot_vapor.evaluation.trials import variation_seed, vary_world
from spot_vapor.sim.world import load_world, resolve_world

world_name = sys.argv[1] if len(sys.argv) > 1 else "scenario1"
trial = int(sys.argv[2]) if len(sys.argv) > 2 else 0
model = sys.argv[3] if len(sys.argv) > 3 else None
config = load_config()


class Recording(Scorer):
    def __init__(self, inner):
        self.inner, self.name, self.decisions = inner, inner.name, []

    def score(self, obs, candidates):
        q = np.asarray(self.inner.score(obs, candidates), dtype=np.float64)
        self.decisions.append((obs.time_s, np.asarray(candidates, dtype=np.float64), q))
        return q


scorer = Recording(make_scorer("vapor", config, model))
world = vary_world(load_world(resolve_world(world_name)), 0, trial)
with SimBackend(world, config.sim, seed=world.seed) as backend:
    result = run_trial(backend, None, scorer, config, world=world, handle_signals=False, plot=False,
                       seed=world.seed, setting="local")
frozen = []
for t, c, q in scorer.decisions:
    best = int(np.argmax(q))
    if np.all(np.abs(c[best]) < 0.05):
        moving = np.linalg.norm(c[:, :2], axis=1) > 0.1
        forward = c[:, 0] > 0.1
        frozen.append((t, len(c), int(moving.sum()), int(forward.sum()), q[best],
                       q[moving].max() if moving.any() else np.nan, c[moving][np.argmax(q[moving])] if moving.any()
                       else None))
print(f"{world_name} #{trial}: {result.outcome} in {result.time_s:.1f} s, {len(scorer.decisions)} decisions, "
      f"{len(frozen)} with standing still best")
if frozen:
    f = np.array([row[:6] for row in frozen], dtype=float)
    print(f"  candidates per frozen decision: median {np.median(f[:, 1]):.0f} (moving {np.median(f[:, 2]):.0f}, "
          f"forward {np.median(f[:, 3]):.0f}); Q(0) - best moving Q: median {np.nanmedian(f[:, 4] - f[:, 5]):+.2f}, "
          f"min {np.nanmin(f[:, 4] - f[:, 5]):+.2f}, max {np.nanmax(f[:, 4] - f[:, 5]):+.2f}")
    for row in frozen[:: max(1, len(frozen) // 6)]:
        print(f"  t={row[0]:5.1f} s: {row[1]} candidates ({row[2]} moving, {row[3]} forward), Q(0) {row[4]:.2f}, best "
              f"moving {row[5]:.2f} at {np.round(row[6], 2) if row[6] is not None else '-'}")
