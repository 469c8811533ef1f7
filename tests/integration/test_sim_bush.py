"""Bushes: a straight push is slow but gets through; turning inside a bush winds its branches round the legs and
entraps; the entanglement shows in the proprioceptive stability S_p (shipped PCA) more than bare ground does."""

import numpy as np

from spot_vapor.commands.drive import drive
from spot_vapor.driver.sim_backend import SimBackend
from spot_vapor.sim.world import load_world

from support.sim import fast_config

WALK_IN = ((1.0, 0.0, 0.0), 1.8)     # from the start (bare) into the bush field of test-bush (bushes from x = 1 m)


def _inside_bushes_then(command, duration_s):
    """Walk into test-bush, then hold ``command``; returns (summary, tethers at the end, start x of the hold)."""
    with SimBackend(load_world("test-bush"), fast_config(), seed=0) as backend:
        drive(backend, *WALK_IN)
        x0 = backend.read_state().x
        summary = drive(backend, command, duration_s)
        return summary, backend.read_state().extras["tethers"], x0


def test_turning_inside_bushes_entraps_while_pushing_straight_gets_on():
    duration = 5.0
    straight, _, x0 = _inside_bushes_then((0.5, 0.0, 0.0), duration)
    turn, snags, _ = _inside_bushes_then((0.0, 0.0, 0.6), duration)
    assert x0 > 1.0                                        # the hold starts among the bushes
    forward_fraction = (straight["final_pose"]["x"] - x0) / (0.5 * duration)
    yaw_fraction = abs(turn["turned_rad"]) / (0.6 * duration)
    assert not straight["entrapped"]
    assert forward_fraction > 0.4, forward_fraction       # slow push-through, not a stall
    assert turn["entrapped"]
    assert yaw_fraction < 0.8 * forward_fraction, (yaw_fraction, forward_fraction)
    assert snags >= 3                                      # held by branches wound round the legs


def test_bush_entanglement_raises_stability_above_bare_ground_with_the_shipped_pca():
    from spot_vapor.config.perception import PerceptionConfig
    from spot_vapor.collection.stability_fit import drive_and_record
    from spot_vapor.perception.stability import load_stability_model, stability_series

    model = load_stability_model()
    window = PerceptionConfig().stability_window
    walk_then_turn = ((0.4, 0.0, 0.0, 1.5), (0.3, 0.0, 0.6, 3.0))   # the calibration pattern (docs/control.md)
    norms = {}
    for world in ("test-bare", "test-bush-inside"):     # test-bush-inside: the robot starts among bushes
        rows = drive_and_record(world, walk_then_turn, seed=0, sim_config=fast_config())
        sp = stability_series(model, rows, window=window)
        norms[world] = np.sqrt((sp[window:] ** 2).sum(axis=1))
    bush, bare = norms["test-bush-inside"], norms["test-bare"]
    assert np.median(bush) > 3.0 * np.median(bare), norms
    assert np.percentile(bush, 95) > 3.0 * np.percentile(bare, 95), norms


def test_a_single_bush_is_pushed_through_slowly_and_a_stiffer_one_slows_more():
    from spot_vapor.sim.world import parse_world

    world = parse_world({
        "format": "spot-vapor-world/1", "name": "one-bush", "bounds": {"xmin": -3, "ymin": -4, "xmax": 9, "ymax": 4},
        "start": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": {"x": 6.0, "y": 0.0},
        "objects": [{"type": "bush", "x": 2.0, "y": 0.0, "radius": 0.8, "height": 1.0}]})
    reached = {}
    for torque in (20.0, 25.0):
        config = fast_config()
        config.vegetation.bush_torque_nm = torque
        with SimBackend(world, config, seed=0) as backend:
            summary = drive(backend, (1.0, 0.0, 0.0), 6.0)
        # The stiffer bush holds the body to ~0.1 m in its last 2 s (under 10 % of the commanded 2 m): entrapped.
        assert summary["entrapped"] == (torque == 25.0), torque
        reached[torque] = summary["final_pose"]["x"]
    assert 2.8 < reached[20.0] < 5.5          # through the bush (it ends at x = 2.8 m), but slower than 1 m/s
    assert 1.5 < reached[25.0] < reached[20.0] - 0.5   # graded: stiffer branches slow it more, no dead stop
