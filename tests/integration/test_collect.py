"""`spot-vapor collect` on the real simulator (a few sim seconds), resume, determinism; the wanderer's behaviour."""

import math

import numpy as np
import pytest

from spot_vapor.config import load_config
from spot_vapor.config.control import VelocityLimits
from spot_vapor.core.types import RobotState
from spot_vapor.collection.collect import collect, run_path
from spot_vapor.config.learning import WanderConfig
from spot_vapor.datasets.rawlog import is_complete, read_rawlog
from spot_vapor.collection.wander import Wanderer

MINUTES = 0.05   # 3 s of sim time, 30 ticks


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    out = tmp_path_factory.mktemp("collect")
    summaries = collect(out, 1, MINUTES, 7, load_config(), progress=None)
    return out, summaries


def test_collect_writes_a_complete_self_describing_log(collected):
    out, summaries = collected
    path = run_path(out, 0)
    assert summaries[0].path == str(path) and not summaries[0].skipped and summaries[0].ticks == 30
    log = read_rawlog(path)
    assert log.complete and len(log) == 30
    h = log.header
    assert h["source"] == "sim" and h["world"] and h["info"]["world_seed"] == 7000
    assert h["solid_contact_reported"] and h["map"]["map_size"] == load_config().perception.map_size
    t = log.ticks
    np.testing.assert_allclose(np.diff(t["time_s"]), 0.1, atol=1e-6)          # 10 Hz
    assert np.all(np.isfinite(t["cmd"])) and np.all(np.isfinite(t["vel"]))
    lim = load_config().control.limits
    assert t["cmd"][:, 0].min() >= lim.vx_min - 1e-6 and t["cmd"][:, 0].max() <= lim.vx_max + 1e-6
    assert np.isfinite(t["scan_time_s"][-1]) and t["intensity_map"].max() <= 100
    assert t["battery_current_a"].min() > 0


def test_rerun_skips_complete_runs_and_redoes_incomplete_ones_identically(collected, tmp_path):
    out, _ = collected
    path = run_path(out, 0)
    before = path.stat().st_mtime_ns
    again = collect(out, 1, MINUTES, 7, load_config(), progress=None)
    assert again[0].skipped and path.stat().st_mtime_ns == before

    # A killed run: the log loses its tail and footer; the next collect redoes it, deterministically.
    reference = read_rawlog(path).ticks
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert not is_complete(path)
    redone = collect(out, 1, MINUTES, 7, load_config(), progress=None)
    assert not redone[0].skipped and is_complete(path)
    np.testing.assert_array_equal(read_rawlog(path).ticks, reference)


# --- the wanderer, on a kinematic robot (it only needs states; no simulator) -------------------------------------

def _drive(wanderer, seconds, stuck_box=None, dt=0.1):
    x = y = yaw = 0.0
    vx = vy = wz = 0.0
    cmds, poses, modes = [], [], []
    for i in range(int(seconds / dt)):
        state = RobotState(time_s=i * dt, x=x, y=y, yaw=yaw, vx=vx, vy=vy, wz=wz, joint_position=np.zeros(12),
                           joint_velocity=np.zeros(12), joint_load=np.zeros(12), foot_contact=np.ones(4, bool),
                           battery_current_a=5.0, battery_voltage_v=58.0)
        c = wanderer.command(state)
        cmds.append(c)
        modes.append(wanderer.mode)
        vx, vy, wz = c
        if stuck_box is not None and stuck_box(x, y) and vx > 0:   # a "bush" that holds forward motion
            vx = vy = wz = 0.0
        x += (vx * math.cos(yaw) - vy * math.sin(yaw)) * dt
        y += (vx * math.sin(yaw) + vy * math.cos(yaw)) * dt
        yaw += wz * dt
        poses.append((x, y))
    wanderer.modes = np.array(modes)
    return np.array(cmds), np.array(poses)


def test_wanderer_is_smooth_stays_in_limits_and_covers_ground():
    lim = VelocityLimits()
    w = Wanderer(WanderConfig(), lim, (-20, -20, 20, 20), np.random.default_rng(0), 0.1)
    cmds, poses = _drive(w, 300)
    assert cmds[:, 0].min() >= lim.vx_min and cmds[:, 0].max() <= lim.vx_max
    assert np.abs(cmds[:, 1]).max() <= lim.vy_max and np.abs(cmds[:, 2]).max() <= lim.wz_max
    steps = np.abs(np.diff(cmds, axis=0))
    assert np.median(steps.max(axis=1)) < 0.1         # OU commands change smoothly tick to tick
    assert (np.abs(cmds[:, 2]) > 0.2).mean() > 0.1    # it turns ...
    assert (np.abs(cmds[:, 1]) > 0.2).mean() > 0.02   # ... and strafes
    assert np.all(np.abs(poses) <= 21.0)              # stays in the world (edge handling)
    span = np.ptp(poses, axis=0)
    assert span.max() > 15.0                          # goes places: room for 8-20 m goal segments


