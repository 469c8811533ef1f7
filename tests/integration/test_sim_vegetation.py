"""How the simulated Spot meets the world: solids stop it, grass barely slows it, bushes slow it, vines trap turns."""

import math

import numpy as np

from spot_vapor.commands.drive import drive
from spot_vapor.driver.sim_backend import SimBackend
from spot_vapor.sim.world import load_world

from support.sim import fast_config, hold, mean_current, smoothed_leg_load_std, speed_between

FORWARD = (1.0, 0.0, 0.0)


def test_a_tree_ahead_blocks_the_robot_and_is_a_collision():
    run = hold("test-tree-ahead", FORWARD, 4.0)
    # Tree at x = 2 m, radius 0.25 m: the body front (0.425 m ahead of the centre) stops at the bark.
    assert run["xy"][-1, 0] < 2.0 - 0.25 - 0.3
    assert run["collisions"].get("tree", 0) >= 1
    assert run["solid_contact"][-1] == "tree"
    assert speed_between(run, 3.0, 4.0) < 0.1


def test_bare_ground_has_no_collisions():
    run = hold("test-bare", FORWARD, 3.0)
    assert run["collisions"] == {}
    assert all(s is None for s in run["solid_contact"])


def test_grass_field_is_crossed_at_seventy_percent_of_the_commanded_speed():
    run = hold("test-grass", FORWARD, 5.0)
    assert speed_between(run, 1.0, 5.0) >= 0.7 * FORWARD[0]
    assert run["xy"][-1, 0] > 4.0


def test_bushes_slow_the_robot_clearly_more_than_grass():
    grass = speed_between(hold("test-grass", FORWARD, 5.0), 1.0, 5.0)
    bush = speed_between(hold("test-bush", FORWARD, 5.0), 1.0, 5.0)
    assert bush < 0.6 * grass


def _drive(world_name, command, duration_s):
    with SimBackend(load_world(world_name), fast_config(), seed=0) as backend:
        return drive(backend, command, duration_s)


def test_turning_in_place_in_a_vine_patch_entraps_the_robot():
    summary = _drive("test-vine", (0.0, 0.0, 1.0), 7.0)
    assert summary["entrapped"]
    assert abs(summary["turned_rad"]) < 0.5 * 7.0   # half of what was asked, at most


def test_the_same_vine_patch_crossed_straight_or_sideways_is_passed():
    straight = _drive("test-vine", (1.0, 0.0, 0.0), 4.0)
    assert not straight["entrapped"]
    assert straight["final_pose"]["x"] > 2.5          # out of the 2 m-radius patch
    sideways = _drive("test-vine", (0.0, 0.5, 0.0), 6.0)
    assert not sideways["entrapped"]
    assert sideways["final_pose"]["y"] > 2.0


def test_turning_on_bare_ground_is_not_entrapment():
    summary = _drive("test-bare", (0.0, 0.0, 1.0), 4.0)
    assert not summary["entrapped"]
    assert summary["turned_rad"] > 3.0


def test_vegetation_raises_joint_load_variability_and_battery_current():
    bare = hold("test-bare", FORWARD, 5.0)
    for name in ("test-grass", "test-bush"):
        veg = hold(name, FORWARD, 5.0)
        assert smoothed_leg_load_std(veg) > smoothed_leg_load_std(bare), name
        assert mean_current(veg) > mean_current(bare), name
    bush = hold("test-bush", FORWARD, 5.0)
    assert mean_current(bush) > mean_current(bare) + 0.5


def test_a_robot_trapped_by_turning_in_vines_walks_out_straight():
    with SimBackend(load_world("test-vine"), fast_config(), seed=0) as backend:
        trapped = drive(backend, (0.0, 0.0, 1.0), 7.0)
        assert trapped["entrapped"]
        start = backend.read_state()
        # The stems wound round the legs hold the body for its first ~2 s (under 10 % of the commanded 2 m: that
        # much is entrapment by the outcome's rule), then it breaks free and walks out.
        drive(backend, (1.0, 0.0, 0.0), 5.0)
        end = backend.read_state()
        assert math.hypot(end.x - start.x, end.y - start.y) > 1.0
