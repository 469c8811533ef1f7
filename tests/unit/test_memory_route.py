"""Terrain memory (perception/memory.py) and the route planner (control/route.py): what a user relies on is that a
branch stays avoided after it drops out of the scan, that bushes are costly and trees blocking, and that the route
leads round a dead end instead of into it."""

import math

import numpy as np
import pytest

from spot_vapor.config import Config, from_dict
from spot_vapor.config.control import RouteConfig
from spot_vapor.control.route import RoutePlanner, blocked_cells, route_cost
from spot_vapor.control.window import Planner
from spot_vapor.core.types import NUM_JOINTS, RobotState, Scan
from spot_vapor.config.perception import MemoryConfig, RobotBoxConfig
from spot_vapor.perception.memory import TerrainMemory
from spot_vapor.perception.observation import Observation

GROUND_Z = -0.5      # body-frame z of the ground (the default perception.ground_z_m)
BETA, N = 0.25, 40


def state(x=0.0, y=0.0, yaw=0.0, t=0.0):
    zeros = np.zeros(NUM_JOINTS)
    return RobotState(time_s=t, x=x, y=y, yaw=yaw, vx=0.0, vy=0.0, wz=0.0, joint_position=zeros,
                      joint_velocity=zeros, joint_load=zeros, foot_contact=np.ones(4, bool),
                      battery_current_a=5.0, battery_voltage_v=58.0)


def scan(points, t):
    return Scan(points=np.asarray(points, np.float32).reshape(-1, 4), time_s=t)


def blob(x, y, height_above_ground, intensity, k=6, spread=0.04):
    """k returns around body-frame (x, y) at a height above the ground."""
    offsets = np.linspace(-spread, spread, k)
    return [[x + dx, y + dx / 2, GROUND_Z + height_above_ground, intensity] for dx in offsets]


def memory(start=(0.0, 0.0), goal=(10.0, 0.0), **overrides):
    m = TerrainMemory(MemoryConfig(**overrides), RobotBoxConfig(), GROUND_Z, BETA)
    m.reset(start, goal)
    return m


def near(grid, x, y):
    """Whether a body-frame grid is set within one cell of body point (x, y) (resampling may shift a cell)."""
    l, m = int(np.floor(x / BETA)) + N // 2, int(np.floor(y / BETA)) + N // 2
    return bool(grid[l - 1:l + 2, m - 1:m + 2].any())


# ------------------------------------------------------------------------------------------------ memory


def test_a_low_bright_return_is_remembered_as_solid_after_it_leaves_the_scan():
    m = memory()
    m.update(state(), scan(blob(2.0, 0.0, 0.12, 215), t=0.0))          # a branch 2 m ahead, 12 cm high
    m.update(state(x=1.5, t=1.0), scan(np.empty((0, 4)), t=1.0))       # 1.5 m on: the scan no longer shows it
    grid = m.solid_in_body(1.5, 0.0, 0.0, N, BETA)
    assert near(grid, 0.5, 0.0), "the branch 0.5 m ahead must still be solid"
    assert grid.sum() <= 4


def test_the_remembered_solid_rotates_with_the_robot():
    m = memory()
    m.update(state(), scan(blob(2.0, 0.0, 0.12, 215), t=0.0))
    grid = m.solid_in_body(2.0, -1.0, math.pi / 2, N, BETA)            # facing +y, the branch 1 m ahead
    assert near(grid, 1.0, 0.0) and not near(grid, 0.0, -1.0)


@pytest.mark.parametrize("height, intensity", [(0.12, 64.0), (0.12, 150.0), (0.6, 170.0)])
def test_grass_bushes_and_vines_are_not_solid(height, intensity):
    m = memory()
    m.update(state(), scan(blob(2.0, 0.0, height, intensity, k=20), t=0.0))
    assert not m.solid.any()


def test_a_trunk_seen_above_the_ground_is_solid_and_a_bush_dense():
    m = memory()
    m.update(state(), scan(blob(3.0, 1.0, 1.0, 230) + blob(3.0, -1.0, 1.0, 140), t=0.0))
    (tj, ti, _), (bj, bi, _) = m.frame.index(3.0, 1.0), m.frame.index(3.0, -1.0)
    assert m.solid[tj, ti] and not m.dense[tj, ti]
    assert m.dense[bj, bi] and not m.solid[bj, bi]


