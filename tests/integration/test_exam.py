"""The critic's offline exam: situations of each kind, real rollouts of the candidates in forked simulations, and
each scorer's top-1 regret against the best candidate tried."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spot_vapor.config import load_config
from spot_vapor.control.scorers.base import Scorer
from spot_vapor.evaluation import exam
from spot_vapor.sim.world import expand_world


def test_each_kind_of_situation_puts_its_terrain_in_front_of_the_robot():
    rng = np.random.default_rng(3)
    for index, kind in enumerate(exam.KINDS):
        world = exam.situation_world(kind, rng, index)
        plants = expand_world(world)
        ahead = [p for p in plants if 0.0 < p.x < 6.0 and abs(p.y) < 2.5]
        types = {p.type for p in ahead}
        want = {"trunk": "tree", "vines": "vine", "bush": "bush", "grass": "grass", "open": "grass"}[kind]
        assert want in types, kind
        if kind == "grass":
            assert max(p.height for p in ahead) > 0.8, "tall grass"
        if kind == "open":
            assert types == {"grass"} and max(p.height for p in ahead) < 0.5
        assert 8.0 <= math.hypot(world.goal.x, world.goal.y) <= 12.0
    with pytest.raises(ValueError, match="kind"):
        exam.situation_world("swamp", rng, 0)


class StandStill(Scorer):
    """Prefers zero velocity whatever it sees: the freezing the exam must charge for."""

    name = "stand"

    def score(self, obs, candidates):
        return -np.abs(np.asarray(candidates)).sum(axis=1)


def test_rollouts_are_real_and_regret_charges_a_scorer_that_stands_still():
    config = load_config(None)
    world = exam.situation_world("open", np.random.default_rng(0), 0)
    from spot_vapor.control.scorers import make_scorer

    goal = make_scorer("goal", config)
    result = exam.examine_situation(world, "open", {"goal": goal, "stand": StandStill()}, goal, config,
                                    warmup_s=1.0, continuation_s=1.0, max_candidates=3, workers=2, seed=1)
    values = {r["index"]: r["value_m"] for r in result["rollouts"]}
    assert result["tried"] == len(values) >= 4 and result["best_value_m"] == max(values.values())
    stand, best = result["top1"]["stand"], result["top1"]["goal"]
    assert stand["command"] == [0.0, 0.0, 0.0]
    # Standing for the decision, then 1 s of goal-driving, makes less progress than the goal scorer's choice.
    assert stand["regret_m"] > 0.1 and stand["regret_m"] == pytest.approx(result["best_value_m"] - stand["value_m"])
    assert best["regret_m"] < stand["regret_m"]
    assert len({round(v, 3) for v in values.values()}) > 1, "different candidates, different outcomes"
    again = exam.examine_situation(world, "open", {"goal": goal}, goal, config, warmup_s=1.0, continuation_s=1.0,
                                   max_candidates=3, workers=1, seed=1)
    repeated = {r["index"]: r["value_m"] for r in again["rollouts"]}
    assert len(repeated) >= 3 and all(repeated[k] == pytest.approx(values[k], abs=1e-9) for k in repeated), \
        "a forked rollout is deterministic"


def test_a_failed_rollout_costs_the_penalty_and_the_summary_averages_by_kind():
    assert exam.rollout_value(10.0, {"outcome": "timeout", "final_goal_distance_m": 8.0}) == pytest.approx(2.0)
    assert exam.rollout_value(10.0, {"outcome": "collision", "final_goal_distance_m": 8.0}) == pytest.approx(-3.0)
    assert exam.rollout_value(10.0, {"outcome": "error"}) == -exam.FAILURE_PENALTY_M
    results = [{"kind": k, "top1": {"a": {"regret_m": r, "failed": f}}}
               for k, r, f in (("trunk", 1.0, True), ("trunk", 0.0, False), ("open", 0.5, False))]
    summary = exam.summarize_exam(results, ["a"])["a"]
    assert summary["overall"]["mean_regret_m"] == pytest.approx(0.5) and summary["trunk"]["top1_failure_rate"] == 0.5
    assert summary["open"]["n"] == 1 and "vines" not in summary
    text = exam.exam_markdown({"summary": {"a": summary}, "situations": 3, "seed": 0, "continuation": "goal",
                               "failure_penalty_m": 5.0})
    assert "| a | 0.50 (n=3) | 0.50 (n=2) | 0.50 (n=1) | 33 % |" in text
