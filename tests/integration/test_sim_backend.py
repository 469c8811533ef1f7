"""The sim backend keeps the HAL's promises: command expiry and limits, readings, power, determinism, drive --json."""

import json
import math

import numpy as np
import pytest

from spot_vapor.cli import main as cli_main
from spot_vapor.driver.base import Backend
from spot_vapor.driver.sim_backend import SimBackend
from spot_vapor.core.types import BackendError, Scan
from spot_vapor.config.sim import SimConfig
from spot_vapor.sim.world import load_world

from support.sim import fast_config, hold, mean_current


@pytest.fixture
def bare_robot():
    with SimBackend(load_world("test-bare"), fast_config(), seed=0) as backend:
        backend.stand()
        yield backend


def test_backend_satisfies_the_protocol(bare_robot):
    assert isinstance(bare_robot, Backend)


def test_a_command_stops_acting_when_its_duration_expires(bare_robot):
    x0 = bare_robot.read_state().x
    bare_robot.send_velocity(0.8, 0.0, 0.0, 1.0)
    bare_robot.sleep(1.0)
    moving = bare_robot.read_state()
    assert moving.vx > 0.3
    bare_robot.sleep(2.0)                      # nothing re-sent: the robot must have stopped by itself
    stopped = bare_robot.read_state()
    assert abs(stopped.vx) < 0.05
    bare_robot.sleep(1.0)
    assert abs(bare_robot.read_state().x - stopped.x) < 0.03
    assert stopped.x - x0 < 0.8 * 1.0 + 0.5    # no more than the commanded second plus braking


def test_a_new_command_replaces_the_old_one(bare_robot):
    bare_robot.send_velocity(0.8, 0.0, 0.0, 3.0)
    bare_robot.sleep(1.0)
    bare_robot.send_velocity(0.0, 0.0, 0.0, 3.0)
    bare_robot.sleep(1.5)
    assert abs(bare_robot.read_state().vx) < 0.05


def test_a_too_long_command_is_rejected(bare_robot):
    limit = bare_robot.config.locomotion.max_command_duration_s
    with pytest.raises(BackendError, match="exceeds the maximum"):
        bare_robot.send_velocity(0.5, 0.0, 0.0, limit + 0.1)


def test_commands_need_a_standing_robot():
    with SimBackend(load_world("test-bare"), fast_config()) as backend:
        with pytest.raises(BackendError, match="stand"):
            backend.send_velocity(0.5, 0.0, 0.0, 0.5)


def test_velocity_is_limited_by_the_config(bare_robot):
    bare_robot.send_velocity(5.0, 0.0, 0.0, 3.0)
    bare_robot.sleep(2.5)
    assert bare_robot.read_state().vx < bare_robot.config.locomotion.max_vx + 0.15


def test_state_readings_are_complete_and_real(bare_robot):
    st = bare_robot.read_state()
    assert st.joint_position.shape == st.joint_velocity.shape == st.joint_load.shape == (12,)
    assert st.foot_contact.dtype == bool and st.foot_contact.all()       # standing: four feet down
    foot_force = st.extras["foot_force"]
    assert foot_force.shape == (4,)
    assert abs(foot_force.sum() - 32.5 * 9.81) < 0.15 * 32.5 * 9.81     # the legs carry the body
    assert st.is_finite() and st.powered and not st.estopped
    assert st.extras["collisions_total"] == {}
    bare_robot.send_velocity(0.8, 0.0, 0.0, 1.0)
    contacts, loads = [], []
    for _ in range(20):
        bare_robot.sleep(0.05)
        s = bare_robot.read_state()
        contacts.append(s.foot_contact.copy())
        loads.append(s.joint_load.copy())
    contacts = np.array(contacts)
    assert (contacts.sum(axis=1) < 4).any()                               # feet lift: it trots
    assert np.std(np.array(loads), axis=0).max() > 5.0                    # loads change with the gait


def test_scans_arrive_at_the_lidar_rate_in_the_body_frame(bare_robot):
    pytest.importorskip("spot_vapor.sim.lidar")
    first = bare_robot.read_scan()
    bare_robot.sleep(0.35)
    scan = bare_robot.read_scan()
    assert isinstance(scan, Scan) and scan is not first
    assert bare_robot.now() - 0.1 - 1e-6 <= scan.time_s <= bare_robot.now()
    ground = scan.points[scan.points[:, 2] < -0.3]
    assert len(ground) > 0
    # The ground is flat and the body level at its stand height: ground points lie at about -height.
    assert abs(np.median(ground[:, 2]) + bare_robot.config.drive.stand_height_m) < 0.05


def test_standing_and_walking_currents_are_in_their_calibrated_ranges():
    standing = hold("test-bare", (0.0, 0.0, 0.0), 3.0)
    assert 4.0 <= mean_current(standing) <= 5.0
    for speed in (0.5, 1.0):
        walking = hold("test-bare", (speed, 0.0, 0.0), 5.0)
        assert 6.5 <= mean_current(walking) <= 7.5, speed


def _trajectory(seed):
    with SimBackend(load_world("test-grass"), SimConfig(), seed=seed) as backend:
        backend.stand()
        poses, joints, scans = [], [], []
        for k in range(20):
            backend.send_velocity(0.8, 0.0, 0.3 if k > 10 else 0.0, 0.5)
            backend.sleep(0.1)
            st = backend.read_state()
            poses.append((st.x, st.y, st.yaw, st.battery_current_a))
            joints.append(st.joint_load)
            scan = backend.read_scan()
            scans.append(scan.points.copy() if scan is not None else None)
    return np.array(poses), np.array(joints), scans


def test_the_same_seed_gives_identical_trajectories():
    a, b = _trajectory(3), _trajectory(3)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    for sa, sb in zip(a[2], b[2]):
        assert (sa is None and sb is None) or np.array_equal(sa, sb)


def test_drive_json_prints_the_summary_keys(capsys):
    code = cli_main(["drive", "--backend", "sim", "--world", "test-tree-ahead", "--velocity", "1", "0", "0",
                     "--duration", "3", "--seed", "1", "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("final_pose", "distance_m", "mean_current_a", "peak_current_a", "collisions", "entrapped",
                "joint_load_std"):
        assert key in summary
    assert set(summary["final_pose"]) == {"x", "y", "yaw"}
    assert summary["collisions"].get("tree", 0) >= 1
    assert summary["entrapped"] in (True, False)


def test_drive_rejects_a_bad_world(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: spot-vapor-world/1\nname: x\n")
    code = cli_main(["drive", "--world", str(bad), "--velocity", "1", "0", "0", "--duration", "1"])
    assert code != 0
    assert str(bad) in capsys.readouterr().err


def test_jerky_commands_draw_more_current_than_steady_ones():
    def mean_current_of(commands):
        with SimBackend(load_world("test-bare"), fast_config(), seed=0) as backend:
            backend.stand()
            currents = []
            for vx in commands:
                backend.send_velocity(vx, 0.0, 0.0, 0.5)
                backend.sleep(0.1)
                currents.append(backend.read_state().battery_current_a)
        return float(np.mean(currents[10:]))

    steady = mean_current_of([0.5] * 50)
    jerky = mean_current_of([1.0 if (k // 5) % 2 == 0 else 0.0 for k in range(50)])   # same 0.5 m/s mean
    assert jerky > steady + 0.5
