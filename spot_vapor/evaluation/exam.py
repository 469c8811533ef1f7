"""The critic's offline exam: how well does each scorer pick among the planner's candidates, against an oracle that
tries them?

A situation is a small world made for the exam (never one the training data saw): Spot stands at the origin facing
+x, the goal 8-12 m away, and in front of it one of the kinds of terrain the critic must judge:

    trunk   a tree 1.2-2.5 m ahead, near the straight line
    vines   a vine patch the robot stands at the edge of or inside
    bush    a bush 1.4-2.5 m ahead, the goal beyond it
    grass   a band of tall grass (0.8-1.3 m) across the way
    open    sparse short grass, the goal at any bearing in front

Each situation runs the real control loop (control/loop.py, local setting: the goal itself) in the simulator: Spot
stands for ``warmup_s`` while perception fills its stability window and terrain memory, then comes one decision
over the planner's window (V_s ∩ V_r ∩ V_a, the eq. 11 plane). Every scorer ranks those same candidates. The
oracle then tries candidates for real: the simulation is forked (os.fork copies the whole in-process PyBullet
world, vegetation and controller state), and each copy holds one candidate for the 0.5 s decision, then drives on
with the ``continuation`` scorer for ``continuation_s``. A candidate's value is the progress it made towards the
goal (m), less ``FAILURE_PENALTY_M`` when it ended in a collision, an entrapment or out of bounds. Tried are each
scorer's top-1 and up to ``candidates`` others spread over the window; a scorer's regret in a situation is the
best value tried minus the value of its top-1 (>= 0; 0 = it picked the best).
"""

from __future__ import annotations

import math
import multiprocessing as mp
import multiprocessing.connection as mpc
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from spot_vapor.control.scorers.base import Scorer

KINDS = ("trunk", "vines", "bush", "grass", "open")
FAILURE_PENALTY_M = 5.0      # a collision, entrapment or leaving the site costs this much progress
EXAM_FORMAT = "spot-vapor-exam/1"


def situation_world(kind: str, rng: np.random.Generator, index: int):
    """The World of one exam situation of ``kind``, its layout drawn from ``rng`` (module docstring)."""
    from spot_vapor.sim.world import parse_world

    if kind not in KINDS:
        raise ValueError(f"unknown situation kind {kind!r}; known: {', '.join(KINDS)}")
    distance, bearing = rng.uniform(8.0, 12.0), rng.uniform(-0.35, 0.35)
    objects, patches = [], [{"type": "grass", "polygon": [[-5, -7], [15, -7], [15, 7], [-5, 7]], "density": 2,
                             "height": [0.2, 0.45]}]
    if kind == "trunk":
        objects.append({"type": "tree", "x": float(rng.uniform(1.2, 2.5)), "y": float(rng.uniform(-0.4, 0.4)),
                        "radius": float(rng.uniform(0.2, 0.35)), "height": 7.0})
    elif kind == "vines":
        radius = rng.uniform(1.5, 2.5)
        patches.append({"type": "vine", "circle": {"x": float(rng.uniform(0.0, 1.0) + radius * 0.5),
                                                   "y": float(rng.uniform(-0.5, 0.5)), "radius": float(radius)},
                        "density": 7, "height": [0.3, 0.8]})
    elif kind == "bush":
        radius = rng.uniform(0.6, 1.0)
        objects.append({"type": "bush", "x": float(rng.uniform(1.4, 2.5) + radius), "y": float(rng.uniform(-0.5, 0.5)),
                        "radius": float(radius), "height": float(rng.uniform(0.8, 1.2))})
    elif kind == "grass":
        near = rng.uniform(0.8, 2.0)
        patches.append({"type": "grass", "polygon": [[near, -7], [near + rng.uniform(3, 5), -7],
                                                     [near + rng.uniform(3, 5), 7], [near, 7]],
                        "density": 14, "height": [0.8, 1.3]})
    else:
        bearing = rng.uniform(-1.2, 1.2)
    goal = (float(distance * math.cos(bearing)), float(distance * math.sin(bearing)))
    return parse_world({
        "format": "spot-vapor-world/1", "name": f"exam-{kind}-{index}", "bounds":
            {"xmin": -6, "ymin": -13, "xmax": 16, "ymax": 13},
        "start": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": {"x": goal[0], "y": goal[1], "tolerance": 1.0},
        "seed": int(rng.integers(0, 2**31 - 1)), "objects": objects, "patches": patches,
    }, source=f"<exam situation {index}: {kind}>")


