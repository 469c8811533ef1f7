"""Perception: cost maps (eqs. 4-6), stability features S_p, the Observation. Hand-computed scans, real components."""

import json
import warnings

import numpy as np
import pytest

from spot_vapor.config import ConfigError, from_dict
from spot_vapor.core.types import NUM_JOINTS, RobotState, Scan
from spot_vapor.config.perception import PerceptionConfig
from spot_vapor.perception.costmaps import (IntensityMissingWarning, cell_centers, compute_cost_maps, goal_map,
                                            goal_maps, height_map, intensity_map, mean_intensity_map, world_to_body)
from spot_vapor.perception.observation import Perception
from spot_vapor.perception.stability import (FEATURE_NAMES, StabilityModel, StabilityModelError, StabilityTracker,
                                             fit_stability_model, load_stability_model, moving_mean,
                                             stability_features, stability_series)

N, BETA = 40, 0.25
CFG = PerceptionConfig(intensity_map="sum")     # eq. 4, what these tests check (the shipped maps are "mean")


def pts(*rows):
    return np.array(rows, dtype=np.float32).reshape(-1, 4)


def make_state(t=0.0, x=0.0, y=0.0, yaw=0.0, hip=0.0, load=20.0, current=8.0, vx=0.0, vy=0.0, wz=0.0):
    position = np.zeros(NUM_JOINTS)
    position[0::3] = hip        # hx
    position[1::3] = 0.8 + hip  # hy
    position[2::3] = -1.5       # kn
    return RobotState(time_s=t, x=x, y=y, yaw=yaw, vx=vx, vy=vy, wz=wz, joint_position=position,
                      joint_velocity=np.zeros(NUM_JOINTS), joint_load=np.full(NUM_JOINTS, load),
                      foot_contact=np.ones(4, bool), battery_current_a=current, battery_voltage_v=58.0)


# ---------------------------------------------------------------- grid and scan maps