def test_a_bush_face_shadows_the_unseen_cells_behind_it_until_the_ground_is_seen_there():
    m = memory()
    m.update(state(), scan(blob(3.0, 0.0, 1.0, 140), t=0.0))
    j, i, _ = m.frame.index(3.7, 0.0)
    assert m.dense[j, i], "0.7 m behind the face, unseen: taken as bush"
    m.update(state(x=3.0, t=1.0), scan(blob(0.7, 0.0, 0.0, 20), t=1.0))  # later a ray reaches the ground there
    assert not m.dense[j, i]
    far_j, far_i, _ = m.frame.index(5.0, 0.0)
    assert not m.dense[far_j, far_i], "2 m behind the face is beyond shadow_m"


def test_a_scan_is_added_once_and_points_on_the_robot_are_ignored():
    m = memory()
    # One return 2 m ahead, and four from the robot's own legs.
    s = scan(blob(2.0, 0.0, 0.12, 215, k=1) + blob(0.2, 0.0, 0.12, 215, k=4), t=0.0)
    m.update(state(), s)
    m.update(state(t=0.1), s)                                           # the same sweep read twice
    assert not m.solid.any(), "one return (counted once) is below min_solid_hits; the leg returns are dropped"


def test_admissible_velocities_avoid_a_remembered_branch():
    cfg = from_dict(Config, {}).control
    planner = Planner(cfg, BETA)
    m = memory()
    m.update(state(), scan(blob(1.9, 0.0, 0.12, 215), t=0.0))
    remembered = m.solid_in_body(1.3, 0.0, 0.0, N, BETA)               # the branch is 0.6 m ahead now
    base = dict(maps=np.zeros((3, N, N), np.float32), mean_intensity=np.full((N, N), np.nan, np.float32),
                stability=np.zeros(2, np.float32), goal_body=np.array([5.0, 0.0]), velocity=np.zeros(3),
                time_s=1.0, intensity_valid=True)
    ahead = np.array([0.7, 0.0, 0.0])
    assert planner.is_admissible(Observation(**base), ahead), "without memory the empty scan shows nothing"
    assert not planner.is_admissible(Observation(**base, remembered_solid=remembered), ahead)
    assert planner.is_admissible(Observation(**base, remembered_solid=remembered), np.array([-0.3, 0.0, 0.0]))


# ------------------------------------------------------------------------------------------------ route


class FakeMemory:
    """A memory whose solid, dense and stuck grids a test draws directly (in TerrainMemory's frame)."""

    def __init__(self, start=(0.0, 0.0), goal=(18.0, 0.0)):
        real = memory(start, goal)
        self.frame = real.frame
        self.solid = np.zeros((real.frame.ny, real.frame.nx), bool)
        self.dense = np.zeros_like(self.solid)
        self.stuck = np.zeros_like(self.solid)

    def fill(self, grid, x0, x1, y0, y1):
        f = self.frame
        xs, ys = f.center(np.zeros(f.nx, int), np.arange(f.nx))[0], f.center(np.arange(f.ny), np.zeros(f.ny, int))[1]
        grid[np.ix_((ys >= y0) & (ys <= y1), (xs >= x0) & (xs <= x1))] = True


def u_walls(m: FakeMemory, grid=None):
    """A U of rock walls open towards the start (scenario 2's shape, in solids)."""
    grid = m.solid if grid is None else grid
    m.fill(grid, 9, 13, -4.5, 4.5)
    m.fill(grid, 5, 9, 2.5, 4.5)
    m.fill(grid, 5, 9, -4.5, -2.5)


def test_on_open_ground_the_subgoal_lies_on_the_straight_line_at_the_lookahead():
    planner, m = RoutePlanner(RouteConfig()), FakeMemory()
    sx, sy = planner.subgoal(m, 0.0, 0.0, (18.0, 0.0), now_s=0.0)
    assert abs(sy) < 0.3 and 3.5 <= sx <= 4.6


