"""The geofence: the site's boundary is solid to the planner (V_a and the route), on the memory's grid and off it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spot_vapor.config import Config, ConfigError, from_dict
from spot_vapor.control.window import Planner
from spot_vapor.config.perception import MemoryConfig, RobotBoxConfig
from spot_vapor.perception.geofence import GEOFENCE_FORMAT, Geofence, load_geofence
from spot_vapor.perception.memory import TerrainMemory
from spot_vapor.perception.observation import Observation

BETA, N = 0.25, 40
SQUARE = np.array([[-2.0, -3.0], [12.0, -3.0], [12.0, 3.0], [-2.0, 3.0]])


def test_points_inside_and_outside_a_polygon_either_way_round():
    for polygon in (SQUARE, SQUARE[::-1]):
        fence = Geofence(polygon)
        assert fence.inside(0.0, 0.0) and fence.inside(11.9, 2.9)
        assert not fence.inside(12.1, 0.0) and not fence.inside(0.0, -3.1) and not fence.inside(-50.0, 0.0)
    l_shape = Geofence(np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 4], [0, 4]], float))
    assert l_shape.inside(0.5, 3.5) and l_shape.inside(3.5, 0.5) and not l_shape.inside(3.0, 3.0)
    assert Geofence(SQUARE).area_m2 == pytest.approx(14 * 6)


def test_a_fence_carried_into_odom_follows_the_start_pose():
    fence = Geofence(SQUARE).transformed((5.0, 1.0, math.pi / 2), "odom")    # start at (5, 1) facing +y
    assert fence.inside(5.0, 1.0 + 11.5) and not fence.inside(5.0, 1.0 - 2.5)
    assert fence.inside(5.0 + 2.5, 1.0) and not fence.inside(5.0 + 3.5, 1.0)


def test_outside_the_fence_is_solid_in_the_memory_on_and_off_its_grid():
    memory = TerrainMemory(MemoryConfig(), RobotBoxConfig(), -0.5, BETA)
    memory.reset((0.0, 0.0), (10.0, 0.0), Geofence(SQUARE))
    j, i, _ = memory.frame.index(np.array([5.0, 5.0]), np.array([0.0, 4.0]))
    assert not memory.solid[j[0], i[0]] and memory.solid[j[1], i[1]]
    # Facing +y at (5, 1.5): the fence (y = 3) is 1.5 m ahead; far beyond the memory's box it is still solid.
    grid = memory.solid_in_body(5.0, 1.5, math.pi / 2, N, BETA)
    rows_ahead = np.flatnonzero(grid[:, N // 2])
    ahead_m = (rows_ahead - N / 2 + 0.5) * BETA
    assert ahead_m[ahead_m > 0].min() == pytest.approx(1.5, abs=BETA)
    assert ahead_m[ahead_m < 0].max() == pytest.approx(-4.5, abs=BETA)       # the far edge, behind
    far = memory.solid_in_body(5.0, 500.0, 0.0, N, BETA)
    assert far.all()


def test_admissible_velocities_stop_short_of_the_fence():
    planner = Planner(from_dict(Config, {}).control, BETA)
    fence = Geofence(SQUARE)
    base = dict(maps=np.zeros((3, N, N), np.float32), mean_intensity=np.full((N, N), np.nan, np.float32),
                stability=np.zeros(2, np.float32), goal_body=np.array([5.0, 0.0]), velocity=np.zeros(3),
                time_s=1.0, intensity_valid=True)
    near_edge = Observation(**base, remembered_solid=fence.outside_in_body(11.2, 0.0, 0.0, N, BETA))
    ahead, back = np.array([0.7, 0.0, 0.0]), np.array([-0.3, 0.0, 0.0])
    assert not planner.is_admissible(near_edge, ahead) and planner.is_admissible(near_edge, back)
    middle = Observation(**base, remembered_solid=fence.outside_in_body(5.0, 0.0, 0.0, N, BETA))
    assert planner.is_admissible(middle, ahead)


def write(tmp_path, text):
    path = tmp_path / "fence.yaml"
    path.write_text(text)
    return path


def test_a_geofence_file_is_read_and_checked(tmp_path):
    fence = load_geofence(write(tmp_path, f"format: {GEOFENCE_FORMAT}\nframe: start\n"
                                          "polygon: [[-2, -5], [30, -5], [30, 5], [-2, 5]]\n"))
    assert fence.frame == "start" and fence.polygon.shape == (4, 2)
    bad = {
        "format: other\npolygon: [[0, 0], [1, 0], [0, 1]]\n": "format",
        f"format: {GEOFENCE_FORMAT}\npolygon: [[0, 0], [1, 0]]\n": "polygon",
        f"format: {GEOFENCE_FORMAT}\npolygon: [[-1, -1], [5, -1], [5, .nan]]\n": "polygon[2]",
        f"format: {GEOFENCE_FORMAT}\npolygon: [[1, 1], [5, 1], [5, 5], [1, 5]]\n": "start pose",
        f"format: {GEOFENCE_FORMAT}\nframe: world\npolygon: [[-1, -1], [5, -1], [5, 5]]\n": "frame",
        f"format: {GEOFENCE_FORMAT}\npolgon: []\n": "polgon",
    }
    for text, named in bad.items():
        with pytest.raises(ConfigError, match="fence.yaml") as info:
            load_geofence(write(tmp_path, text))
        assert named in str(info.value)
    (tmp_path / "binary.yaml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="binary.yaml"):
        load_geofence(tmp_path / "binary.yaml")