@dataclass
class Branching(Scorer):
    """The scorer the exam's loop runs (scorers/base.py): stands still for ``warmup_s``, then at the first decision
    has every examined scorer rank the candidates, forks one copy of the simulation per candidate tried, and ends
    the parent's trial; in a copy it sends that copy's candidate once, then scores with ``continuation``."""

    scorers: dict
    continuation: object
    warmup_s: float
    max_candidates: int
    workers: int
    rng: np.random.Generator
    name: str = "exam"
    stop: object = None
    t0: float | None = None
    decision: dict | None = None
    child_index: int | None = None
    child_conn: object = None
    rollouts: dict = field(default_factory=dict)
    children: list = field(default_factory=list)

    def score(self, obs, candidates):
        candidates = np.asarray(candidates)
        if self.t0 is None:
            self.t0 = obs.time_s
        if self.child_index is not None:                     # a copy, after its one forced decision
            return self.continuation.score(obs, candidates)
        if obs.time_s - self.t0 < self.warmup_s - 1e-6:
            return _one_hot(len(candidates), _zero_index(candidates))
        return self._decide(obs, candidates)

    def _decide(self, obs, candidates):
        top = {}
        for name, scorer in self.scorers.items():
            scores = np.asarray(scorer.score(obs, candidates), dtype=np.float64)
            top[name] = int(np.argmax(np.where(np.isfinite(scores), scores, -np.inf)))
        tried = sorted(set(top.values()) | set(self._spread(len(candidates))))
        self.decision = {"candidates": candidates.astype(float).round(4).tolist(), "top1": top, "tried": tried}
        pending, running = list(tried), {}
        while pending or running:
            while pending and len(running) < self.workers:
                index = pending.pop(0)
                conn = self._fork(index)
                if conn is None:                             # in the copy: drive this candidate
                    return _one_hot(len(candidates), index)
                running[conn] = index
            for conn in mpc.wait(list(running)):
                index = running.pop(conn)
                try:
                    self.rollouts[index] = conn.recv()
                except EOFError:
                    self.rollouts[index] = {"outcome": "error", "message": "the copy died"}
                conn.close()
        self.stop.request("exam decision made")
        return _one_hot(len(candidates), _zero_index(candidates))

    def _spread(self, k: int) -> list[int]:
        """Up to ``max_candidates`` indices spread over the window (all of them when there are that few)."""
        if k <= self.max_candidates:
            return list(range(k))
        return sorted(int(i) for i in self.rng.choice(k, self.max_candidates, replace=False))

    def _fork(self, index: int):
        parent_conn, child_conn = mp.Pipe(duplex=False)
        pid = os.fork()
        if pid == 0:
            parent_conn.close()
            self.child_index, self.child_conn = index, child_conn
            return None
        child_conn.close()
        self.children.append(pid)
        return parent_conn

    def reap(self) -> None:
        for pid in self.children:
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:
                pass


def _one_hot(k: int, index: int) -> np.ndarray:
    scores = np.zeros(k)
    scores[index] = 1.0
    return scores


def _zero_index(candidates: np.ndarray) -> int:
    return int(np.argmin(np.abs(candidates).sum(axis=1)))


def rollout_value(start_distance: float, record: dict) -> float:
    """Progress towards the goal (m), less FAILURE_PENALTY_M for a failed rollout (module docstring)."""
    progress = start_distance - float(record.get("final_goal_distance_m", math.nan))
    if not math.isfinite(progress):
        return -FAILURE_PENALTY_M
    failed = record.get("outcome") in ("collision", "entrapped", "out_of_bounds", "error")
    return progress - (FAILURE_PENALTY_M if failed else 0.0)