def test_the_route_leads_out_of_and_around_a_dead_end():
    planner, m = RoutePlanner(RouteConfig()), FakeMemory()
    u_walls(m)
    sx, sy = planner.subgoal(m, 7.0, 0.0, (18.0, 0.0), now_s=0.0)     # inside the U's mouth
    assert sx < 7.0 and abs(sy) > 1.0, f"sub-goal ({sx:.1f}, {sy:.1f}) must lead back out and sideways"
    assert np.all(np.abs(planner.path[(planner.path[:, 0] > 9.5) & (planner.path[:, 0] < 12.5), 1]) > 4.5), \
        "the route must pass the walls' end, not cross them"


def test_the_route_keeps_clear_of_a_tree_and_leaves_bushes_to_the_critic():
    """Vegetation has no cost in the route: a bush band is crossed on the straight line, and a dead end of bushes
    is no dead end to it. Whether to push through is the critic's decision."""
    planner, m = RoutePlanner(RouteConfig()), FakeMemory()
    m.fill(m.solid, 4.0, 4.3, -0.3, 0.3)             # a trunk on the straight line
    m.fill(m.dense, 8.0, 10.0, -6.0, 1.0)            # a bush band, open above y = 1
    planner.subgoal(m, 0.0, 0.0, (18.0, 0.0), now_s=0.0)
    path = planner.path
    near_tree = np.hypot(path[:, 0] - 4.15, path[:, 1]).min()
    assert near_tree >= 0.5
    crossing = path[(path[:, 0] > 8.2) & (path[:, 0] < 9.8)]
    assert len(crossing) and np.all(np.abs(crossing[:, 1]) < 0.6), "straight through the bushes"
    thicket = FakeMemory()
    u_walls(thicket, thicket.dense)
    planner = RoutePlanner(RouteConfig())
    sx, sy = planner.subgoal(thicket, 7.0, 0.0, (18.0, 0.0), now_s=0.0)
    assert sx > 7.0 and abs(sy) < 0.5, "a U of bushes is crossed, not gone round"


def test_the_route_avoids_where_the_run_got_stuck():
    planner, m = RoutePlanner(RouteConfig()), FakeMemory()
    m.fill(m.stuck, 3.0, 3.6, -0.6, 0.6)             # recovery marked the strip ahead of where it pushed
    planner.subgoal(m, 0.0, 0.0, (18.0, 0.0), now_s=0.0)
    j, i, _ = m.frame.index(planner.path[:, 0], planner.path[:, 1])
    assert not m.stuck[j, i].any() and np.abs(planner.path[:, 1]).max() > 0.6, "round the marked strip"


def test_a_route_that_becomes_slightly_longer_is_kept_rather_than_switching_sides():
    def thicket(wider_side):        # the U, half a metre wider on one side: that way round is a little longer
        m = FakeMemory()
        u_walls(m)
        m.fill(m.solid, 5, 13, 4.5, 5.0) if wider_side > 0 else m.fill(m.solid, 5, 13, -5.0, -4.5)
        return m

    planner = RoutePlanner(RouteConfig(replan_period_s=0.5))
    first = np.sign(planner.subgoal(thicket(+1), 3.0, 0.0, (18.0, 0.0), now_s=0.0)[1])
    assert first < 0, "the narrower side first"
    # New observations make the other side the shorter one, by about a metre: not worth swinging round for.
    again = np.sign(planner.subgoal(thicket(-1), 3.2, 0.0, (18.0, 0.0), now_s=1.0)[1])
    assert planner.replans == 2 and again == first
    fresh = np.sign(RoutePlanner(RouteConfig()).subgoal(thicket(-1), 3.2, 0.0, (18.0, 0.0), now_s=1.0)[1])
    assert fresh > 0, "a planner without the earlier route takes the now shorter side"


def test_near_the_goal_the_subgoal_is_the_goal_and_without_memory_too():
    planner, m = RoutePlanner(RouteConfig()), FakeMemory()
    assert planner.subgoal(m, 15.0, 0.5, (18.0, 0.0), now_s=0.0) == (18.0, 0.0)
    assert planner.subgoal(None, 0.0, 0.0, (18.0, 0.0), now_s=0.0) == (18.0, 0.0)
    assert RoutePlanner(RouteConfig(enabled=False)).subgoal(m, 0.0, 0.0, (18.0, 0.0), 0.0) == (18.0, 0.0)


