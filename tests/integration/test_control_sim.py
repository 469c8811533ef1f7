"""The dwa scorer drives the simulated Spot (real SimBackend, no doubles) to the goal of the bundled open and
few-trees worlds."""

import pytest

from spot_vapor.config import load_config
from spot_vapor.control.loop import run_trial
from spot_vapor.control.scorers import make_scorer
from spot_vapor.driver.sim_backend import SimBackend
from spot_vapor.sim.world import load_world


@pytest.mark.parametrize("world_name", ["open", "few-trees"])
def test_dwa_reaches_the_goal_in_simulation(world_name, tmp_path):
    config = load_config()
    world = load_world(world_name)
    with SimBackend(world, config.sim, seed=0) as backend:
        result = run_trial(backend, None, make_scorer("dwa", config), config, world=world, log_dir=tmp_path, seed=0)
    assert result.outcome == "reached", result.message
    assert result.final_goal_distance_m <= world.goal.tolerance
    assert result.time_s < world.time_limit_s
    # a path, not a teleport: at least the straight line minus the tolerance, and no wild detour
    straight = world.start_goal_distance
    assert straight - world.goal.tolerance - 0.1 <= result.path_length_m <= 1.5 * straight
    assert result.mean_current_a > 0
    assert result.plot_path is not None and result.log_path is not None


def test_context_switch_calibration_vines_trigger_bare_ground_and_grass_do_not():
    from spot_vapor.control.calibration import PATTERNS, condition_rate, measure_context

    config = load_config()
    gamma = config.control.context.gamma
    rates = {w: condition_rate(measure_context(w, config, 0, PATTERNS["walk-then-turn"]), gamma)
             for w in ("test-bare", "test-grass", "test-vine")}
    assert rates["test-bare"] == 0.0 and rates["test-grass"] == 0.0, rates
    assert rates["test-vine"] >= 0.5, rates


def test_same_seed_gives_the_same_trial():
    config = load_config()
    world = load_world("open")
    runs = []
    for _ in range(2):
        with SimBackend(world, config.sim, seed=7) as backend:
            runs.append(run_trial(backend, (3.0, 0.0), make_scorer("dwa", config), config, world=world,
                                  handle_signals=False))
    assert runs[0].outcome == runs[1].outcome == "reached"
    assert runs[0].trajectory.tolist() == runs[1].trajectory.tolist()
    assert runs[0].time_s == runs[1].time_s


def test_admissible_velocities_stop_a_goal_greedy_scorer_short_of_a_tree_and_the_route_leads_round_it():
    """The `goal` scorer ignores obstacles: on the tree-ahead world it drives into the trunk unless the planner's
    admissibility cut (by LiDAR intensity) removes the candidates that cannot stop in time, or the route planner's
    sub-goal leads it round the trunk it has seen."""
    from spot_vapor.config import Config, from_dict

    world = load_world("test-tree-ahead")
    outcomes = {}
    for admissible, route in ((False, False), (True, False), (False, True)):
        config = from_dict(Config, {"control": {"admissible": {"enabled": admissible}, "route": {"enabled": route}}})
        with SimBackend(world, config.sim, seed=0) as backend:
            result = run_trial(backend, None, make_scorer("goal", config), config, world=world,
                               handle_signals=False, plot=False, time_limit_s=6.0)
        outcomes[admissible, route] = result
    assert outcomes[False, False].outcome == "collision", outcomes[False, False].message
    for kind in ((True, False), (False, True)):
        assert outcomes[kind].outcome != "collision", (kind, outcomes[kind].message)
        # it did drive on toward the goal (cut or led round at the trunk, not stopped at the start)
        assert outcomes[kind].trajectory[-1][0] >= 1.0, kind
