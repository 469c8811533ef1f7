"""Tree margins (Q into tree - best Q past it; positive fails) at trunk 2.0/1.5 m with the test's candidates, at
0.8 m with candidates that do not touch it within 1 s ((0.3, +-0.5, 0)); the bare control. Usage: MODEL CONFIG [--full]
(--full: also Q of 14 candidates on each observation, the rows of docs/results/vapor-t10)"""
import sys, math, dataclasses, numpy as np
from spot_vapor.config import load_config
from spot_vapor.control.scorers import make_scorer
from spot_vapor.driver.sim_backend import SimBackend
from spot_vapor.perception.observation import Perception
from spot_vapor.sim.world import load_world
model, cfgpath, full = sys.argv[1], sys.argv[2], "--full" in sys.argv[3:]
config = load_config(cfgpath)
INTO = np.array([[0.6, 0.0, 0.0]], np.float32)
PAST = np.array([[0.6, 0.0, 0.6], [0.6, 0.0, -0.6], [0.5, 0.4, 0.0], [0.5, -0.4, 0.0]], np.float32)
CLOSE_PAST = np.array([[0.3, 0.5, 0.0], [0.3, -0.5, 0.0]], np.float32)
STAND = np.zeros((1, 3), np.float32)
def observe(world, d=None):
    w = load_world(world)
    if d is not None: w = dataclasses.replace(w, start=dataclasses.replace(w.start, x=2.0 - d))
    p = Perception(config.perception)
    with SimBackend(w, config.sim, seed=0) as b:
        b.stand(); b.sleep(1.0); s = b.read_state()
        p.reset((s.x + 6 * math.cos(s.yaw), s.y + 6 * math.sin(s.yaw)), (s.x, s.y))
        return p.observe(s, b.read_scan())
scorer = make_scorer("vapor", config, model)
out = []
for d in (2.0, 1.5):
    q = scorer.score(observe("test-tree-ahead", d), np.concatenate([INTO, PAST]))
    out.append(f"{q[0] - q[1:].max():+.2f}")
q = scorer.score(observe("test-tree-ahead", 0.8), np.concatenate([INTO, CLOSE_PAST, STAND]))
out.append(f"{q[0] - q[1:3].max():+.2f} (stand {q[0] - q[3]:+.2f})")
qb = scorer.score(observe("test-bare"), np.concatenate([INTO, PAST, STAND]))
print("tree margins 2.0 / 1.5 / 0.8 m:", " / ".join(out), "| bare control:", "pass" if qb[0] == qb.max() else "FAIL", np.round(qb, 2))
if full:
    ALL = np.array([[0.6, 0, 0], [0.3, 0, 0], [0.6, 0, 0.6], [0.6, 0, -0.6], [0.5, 0.4, 0], [0.5, -0.4, 0], [0.3, 0.5, 0],
                    [0.3, -0.5, 0], [0, 0.5, 0], [0, -0.5, 0], [-0.3, 0, 0], [0, 0, 0.7], [0, 0, -0.7], [0, 0, 0]], np.float32)
    print("candidates (vx, vy, wz):", ALL.tolist())
    for name, obs in (("trunk 2.0 m", observe("test-tree-ahead", 2.0)), ("trunk 1.5 m", observe("test-tree-ahead", 1.5)),
                      ("trunk 0.8 m", observe("test-tree-ahead", 0.8)), ("bare", observe("test-bare"))):
        print(f"{name}:", np.round(scorer.score(obs, ALL), 1).tolist())