def examine_situation(world, kind: str, scorers: dict, continuation, config, *, warmup_s: float,
                      continuation_s: float, max_candidates: int, workers: int, seed: int) -> dict:
    """One situation: the decision, every tried candidate's rollout and value, and each scorer's regret."""
    from spot_vapor.control.loop import run_trial
    from spot_vapor.control.safety import StopSignals
    from spot_vapor.driver.sim_backend import SimBackend

    rng = np.random.default_rng(seed)
    stop = StopSignals(install=False)
    branching = Branching(scorers, continuation, warmup_s, max_candidates, workers, rng, stop=stop)
    with SimBackend(world, config.sim, seed=world.seed) as backend:
        result = run_trial(backend, None, branching, config, world=world, handle_signals=False, plot=False,
                           seed=world.seed, setting="local", stop_request=stop,
                           time_limit_s=warmup_s + config.control.decision_period_s + continuation_s)
        if branching.child_index is not None:                # a copy: report and leave, without cleaning up
            summary = result.summary()
            branching.child_conn.send({k: summary[k] for k in ("outcome", "final_goal_distance_m", "message")})
            branching.child_conn.close()
            os._exit(0)
    branching.reap()
    if branching.decision is None:
        raise RuntimeError(f"{world.name}: the loop ended before the exam's decision ({result.outcome}: "
                           f"{result.message})")
    start_distance = math.hypot(world.goal.x - world.start.x, world.goal.y - world.start.y)
    values = {k: rollout_value(start_distance, r) for k, r in branching.rollouts.items()}
    best = max(values.values())
    return {
        "world": world.name, "kind": kind, "goal": [world.goal.x, world.goal.y],
        "candidates": len(branching.decision["candidates"]), "tried": len(values),
        "best_value_m": best,
        "rollouts": [{"index": k, "command": branching.decision["candidates"][k], "value_m": values[k],
                      **branching.rollouts[k]} for k in sorted(values)],
        "top1": {name: {"index": k, "command": branching.decision["candidates"][k], "value_m": values[k],
                        "regret_m": best - values[k],
                        "failed": branching.rollouts[k].get("outcome") in ("collision", "entrapped",
                                                                            "out_of_bounds", "error")}
                 for name, k in branching.decision["top1"].items()},
    }


def run_exam(scorer_names, config, *, situations: int, seed: int, continuation: str = "goal",
             warmup_s: float = 2.0, continuation_s: float = 3.0, max_candidates: int = 24, workers: int = 2,
             model_paths: dict | None = None, kinds=KINDS, progress=sys.stderr) -> dict:
    """The whole exam: ``situations`` situations, cycling through ``kinds``, all drawn from ``seed``."""
    import torch

    from spot_vapor.control.scorers import make_scorer

    torch.set_num_threads(1)            # one rollout per core, and a fork-safe parent (no thread pool to copy)
    scorers = {name: make_scorer(name, config, (model_paths or {}).get(name)) for name in scorer_names}
    follow = make_scorer(continuation, config, (model_paths or {}).get(continuation))
    rng = np.random.default_rng(seed)
    results, started = [], time.monotonic()
    for index in range(situations):
        kind = kinds[index % len(kinds)]
        world = situation_world(kind, rng, index)
        results.append(examine_situation(world, kind, scorers, follow, config, warmup_s=warmup_s,
                                         continuation_s=continuation_s, max_candidates=max_candidates,
                                         workers=workers, seed=int(rng.integers(0, 2**31 - 1))))
        print(f"[{index + 1}/{situations} situations, {time.monotonic() - started:.0f} s] {world.name}: "
              + ", ".join(f"{n} {r['regret_m']:.2f}" for n, r in results[-1]["top1"].items()),
              file=progress, flush=True)
    return {"format": EXAM_FORMAT, "seed": seed, "situations": situations, "continuation": continuation,
            "warmup_s": warmup_s, "continuation_s": continuation_s, "max_candidates": max_candidates,
            "failure_penalty_m": FAILURE_PENALTY_M, "scorers": list(scorer_names),
            "summary": summarize_exam(results, scorer_names), "results": results}


def summarize_exam(results: list[dict], scorer_names) -> dict:
    """{scorer: {kind or "overall": {mean_regret_m, top1_failure_rate, n}}}."""
    out = {}
    for name in scorer_names:
        out[name] = {}
        for kind in ("overall",) + tuple(k for k in KINDS if any(r["kind"] == k for r in results)):
            rs = [r for r in results if kind == "overall" or r["kind"] == kind]
            regrets = [r["top1"][name]["regret_m"] for r in rs]
            out[name][kind] = {"mean_regret_m": float(np.mean(regrets)) if regrets else math.nan,
                               "top1_failure_rate": float(np.mean([r["top1"][name]["failed"] for r in rs]))
                               if rs else math.nan, "n": len(rs)}
    return out


def exam_markdown(exam: dict) -> str:
    summary = exam["summary"]
    columns = [c for c in ("overall",) + KINDS if c in next(iter(summary.values()))]
    lines = [f"Mean top-1 regret (m of progress; a failed rollout costs {exam['failure_penalty_m']:g} m), "
             f"{exam['situations']} situations, seed {exam['seed']}, continuation `{exam['continuation']}`:\n",
             "| scorer | " + " | ".join(columns) + " | top-1 failures |", "| --- |" + " --- |" * (len(columns) + 1)]
    for name, per_kind in summary.items():
        cells = [f"{per_kind[c]['mean_regret_m']:.2f} (n={per_kind[c]['n']})" for c in columns]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {100 * per_kind['overall']['top1_failure_rate']:.0f} % |")
    return "\n".join(lines) + "\n"