def test_a_goal_behind_a_trunk_close_by_is_not_the_subgoal():
    """Within the lookahead, a goal straight behind a trunk would make the critic choose between the trunk and
    standing still; the sub-goal leads round it instead."""
    planner, m = RoutePlanner(RouteConfig()), FakeMemory()
    m.fill(m.solid, 16.0, 16.3, -0.2, 0.2)
    sx, sy = planner.subgoal(m, 14.5, 0.0, (18.0, 0.0), now_s=0.0)
    assert (sx, sy) != (18.0, 0.0) and abs(sy) >= 0.5
    assert RoutePlanner(RouteConfig()).subgoal(FakeMemory(), 14.5, 0.0, (18.0, 0.0), now_s=0.0) == (18.0, 0.0)


def test_a_near_subgoal_moves_out_on_its_bearing_while_it_stays_in_sight():
    """Round a wall's corner the in-sight carrot can be 1 m off; the critic gets a point 4 m out on the same
    bearing, or as far as it stays in sight."""
    def memory_with_bush():
        m = FakeMemory()
        m.fill(m.solid, 3.0, 6.0, -3.0, 0.3)            # a block of rock just ahead, open above y = 0.3
        return m

    plain = RoutePlanner(RouteConfig(subgoal_distance_m=0.0))
    near = plain.subgoal(memory_with_bush(), 2.0, -0.5, (18.0, 0.0), 0.0)
    planner = RoutePlanner(RouteConfig(subgoal_distance_m=4.0))
    out = planner.subgoal(memory_with_bush(), 2.0, -0.5, (18.0, 0.0), 0.0)
    d_near, d_out = np.hypot(near[0] - 2.0, near[1] + 0.5), np.hypot(out[0] - 2.0, out[1] + 0.5)
    assert d_near < 3.0 and d_near < d_out <= 4.0 + 1e-9
    bearing = lambda p: math.atan2(p[1] + 0.5, p[0] - 2.0)      # noqa: E731
    assert bearing(out) == pytest.approx(bearing(near), abs=1e-9)
    fj, fi, inside = memory_with_bush().frame.index(*out)
    assert inside and planner._in_sight(memory_with_bush().frame, 2.0, -0.5, int(fj), int(fi), out)


def test_stuck_detector_judges_displacement_against_the_command():
    from spot_vapor.control.progress import StuckDetector

    pushing, walking, spinning = (StuckDetector(3.0, 0.25, 0.1) for _ in range(3))
    results = {"pushing": [], "walking": [], "spinning": []}
    for k in range(40):
        results["pushing"].append(pushing.update(1.0 + 0.01 * (k % 2), 0.0, 0.0, (0.5, 0.0, 0.0)))
        results["walking"].append(walking.update(0.05 * k, 0.0, 0.0, (0.5, 0.0, 0.0)))
        results["spinning"].append(spinning.update(0.0, 0.0, 0.001 * k, (0.0, 0.0, 0.7)))
    assert not any(results["pushing"][:30]) and all(results["pushing"][30:])
    assert not any(results["walking"])
    assert all(results["spinning"][30:])


def test_route_cost_blocks_near_solids_and_where_stuck_only():
    cfg = RouteConfig()
    solid, stuck = np.zeros((20, 20), bool), np.zeros((20, 20), bool)
    solid[10, 10] = True
    stuck[2, 2] = True
    cost = route_cost(blocked_cells(solid, stuck, BETA, cfg), cfg)
    assert cost[10, 11] == cfg.blocked_cost and cost[10, 12] == 1.0        # 0.25 m blocked, 0.5 m free
    assert cost[2, 2] == cfg.blocked_cost and cost[2, 3] == 1.0
    assert set(np.unique(cost)) == {1.0, cfg.blocked_cost}


# ------------------------------------------------------------------------------------------------ in the simulator