def test_cell_centers_follow_the_grid_contract():
    xs, ys = cell_centers(N, BETA)
    assert xs.shape == (N,) and ys.shape == (N,)
    assert xs[N // 2] == pytest.approx(0.125) and xs[0] == pytest.approx(-5.0 + 0.125)
    assert ys[N // 2 - 1] == pytest.approx(-0.125)


def test_point_lands_in_the_right_cell_with_the_right_intensity_and_height():
    # 1.1 m ahead, 0.6 m left, 0.8 m above the body (1.32 m above the ground), intensity 200.
    scan = pts([1.1, 0.6, 0.8, 200.0])
    l, m = N // 2 + 4, N // 2 + 2             # floor(1.1 / 0.25) = 4, floor(0.6 / 0.25) = 2
    inten = intensity_map(scan, N, BETA)
    expected = 200.0 / BETA ** 2 / CFG.intensity_full_scale * 100.0
    assert inten[l, m] == pytest.approx(expected, rel=1e-5)
    assert np.count_nonzero(inten) == 1
    height = height_map(scan, N, BETA, ground_z=-0.52)
    assert height[l, m] == pytest.approx((0.8 + 0.52) / 2.0 * 100.0, rel=1e-5)
    assert np.count_nonzero(height) == 1
    mean = mean_intensity_map(scan, N, BETA)
    assert mean[l, m] == pytest.approx(200.0)
    assert np.isnan(mean).sum() == N * N - 1


def test_negative_coordinates_use_floor_cells_and_behind_right_is_low_indices():
    scan = pts([-0.01, -0.01, 1.0, 100.0], [-4.99, -4.99, 0.0, 100.0], [5.01, 0.0, 0.0, 100.0])  # 1 m up: not the body
    inten = intensity_map(scan, N, BETA)
    assert inten[N // 2 - 1, N // 2 - 1] > 0      # just behind-right of the centre
    assert inten[0, 0] > 0                         # far corner
    assert np.count_nonzero(inten) == 2            # 5.01 m ahead is off the 10 m map


def test_intensity_sums_points_in_a_cell_and_clips_at_100():
    two = pts([2.1, 0.1, 0.0, 50.0], [2.2, 0.2, 0.3, 70.0])
    inten = intensity_map(two, N, BETA)
    assert inten[N // 2 + 8, N // 2] == pytest.approx(120.0 / BETA ** 2 / CFG.intensity_full_scale * 100, rel=1e-5)
    many = np.tile(pts([2.1, 0.1, 0.0, 255.0]), (1000, 1))
    assert intensity_map(many, N, BETA).max() == pytest.approx(100.0)
    assert mean_intensity_map(two, N, BETA)[N // 2 + 8, N // 2] == pytest.approx(60.0)


def test_mean_intensity_map_keeps_a_trunk_apart_from_a_bush_that_eq4_clips_alike():
    """`intensity_map: mean`: C_i is each cell's mean return intensity on [0, 100], so a bright trunk and a dimmer
    bush stay apart where eq. 4's sums of many close-range returns both clip to 100."""
    trunk = np.tile(pts([2.1, 0.1, 0.3, 230.0]), (1000, 1))
    bush = np.tile(pts([2.1, 1.1, 0.3, 140.0]), (1000, 1))
    scan = np.vstack([trunk, bush])
    rows, trunk_col, bush_col = N // 2 + 8, N // 2, N // 2 + 4
    summed = compute_cost_maps(scan, CFG).intensity
    assert summed[rows, trunk_col] == summed[rows, bush_col] == pytest.approx(100.0)
    mean = compute_cost_maps(scan, PerceptionConfig(intensity_map="mean"))
    assert mean.intensity[rows, trunk_col] == pytest.approx(230 * 100 / 255, rel=1e-5)
    assert mean.intensity[rows, bush_col] == pytest.approx(140 * 100 / 255, rel=1e-5)
    assert mean.intensity[rows + 4, trunk_col] == 0.0            # no return: 0, not NaN
    np.testing.assert_array_equal(mean.height, compute_cost_maps(scan, CFG).height)


def test_height_is_the_max_per_cell_and_never_wraps():
    scan = pts([1.0, 1.0, 0.1, 10.0], [1.1, 1.1, 0.9, 10.0], [1.2, 1.2, 0.4, 10.0])
    h = height_map(scan, N, BETA, ground_z=-0.5, full_scale_m=2.0)
    assert h[N // 2 + 4, N // 2 + 4] == pytest.approx((0.9 + 0.5) / 2.0 * 100, rel=1e-5)
    # Heights far above full scale (and above 256 of any unit: 300 m) saturate at 100; they never wrap to low values.
    tall = height_map(pts([1.0, 0.0, 300.0, 10.0], [-1.0, 0.0, 2.56, 10.0], [3.0, 0.0, 2.57, 10.0]), N, BETA, -0.5)
    assert tall[N // 2 + 4, N // 2] == 100.0
    assert tall[N // 2 - 4, N // 2] == 100.0 and tall[N // 2 + 12, N // 2] == 100.0
    # Returns below the ground level read 0, like empty cells.
    assert height_map(pts([1.0, 0.0, -0.9, 10.0]), N, BETA, -0.5).max() == 0.0


def test_empty_scan_gives_empty_maps():
    maps = compute_cost_maps(np.empty((0, 4), np.float32), CFG)
    assert maps.intensity.shape == (N, N) and maps.intensity.dtype == np.float32
    assert not maps.intensity.any() and not maps.height.any()
    assert np.isnan(maps.mean_intensity).all()
    assert maps.intensity_valid and maps.points_used == 0


def test_non_finite_xyz_are_dropped():
    scan = pts([np.nan, 1.0, 0.0, 100.0], [1.0, np.inf, 0.0, 100.0], [1.0, 1.0, np.nan, 100.0],
               [1e30, 0.0, 0.0, 100.0], [1.0, 0.0, 0.0, 100.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning from casting NaN to an index either
        maps = compute_cost_maps(scan, CFG)
    assert maps.points_used == 1
    assert np.count_nonzero(maps.intensity) == 1 and maps.intensity[N // 2 + 4, N // 2] > 0


def test_points_on_the_robot_body_are_dropped():
    body = pts([0.3, 0.1, 0.0, 250.0], [-0.5, -0.2, -0.3, 250.0], [0.0, 0.3, 0.2, 250.0])
    maps = compute_cost_maps(body, CFG)
    assert maps.points_used == 0 and not maps.intensity.any() and not maps.height.any()
    # The same place above the body (a branch overhead) is kept.
    assert compute_cost_maps(pts([0.3, 0.1, 1.0, 250.0]), CFG).points_used == 1


def test_nan_intensity_is_reported_not_silently_zeroed():
    scan = pts([1.0, 0.0, 0.2, np.nan], [2.0, 0.0, 0.5, np.nan])
    with pytest.warns(IntensityMissingWarning):
        maps = compute_cost_maps(scan, CFG)
    assert not maps.intensity_valid
    assert np.isnan(maps.mean_intensity).all()        # no cell pretends to know its intensity
    assert maps.height[N // 2 + 4, N // 2] > 0        # geometry still counts
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert compute_cost_maps(pts([1.0, 0.0, 0.2, 30.0]), CFG).intensity_valid


# ---------------------------------------------------------------- goal map

def test_goal_map_is_zero_at_the_goal_and_its_gradient_points_at_it():
    goal = np.array([3.0, -2.0])
    g = goal_map(goal, d_tot=10.0, n=N, beta=BETA, alpha_g=100.0)
    assert g.shape == (N, N) and g.dtype == np.float32
    xs, ys = cell_centers(N, BETA)
    l, m = np.unravel_index(np.argmin(g), g.shape)
    assert abs(xs[l] - goal[0]) <= BETA / 2 and abs(ys[m] - goal[1]) <= BETA / 2
    # Descending the map from the robot's cell heads towards the goal.
    grad_l, grad_m = np.gradient(g.astype(np.float64))
    c = N // 2
    descent = -np.array([grad_l[c, c], grad_m[c, c]])
    to_goal = goal - np.array([xs[c], ys[c]])
    cos = descent @ to_goal / np.linalg.norm(descent) / np.linalg.norm(to_goal)
    assert cos > 0.99
    # Eq. 6 value: alpha_g * distance / d_tot.
    assert g[c, c] == pytest.approx(100.0 * np.hypot(*(goal - [xs[c], ys[c]])) / 10.0, rel=1e-5)
    assert g.max() <= 100.0 and g.min() >= 0.0


def test_goal_maps_batch_equals_single_maps():
    goals = np.array([[1.0, 0.0], [-3.0, 4.0], [20.0, 0.0]])
    d = np.array([2.0, 5.0, 25.0])
    batch = goal_maps(goals, d, N, BETA, 100.0)
    assert batch.shape == (3, N, N)
    for k in range(3):
        np.testing.assert_array_equal(batch[k], goal_map(goals[k], d[k], N, BETA, 100.0))
    # A goal far outside the map still gives a finite gradient-bearing map; a zero d_tot is defined.
    assert np.ptp(batch[2]) > 0
    assert np.isfinite(goal_map([0.0, 0.0], 0.0, N, BETA)).all()


def test_world_to_body_rotates_with_the_pose():
    # Robot at (1, 1) facing +y: a point at (1, 3) is 2 m straight ahead.
    np.testing.assert_allclose(world_to_body(np.array([1.0, 3.0]), 1.0, 1.0, np.pi / 2), [2.0, 0.0], atol=1e-12)


# ---------------------------------------------------------------- config

def test_perception_config_rejects_bad_values_with_the_key():
    with pytest.raises(ConfigError, match="perception.height_full_scale_m"):
        from_dict(PerceptionConfig, {"height_full_scale_m": 0}, "x.yaml", "perception")
    with pytest.raises(ConfigError, match="robot_box.x_min"):
        from_dict(PerceptionConfig, {"robot_box": {"x_min": 1.0, "x_max": 0.5}}, "x.yaml", "perception")
    with pytest.raises(ConfigError, match="stability_window"):
        from_dict(PerceptionConfig, {"stability_window": 2}, "x.yaml", "perception")
    with pytest.raises(ConfigError, match="perception.intensity_map.*sum, mean"):
        from_dict(PerceptionConfig, {"intensity_map": "median"}, "x.yaml", "perception")


# ---------------------------------------------------------------- stability

def synthetic_rows(rng, t, hip_std=0.02, load_std=2.0):
    hips = rng.normal(0.0, hip_std, (t, 8))
    hips[:, 1::2] += 0.8
    return np.hstack([hips, rng.normal(30.0, load_std, (t, 4)), rng.normal(9.0, 1.0, (t, 1))])


def test_features_take_hips_leg_load_norms_and_current():
    state = make_state(hip=0.1, load=3.0, current=12.5)
    row = stability_features(state)
    assert row.shape == (13,) and len(FEATURE_NAMES) == 13
    np.testing.assert_allclose(row[:8], [0.1, 0.9] * 4)
    np.testing.assert_allclose(row[8:12], np.sqrt(3 * 9.0))
    assert row[12] == 12.5


def test_tracker_default_before_the_window_fills():
    model = fit_stability_model(synthetic_rows(np.random.default_rng(0), 500), smoothing_ticks=1)
    tracker = StabilityTracker(model, window=20, min_samples=3)
    assert tracker.features().tolist() == [0.0, 0.0]
    tracker.push(make_state(hip=0.0))
    tracker.push(make_state(hip=0.2))
    assert tracker.features().tolist() == [0.0, 0.0]          # 2 samples: still the default
    tracker.push(make_state(hip=-0.2))
    partial = tracker.features()
    assert partial.dtype == np.float32 and partial[0] > 0     # 3 samples: variance over what is there
    proj = model.project(np.array([stability_features(make_state(hip=h)) for h in (0.0, 0.2, -0.2)]))
    np.testing.assert_allclose(partial, proj.var(axis=0), rtol=1e-5)
    for _ in range(40):                                       # the window slides: old swings are forgotten
        tracker.push(make_state(hip=0.0))
    assert len(tracker) == 20 and tracker.features().max() == pytest.approx(0.0, abs=1e-9)


def test_tracker_smooths_over_the_model_window_like_the_fit_does():
    rng = np.random.default_rng(5)
    rows = synthetic_rows(rng, 60)
    model = fit_stability_model(rows, smoothing_ticks=5)
    assert model.smoothing_ticks == 5
    series = stability_series(model, rows, window=20, min_samples=3)
    smoothed = model.project(moving_mean(rows, 5))
    # S_p at tick 40 is the variance of the smoothed projections of ticks 21..40.
    np.testing.assert_allclose(series[40], smoothed[21:41].var(axis=0), rtol=1e-5)
    # An oscillation with the smoothing period (a trot cycle) is averaged away; a slow drift is not.
    t = np.arange(60)
    base = rows.mean(axis=0)
    trot = np.tile(base, (60, 1))
    cycle = np.array([1.0, 1.0, -1.0, -1.0, 0.0])         # one 5-tick cycle, mean 0 (stance / swing)
    trot[:, 8:12] += 25.0 * cycle[(t[:, None] + np.array([0, 2, 2, 0])) % 5]
    drift = np.tile(base, (60, 1))
    drift[:, 8:12] += 25.0 * np.sin(2 * np.pi * t[:, None] / 40)
    trot_sp = stability_series(model, trot)[-1]
    drift_sp = stability_series(model, drift)[-1]
    assert trot_sp.sum() < 0.1 * drift_sp.sum()


def test_shaky_gait_has_higher_stability_variance_than_a_steady_one():
    rng = np.random.default_rng(1)
    model = fit_stability_model(synthetic_rows(rng, 2000, hip_std=0.05, load_std=5.0))
    steady = StabilityTracker(model, 20)
    shaky = StabilityTracker(model, 20)
    for row in synthetic_rows(rng, 20, hip_std=0.01, load_std=1.0):
        steady.push_features(row)
    for row in synthetic_rows(rng, 20, hip_std=0.15, load_std=15.0):
        shaky.push_features(row)
    assert np.sqrt((shaky.features() ** 2).sum()) > 10 * np.sqrt((steady.features() ** 2).sum())


def test_stability_model_round_trip_and_bad_files(tmp_path):
    model = fit_stability_model(synthetic_rows(np.random.default_rng(2), 300), info={"source": "unit test"})
    path = tmp_path / "pca.json"
    model.save(path)
    back = load_stability_model(path)
    rows = synthetic_rows(np.random.default_rng(3), 10)
    np.testing.assert_array_equal(back.project(rows), model.project(rows))
    assert back.info["source"] == "unit test" and back.info["rows"] == 300
    assert back.smoothing_ticks == model.smoothing_ticks == 5
    data = json.loads(path.read_text())
    data["format"] = "spot-vapor-stability-pca/0"
    with pytest.raises(StabilityModelError, match="format"):
        StabilityModel.from_dict(data, "pca.json")
    data = model.to_dict()
    data["components"] = [[1.0, 2.0]]
    with pytest.raises(StabilityModelError, match="pca.json: components"):
        StabilityModel.from_dict(data, "pca.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(StabilityModelError, match="bad.json"):
        load_stability_model(tmp_path / "bad.json")


def test_shipped_default_model_loads():
    model = load_stability_model()
    assert model.components.shape == (2, 13)
    assert model.info.get("source")


# ---------------------------------------------------------------- Perception / Observation

def test_perception_builds_an_observation_in_the_body_frame():
    perception = Perception(PerceptionConfig(), load_stability_model())
    perception.reset(goal_world_xy=(10.0, 5.0), start_xy=(0.0, 5.0))
    assert perception.d_tot == pytest.approx(10.0)
    # Robot at (8, 5) facing +y (north): the goal 2 m east is 2 m to its right.
    state = make_state(t=3.0, x=8.0, y=5.0, yaw=np.pi / 2, vx=0.4, vy=0.1, wz=-0.2)
    scan = Scan(points=pts([1.0, 0.0, 0.3, 180.0]), time_s=2.95, source="test")
    obs = perception.observe(state, scan)
    assert obs.maps.shape == (3, N, N) and obs.maps.dtype == np.float32
    assert obs.maps.min() >= 0 and obs.maps.max() <= 100
    np.testing.assert_allclose(obs.goal_body, [0.0, -2.0], atol=1e-9)
    goal = obs.maps[2]
    l, m = np.unravel_index(np.argmin(goal), goal.shape)
    xs, ys = cell_centers(N, BETA)
    assert abs(xs[l] - 0.0) <= BETA / 2 + 1e-9 and abs(ys[m] + 2.0) <= BETA / 2 + 1e-9
    assert obs.maps[0][N // 2 + 4, N // 2] > 0 and obs.maps[1][N // 2 + 4, N // 2] > 0
    assert obs.mean_intensity[N // 2 + 4, N // 2] == pytest.approx(180.0)
    np.testing.assert_allclose(obs.velocity, [0.4, 0.1, -0.2])
    assert obs.time_s == 3.0 and obs.scan_time_s == 2.95 and obs.intensity_valid
    assert obs.stability.shape == (2,) and obs.stability.dtype == np.float32
    assert obs.goal_distance_m == pytest.approx(2.0)


def test_perception_flags_a_scan_without_intensity_and_survives_no_scan():
    perception = Perception(PerceptionConfig(), load_stability_model())
    perception.reset((5.0, 0.0), (0.0, 0.0))
    with pytest.warns(IntensityMissingWarning):
        obs = perception.observe(make_state(), Scan(points=pts([1.0, 0.0, 0.3, np.nan]), time_s=0.0))
    assert not obs.intensity_valid
    obs = perception.observe(make_state(t=0.1), None)
    assert not obs.maps[:2].any() and np.isnan(obs.scan_time_s)


def test_perception_reset_clears_the_stability_window():
    perception = Perception(PerceptionConfig(stability_window=5), load_stability_model())
    perception.reset((5.0, 0.0), (0.0, 0.0))
    for k in range(5):
        obs = perception.observe(make_state(t=0.1 * k, hip=0.3 * (-1) ** k, load=10 + 20 * (k % 2)), None)
    assert obs.stability.max() > 0
    perception.reset((5.0, 0.0), (0.0, 0.0))
    assert perception.observe(make_state(), None).stability.tolist() == [0.0, 0.0]


def test_perception_loads_the_model_named_in_the_config(tmp_path):
    assert Perception(PerceptionConfig()).stability_model.components.shape == (2, 13)   # shipped default
    model = fit_stability_model(synthetic_rows(np.random.default_rng(4), 100), info={"source": "mine"})
    model.save(tmp_path / "mine.json")
    perception = Perception(PerceptionConfig(stability_model_path=str(tmp_path / "mine.json")))
    assert perception.stability_model.info["source"] == "mine"
    with pytest.raises(StabilityModelError, match="missing.json"):
        Perception(PerceptionConfig(stability_model_path=str(tmp_path / "missing.json")))
    (tmp_path / "binary.json").write_bytes(b"\x1f\x8b\x08\x00 gzip, not JSON")
    with pytest.raises(StabilityModelError, match="binary.json: cannot read stability model file: not UTF-8"):
        Perception(PerceptionConfig(stability_model_path=str(tmp_path / "binary.json")))
    from spot_vapor.config import ConfigError
    assert issubclass(StabilityModelError, ConfigError)     # the CLI's error: line and exit 2, not a traceback


# ---------------------------------------------------------------- in the simulator (real components)

def test_stability_is_higher_turning_in_vines_than_on_bare_ground():
    pytest.importorskip("spot_vapor.sim.vegetation")
    from spot_vapor.collection.stability_fit import drive_and_record

    model = load_stability_model()            # the shipped model, as deployment uses it
    walk_then_turn = ((0.4, 0.0, 0.0, 1.5), (0.3, 0.0, 0.6, 3.0))
    norms = {}
    for world in ("test-bare", "test-vine"):
        rows = drive_and_record(world, walk_then_turn, seed=0)
        assert rows.shape == (45, 13) and np.isfinite(rows).all()
        sp = stability_series(model, rows, window=CFG.stability_window)
        norms[world] = float(np.sqrt((sp[-25:] ** 2).sum(axis=1)).mean())
    assert norms["test-vine"] > 3.0 * norms["test-bare"], norms


def test_a_tree_ahead_in_the_simulator_shows_in_every_map():
    pytest.importorskip("spot_vapor.sim.vegetation")
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.sim.world import load_world, resolve_world

    world = load_world(resolve_world("test-tree-ahead"))       # one tree, radius 0.25 m, 2 m straight ahead
    perception = Perception(CFG)
    perception.reset((world.goal.x, world.goal.y), (world.start.x, world.start.y))
    with SimBackend(world, seed=0) as backend:
        backend.stand()
        backend.sleep(0.2)
        obs = perception.observe(backend.read_state(), backend.read_scan())
    c = N // 2
    trunk = (slice(c + 6, c + 8), slice(c - 1, c + 1))          # x in [1.5, 2.0), y in [-0.25, 0.25)
    assert obs.intensity_valid
    assert obs.maps[0][trunk].max() > 60                           # dense, reflective: reads high
    assert obs.maps[1][trunk].max() > 40                           # taller than the LiDAR sees over: > 0.8 m
    assert np.nanmax(obs.mean_intensity[trunk]) > 0.75 * 255       # solid: above the eq.-11 vine band
    # Nothing between the robot and the tree, nothing behind: only ground returns (< 0.1 m with range noise).
    assert obs.maps[1][c + 2:c + 6, c - 2:c + 2].max() < 5
    assert obs.maps[1][c - 8:c - 2].max() < 5
    # The goal (6 m ahead) is off the map: the goal map falls straight ahead.
    goal = obs.maps[2]
    assert goal[N - 1, c - 1:c + 1].max() < goal[c, c] < goal[0, c]


def test_a_sweep_with_twice_the_azimuths_makes_the_same_intensity_map():
    """A real VLP-16 at 10 Hz fires 1800 times a revolution, the simulator that trained the critic 900: the eq.-4
    sums double, so perception scales them by the scan's azimuth step and the maps agree."""
    from spot_vapor.config import load_config
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.perception.costmaps import scan_cost_maps
    from spot_vapor.sim.world import load_world

    scaled, raw = {}, {}
    for count in (900, 1800):
        # a full scale no cell reaches, so that clipping at 100 does not hide the sums' ratio
        config = load_config(overrides={"sim.lidar.azimuth_count": count, "perception.intensity_full_scale": 1e8,
                                        "perception.intensity_map": "sum"})
        with SimBackend(load_world("test-bush"), config.sim, seed=0) as backend:
            backend.stand()
            backend.sleep(0.5)
            scan = backend.read_scan()
        assert scan.azimuth_step_deg == pytest.approx(360.0 / count)
        scaled[count] = scan_cost_maps(scan, config.perception).intensity
        raw[count] = compute_cost_maps(scan.points, config.perception).intensity
    assert raw[1800].sum() == pytest.approx(2 * raw[900].sum(), rel=0.1)   # unscaled: twice the firings, twice the sum
    assert scaled[1800].sum() == pytest.approx(scaled[900].sum(), rel=0.1)
    np.testing.assert_array_equal(scaled[900], raw[900])               # the simulator's own step is the reference


def test_bench_figures_name_the_machine_they_were_measured_on(capsys):
    """`spot-vapor bench` figures are only comparable on one kind of machine: each result says which."""
    import json

    from spot_vapor.cli import main

    assert main(["bench", "perception", "--quick"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["area"] == "perception" and result["cpu_count"] >= 1
    assert isinstance(result["cpu_model"], str) and result["cpu_model"] not in ("", "unknown")
    assert result["costmap_ms"] > 0