def test_wanderer_recovers_when_stuck():
    w = Wanderer(WanderConfig(), VelocityLimits(), None, np.random.default_rng(3), 0.1)
    cmds, poses = _drive(w, 60, stuck_box=lambda x, y: x > 3.0)
    assert w.recoveries >= 1
    recovering = w.modes == "recover"
    assert recovering.any() and np.all(cmds[recovering, 2] == 0.0)      # recovery never turns (vines!) ...
    assert np.all((cmds[recovering, 0] < 0) | (cmds[recovering, 1] != 0))   # ... it backs up or steps sideways
    assert poses[:, 0].max() < 3.5 and np.ptp(poses[:, 1]) > 1.0           # and then goes elsewhere


def test_wanderer_is_deterministic_under_seed():
    a = _drive(Wanderer(WanderConfig(), VelocityLimits(), None, np.random.default_rng(5), 0.1), 30)[0]
    b = _drive(Wanderer(WanderConfig(), VelocityLimits(), None, np.random.default_rng(5), 0.1), 30)[0]
    np.testing.assert_array_equal(a, b)


def test_a_failing_run_is_reported_and_the_others_go_on(collected, tmp_path, monkeypatch):
    import spot_vapor.collection.collect as collect_module

    real = collect_module.collect_run

    def flaky(index, *args, **kwargs):
        if index == 0:
            raise RuntimeError("simulated world failure")
        return real(index, *args, **kwargs)

    monkeypatch.setattr(collect_module, "collect_run", flaky)
    messages = []
    summaries = collect(tmp_path, 2, MINUTES, 7, load_config(), progress=messages.append)
    assert summaries[0].error and "simulated world failure" in summaries[0].error
    assert summaries[1].error is None and is_complete(run_path(tmp_path, 1))
    assert any("run 0000 FAILED" in m for m in messages)
    assert collect_module.summarise(summaries)["failed"] == [{"run": 0, "error": "RuntimeError: simulated world failure"}]


# ------------------------------------------------------------------------------------------------ the operator

def test_operator_cost_grid_blocks_trees_and_prices_vegetation():
    from spot_vapor.config.learning import OperatorConfig
    from spot_vapor.collection.operator import CostGrid
    from spot_vapor.sim.world import expand_world, load_world

    cfg = OperatorConfig()
    world = load_world("scenario1")
    grid = CostGrid(world, expand_world(world), cfg)
    j, i = grid.index(4.94, 0.0)                       # a trunk of barrier A
    assert grid.cost[j, i] == cfg.blocked_cost
    j, i = grid.index(4.8, -6.2)                       # a bush of barrier A
    assert grid.cost[j, i] == 1.0 + cfg.bush_cost
    ctg = grid.cost_to_go(world.goal.x, world.goal.y)
    j0, i0 = grid.index(world.start.x, world.start.y)
    # the cheapest way to the goal uses a gap: it costs far less than crossing one grown trunk
    assert np.isfinite(ctg[j0, i0]) and ctg[j0, i0] < 18.0 * 1.5


def test_operator_threads_the_gaps_of_scenario1_without_touching_a_tree():
    """Without its noise, the skilled operator drives through all three barriers of scenario 1 (the real simulator)."""
    from spot_vapor.config import Config, from_dict
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.collection.operator import Operator
    from spot_vapor.sim.world import expand_world, load_world

    config = from_dict(Config, {"learning": {"collect": {"operator": {"noise_sigma": [0, 0, 0],
                                                                     "explore_rate_per_s": 0}}}})
    world = load_world("scenario1")
    op = Operator(config.learning.collect.operator, config.control.limits, world, expand_world(world),
                  np.random.default_rng(0), 0.1)
    op.waypoint, op.ctg = (world.goal.x, world.goal.y), op.grid.cost_to_go(world.goal.x, world.goal.y)
    touched, reached = set(), False
    with SimBackend(world, config.sim, seed=0) as backend:
        backend.stand()
        for _ in range(600):
            state = backend.read_state()
            if state.solid_contact:
                touched.add(state.solid_contact)
            if math.hypot(state.x - world.goal.x, state.y - world.goal.y) < 1.0:
                reached = True
                break
            backend.send_velocity(*op.command(state), 0.5)
            backend.sleep(0.1)
    assert reached and not touched, (state.x, state.y, touched)