def walk(world_name, seconds, vx):
    """Walk straight from a bundled world's start at vx for ``seconds`` (sim time), feeding Perception each tick;
    return (world, final state, perception)."""
    from spot_vapor.config import load_config
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.perception.observation import Perception
    from spot_vapor.sim.world import load_world

    cfg = load_config()
    world = load_world(f"configs/worlds/{world_name}.yaml")
    perception = Perception(cfg.perception)
    with SimBackend(world, cfg.sim, seed=world.seed) as backend:
        backend.stand()
        st = backend.read_state()
        perception.reset((world.goal.x, world.goal.y), (st.x, st.y))
        for _ in range(int(round(seconds / 0.1))):
            backend.send_velocity(vx, 0.0, 0.0, 0.5)
            backend.sleep(0.1)
            st = backend.read_state()
            perception.observe(st, backend.read_scan())
    return world, st, perception


def test_in_scenario2_the_route_leaves_the_thicket_to_the_critic():
    """The memory sees the U of bushes as dense, not solid; the route prices no vegetation, so it leads on through
    the thicket, and going through or round is the critic's decision."""
    world, st, perception = walk("scenario2", 10.0, 0.6)         # into the U's mouth, x ~ 6 m
    assert 5.0 < st.x < 7.0 and abs(st.y) < 0.5
    memory = perception.memory
    assert memory.dense.sum() > 10 * memory.solid.sum(), "the bushes are seen, as dense, not solid"
    planner = RoutePlanner(RouteConfig())
    sx, sy = planner.subgoal(memory, st.x, st.y, (world.goal.x, world.goal.y), now_s=0.0)
    assert sx > st.x + 2.0, f"sub-goal ({sx:.1f}, {sy:.1f}) leads on towards the goal"


def test_in_scenario4_the_memory_s_solids_are_the_branches_and_trunks():
    world, st, perception = walk("scenario4", 6.0, 0.5)
    memory = perception.memory
    j, i = np.nonzero(memory.solid)
    x, y = memory.frame.center(j, i)
    near_solid = np.zeros(len(x), bool)
    from spot_vapor.sim.world import expand_world

    for p in expand_world(world):
        if p.type in ("tree", "rock"):
            near_solid |= np.hypot(x - p.x, y - p.y) <= p.radius + 0.3
        elif p.type == "wall":
            c, s = math.cos(p.yaw), math.sin(p.yaw)
            u, v = c * (x - p.x) + s * (y - p.y), -s * (x - p.x) + c * (y - p.y)
            near_solid |= (np.abs(u) <= p.length / 2 + 0.3) & (np.abs(v) <= p.thickness / 2 + 0.3)
    assert len(x) >= 20 and near_solid.mean() >= 0.95, f"{len(x)} solid cells, {near_solid.mean():.0%} on solids"
    branch = [o for o in world.objects if o.type == "wall" and (o.x, o.y) == (5.5, -2.6)][0]
    c, s = math.cos(branch.yaw), math.sin(branch.yaw)
    on_branch = (np.abs(c * (x - branch.x) + s * (y - branch.y)) <= branch.length / 2 + 0.2) & \
        (np.abs(-s * (x - branch.x) + c * (y - branch.y)) <= 0.3)
    assert on_branch.sum() >= 3, "the fallen branch 3 m ahead-right is remembered"


@pytest.mark.parametrize("goal", [(1e9, 0.0), (1000.0, 1000.0), (-300.0, 5.0), (0.0, -1e12)])
def test_the_memory_stays_bounded_however_far_the_goal(goal):
    """At most max_size_m (60 m) per side: it covers the start and the first part of the way to a far goal, and
    the route planner hands such a goal to the local planner as it is."""
    mem = memory(goal=goal)
    cells = int(math.ceil(MemoryConfig().max_size_m / BETA))
    assert mem.frame.nx <= cells and mem.frame.ny <= cells
    along = 30.0 * np.asarray(goal) / math.hypot(*goal)    # 30 m of the way there
    assert mem.frame.index(0.0, 0.0)[2] and mem.frame.index(*along)[2]
    planner = RoutePlanner(RouteConfig())
    assert planner.subgoal(mem, 0.0, 0.0, goal, 0.0) == goal
    near = memory(goal=(20.0, 3.0))                       # nearer goals: the box as before, start-goal grown by 8 m
    assert (near.frame.nx, near.frame.ny) == (int(math.ceil(36.0 / BETA)), int(math.ceil(19.0 / BETA)))