def test_operator_stays_in_limits_is_deterministic_and_replays_collections_made_before_near_misses():
    """Near misses off (the default) draw no random numbers, so the operator's earlier collections replay exactly."""
    from spot_vapor.config.learning import OperatorConfig
    from spot_vapor.collection.operator import Operator
    from spot_vapor.sim.world import expand_world, load_world

    world = load_world("scenario2")
    plants = expand_world(world)
    runs = []
    for _ in range(2):
        op = Operator(OperatorConfig(), VelocityLimits(), world, plants, np.random.default_rng(4), 0.1)
        runs.append(_drive(op, 200)[0])
    np.testing.assert_array_equal(runs[0], runs[1])
    assert len(op.trunks) > 0 and op.near_misses == 0
    # what this drive summed to before near misses existed (the code at c4004ce)
    np.testing.assert_allclose(runs[0].sum(0), [954.5868410806589, 24.813244235245218, 30.040075655649574],
                               rtol=1e-9)
    lim = VelocityLimits()
    cmds = runs[0]
    assert cmds[:, 0].min() >= lim.vx_min and cmds[:, 0].max() <= lim.vx_max
    assert np.abs(cmds[:, 1]).max() <= lim.vy_max and np.abs(cmds[:, 2]).max() <= lim.wz_max
    assert cmds[:, 0].mean() > 0.2                     # it drives, mostly forward


def test_collect_with_the_operator_records_who_drove(tmp_path):
    from spot_vapor.config import load_config as load

    config = load(None, {"learning.collect.driver": "operator"})
    summaries = collect(tmp_path, 1, MINUTES, 7, config, progress=None)
    assert summaries[0].error is None and is_complete(run_path(tmp_path, 0))
    header = read_rawlog(run_path(tmp_path, 0)).header
    assert header["info"]["driver"] == "operator"


def _near_miss_drive(contact_fraction: float, seconds: float = 8.0):
    """The operator with near misses on, in the real simulator, the tree of test-tree-ahead 1.3 m ahead of its front:
    (closest front-to-surface gap reached, solid touched?, near misses started)."""
    from spot_vapor.config import Config, from_dict
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.collection.operator import FRONT_REACH_M, Operator
    from spot_vapor.sim.world import expand_world, load_world

    config = from_dict(Config, {"learning": {"collect": {"operator": {
        "noise_sigma": [0, 0, 0], "explore_rate_per_s": 0, "near_miss_rate_per_s": 5.0,
        "near_miss_contact_fraction": contact_fraction}}}})
    world = load_world("test-tree-ahead")
    tree = world.objects[0]
    op = Operator(config.learning.collect.operator, config.control.limits, world, expand_world(world),
                  np.random.default_rng(0), 0.1)
    closest, touched = math.inf, False
    with SimBackend(world, config.sim, seed=0) as backend:
        backend.stand()
        for _ in range(int(seconds / 0.1)):
            state = backend.read_state()
            touched |= state.solid_contact is not None
            closest = min(closest, math.hypot(state.x - tree.x, state.y - tree.y) - tree.radius - FRONT_REACH_M)
            backend.send_velocity(*op.command(state), 0.5)
            backend.sleep(0.1)
    return closest, touched, op.near_misses


def test_operator_near_misses_head_for_a_trunk_and_swerve_close_to_it():
    closest, touched, started = _near_miss_drive(contact_fraction=0.0)
    assert started >= 1 and not touched
    assert closest < 1.0          # it went for the tree (1.3 m at the start) and turned away only near it


def test_operator_near_misses_sometimes_touch_the_trunk():
    _, touched, started = _near_miss_drive(contact_fraction=1.0)
    assert started >= 1 and touched


def test_collect_near_misses_need_the_operator_and_a_sane_swerve(tmp_path, capsys):
    from spot_vapor.cli import main
    from spot_vapor.config.learning import OperatorConfig

    assert main(["collect", "--worlds", "1", "--minutes", "0.1", "--out", str(tmp_path / "w"),
                 "--near-misses", "0.5"]) == 2
    assert "--near-misses" in capsys.readouterr().err and not (tmp_path / "w").exists()
    problems = dict(OperatorConfig(near_miss_swerve_s=(2.0, 1.0), near_miss_contact_fraction=1.5).validate())
    assert set(problems) == {"near_miss_swerve_s", "near_miss_contact_fraction"}
