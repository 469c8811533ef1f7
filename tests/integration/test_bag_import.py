"""`spot-vapor import-bag`: bags of a short `spot-vapor collect` run, written with rosbags in each format (ROS 1,
ROS 2 sqlite3, ROS 2 MCAP), import into raw logs with the original log's records and maps; `dataset` and `train`
take them; cut bags, missing topics, a failed import, clouds without intensity."""

import json
import math
import shutil

import numpy as np
import pytest
from support.rosbag_writer import MOUNT_Z_M, Drive, write_bag

from spot_vapor.cli import main
from spot_vapor.config import load_config
from spot_vapor.collection.collect import collect, run_path
from spot_vapor.datasets.rawlog import read_rawlog

MINUTES = 0.04      # 2.4 sim s, 24 ticks
# Short episodes, so that 2.4 s of driving holds goals; a tiny network, so that one update is quick.
TINY = """learning:
  batch_size: 8
  network: {head_hidden: [16, 16], proprio_hidden: [8, 8], action_hidden: [8, 8]}
  train: {checkpoint_every: 1, log_every: 1}
  dataset: {goal_min_m: 0.1, goal_max_m: 10.0, episodes_per_run: 4, ticks_per_transition: 2}
"""
# How each style's bag is imported: spot_ros2 carries no tf (the mount is a flag), the namespaced robot's cloud
# has another name.
FORMATS = {
    "ros1": ("spot_ros", "ros1", []),
    "sqlite3": ("spot_ros2", "sqlite3", ["--lidar-mount", "0", "0", str(MOUNT_Z_M), "0", "0", "0"]),
    "mcap": ("spot_ros2_namespaced", "mcap", ["--topic", "cloud=/lidar/points"]),
}


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    """A collect run's log, and the drive as its simulator showed it: the log's states and commands, and every
    scan the collector read."""
    from spot_vapor.driver.sim_backend import SimBackend

    scans = []
    read_scan = SimBackend.read_scan

    def spy(self):
        scan = read_scan(self)
        if scan is not None and not (scans and scans[-1].time_s == scan.time_s):
            scans.append(scan)
        return scan

    out = tmp_path_factory.mktemp("collect")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(SimBackend, "read_scan", spy)
        collect(out, 1, MINUTES, 7, load_config(), progress=None)
    log = read_rawlog(run_path(out, 0))
    commands = [tuple(float(v) for v in c) for c in log.ticks["cmd"]]
    return log, Drive(states=list(log.states()), commands=commands, scans=scans)


@pytest.fixture(scope="module")
def bags(drive, tmp_path_factory):
    root = tmp_path_factory.mktemp("bags")
    _, run = drive
    return {name: write_bag(root / (f"{name}.bag" if storage == "ros1" else name), run, style, storage)
            for name, (style, storage, _) in FORMATS.items()}


def _import(bag, out, flags=()):
    from spot_vapor.datasets.bag_import import log_name

    code = main(["import-bag", str(bag), "--out", str(out), *flags])
    return code, read_rawlog(out / log_name(bag)) if code == 0 else None


FLOAT16_PRECISION = 0.03    # docs/data.md: a map stored as float16 is at most this far from its float32 map


def assert_equal_to_float16_precision(a, b):
    """Maps equal as float16 maps are: moving the points into the sensor frame and back can change a z by a float32
    ulp, which tips a height's rounding to float16 now and then (by far less than this)."""
    diff = np.abs(np.asarray(a, np.float32) - np.asarray(b, np.float32))
    assert diff.max() <= FLOAT16_PRECISION, diff.max()


def _same_ticks(imported, original):
    """The original's ticks at the imported ticks' times (every imported tick has one)."""
    t = original.ticks["time_s"]
    at = np.searchsorted(t, imported.ticks["time_s"] - 1e-6)
    np.testing.assert_allclose(t[at], imported.ticks["time_s"], atol=1e-9)
    return original.ticks[at]


@pytest.mark.parametrize("name", FORMATS)
def test_a_bag_of_simulated_driving_imports_with_the_logs_maps_builds_a_dataset_and_trains(name, drive, bags,
                                                                                           tmp_path, capsys):
    original, _ = drive
    _, _, flags = FORMATS[name]
    code, log = _import(bags[name], tmp_path / "logs", flags)
    assert code == 0, capsys.readouterr().err
    summary = json.loads(capsys.readouterr().out)
    assert summary["logs"][0]["ticks"] == len(original) and summary["logs"][0]["cut"] is None
    assert log.complete and log.header["source"] == "real" and log.header["info"]["bag_cut"] is None
    a, b = log.ticks, original.ticks
    # What a recording holds: the state, the command, the maps of the latest scan, to float16 precision.
    np.testing.assert_allclose(a["time_s"], b["time_s"], atol=1e-9)
    np.testing.assert_array_equal(a["scan_time_s"], b["scan_time_s"])
    assert np.isfinite(a["scan_time_s"]).sum() >= len(a) - 1
    assert_equal_to_float16_precision(a["intensity_map"], b["intensity_map"])
    assert_equal_to_float16_precision(a["height_map"], b["height_map"])
    np.testing.assert_array_equal(a["intensity_valid"], b["intensity_valid"])
    np.testing.assert_allclose(a["pose"], b["pose"], atol=1e-9)
    np.testing.assert_allclose(a["vel"], b["vel"], atol=1e-5)
    for field in ("cmd", "joint_position", "joint_velocity", "joint_load", "battery_current_a",
                  "battery_voltage_v"):
        np.testing.assert_array_equal(a[field], b[field], err_msg=field)
    assert a["intensity_map"].max() > 0 and a["height_map"].max() > 0

    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    assert main(["dataset", "--logs", str(tmp_path / "logs"), "--out", str(tmp_path / "ds.npz"),
                 "--config", str(config)]) == 0
    from spot_vapor.datasets.dataset import OfflineDataset

    dataset = OfflineDataset.load(tmp_path / "ds.npz")
    assert len(dataset) > 0
    assert_equal_to_float16_precision(dataset.arrays["intensity"], b["intensity_map"])
    assert_equal_to_float16_precision(dataset.arrays["height"], b["height_map"])
    assert main(["train", "--dataset", str(tmp_path / "ds.npz"), "--algo", "cql-sac", "--out", str(tmp_path / "run"),
                 "--updates", "1", "--threads", "1", "--config", str(config), "--no-progress"]) == 0
    assert (tmp_path / "run" / "model.pt").stat().st_size > 0


def _cut(bag, tmp_path, name):
    """What a killed recorder leaves: a ROS 1 bag or an MCAP file ending mid-chunk (no index, no summary); a ROS 2
    folder without metadata.yaml."""
    if name == "ros1":
        cut = tmp_path / "cut.bag"
        data = bag.read_bytes()
        cut.write_bytes(data[: int(len(data) * 0.6)])
    else:
        cut = tmp_path / "cut"
        shutil.copytree(bag, cut)
        (cut / "metadata.yaml").unlink()
        for storage in cut.glob("*.mcap"):
            data = storage.read_bytes()
            storage.write_bytes(data[: int(len(data) * 0.6)])
    return cut


@pytest.mark.parametrize("name", FORMATS)
def test_a_cut_bag_imports_what_is_complete_and_says_so(name, drive, bags, tmp_path, capsys):
    original, _ = drive
    _, _, flags = FORMATS[name]
    code, log = _import(_cut(bags[name], tmp_path, name), tmp_path / "logs", flags)
    err = capsys.readouterr().err
    assert code == 0, err
    assert "the bag is cut" in err
    assert log.complete and log.header["info"]["bag_cut"] and log.footer["reason"] == "bag cut"
    assert 0 < len(log) <= len(original)
    if name != "sqlite3":           # sqlite3 keeps every row: only its metadata is missing
        assert len(log) < len(original)
    same = _same_ticks(log, original)
    assert_equal_to_float16_precision(log.ticks["intensity_map"], same["intensity_map"])
    assert_equal_to_float16_precision(log.ticks["height_map"], same["height_map"])


def test_a_missing_topic_is_an_error_listing_the_bags_topics_and_nothing_is_written(bags, tmp_path, capsys):
    out = tmp_path / "logs"
    code, _ = _import(bags["sqlite3"], out, ["--topic", "cloud=/points"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"error: {bags['sqlite3']}: --topic cloud: no topic /points")
    assert "The bag's topics: " in err and "/velodyne_points (sensor_msgs/msg/PointCloud2, " in err
    # the spot_ros2 bag has no tf: without --lidar-mount its clouds cannot reach the body frame
    code, _ = _import(bags["sqlite3"], out)
    err = capsys.readouterr().err
    assert code == 2 and "--lidar-mount" in err and "'velodyne'" in err
    assert not out.exists() or not list(out.iterdir())
    assert main(["import-bag", str(bags["sqlite3"]), "--out", str(out), "--topic", "lidar=/x"]) == 2
    assert "error: --topic: lidar=/x: unknown role 'lidar'" in capsys.readouterr().err


def test_an_import_that_fails_midway_leaves_no_log_behind(drive, tmp_path, monkeypatch, capsys):
    from spot_vapor.datasets import ros_messages

    _, run = drive
    bag = write_bag(tmp_path / "bad.bag", Drive(run.states[:8], run.commands[:8], run.scans[:8]), "spot_ros")
    decoded = []
    cloud_points = ros_messages.cloud_points

    def fourth_cloud_is_bad(msg):
        decoded.append(msg)
        if len(decoded) == 4:
            raise ValueError("the point cloud has no z field (fields: x, y)")
        return cloud_points(msg)

    monkeypatch.setattr(ros_messages, "cloud_points", fourth_cloud_is_bad)
    out = tmp_path / "logs"
    assert main(["import-bag", str(bag), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    last = err.splitlines()[-1]
    assert last.startswith(f"error: {bag}: /velodyne_points at ") and "the point cloud has no z field" in last
    assert list(out.iterdir()) == []          # neither the log nor its temp file


def test_a_cloud_without_intensity_gives_nan_intensity_and_the_warning(drive, tmp_path):
    from spot_vapor.datasets.bag_import import ImportOptions, import_bags
    from spot_vapor.perception.costmaps import IntensityMissingWarning

    _, run = drive
    short = Drive(states=run.states[:8], commands=run.commands[:8], scans=run.scans[:8])
    bag = write_bag(tmp_path / "dark.bag", short, "spot_ros", intensity=False)
    with pytest.warns(IntensityMissingWarning):
        import_bags([bag], tmp_path / "logs", load_config(), ImportOptions())
    ticks = read_rawlog(tmp_path / "logs" / "dark.vlog").ticks
    with_maps = np.isfinite(ticks["scan_time_s"])
    assert with_maps.sum() >= 7
    assert not ticks["intensity_valid"][with_maps].any() and ticks["intensity_map"].max() == 0
    assert ticks["height_map"][with_maps].max() > 0


def test_joint_names_in_the_sdks_and_spot_ross_forms_give_the_sdk_order():
    from spot_vapor.datasets.ros_messages import joint_order, sdk_joint_name

    assert sdk_joint_name("fl.hx") == "fl.hx" and sdk_joint_name("rear_right_knee") == "hr.kn"
    assert sdk_joint_name("spot/front_left_hip_y") == "fl.hy" and sdk_joint_name("/opal/hl.kn") == "hl.kn"
    assert sdk_joint_name("arm_sh0") is None
    where, absent = joint_order(["arm_sh0", "rear_right_knee", "front_left_hip_x"])
    assert where[0] == 2 and where[11] == 1 and len(absent) == 10 and "fl.hy" in absent


def test_the_transform_tree_chains_static_and_dynamic_transforms():
    from spot_vapor.datasets.bag_import import TransformTree
    from spot_vapor.datasets.ros_messages import euler_pose_matrix

    tree = TransformTree()
    # the LiDAR 0.3 m ahead of the body centre, turned 90 degrees to the left, on a mast 0.1 m high
    tree.add([("body", "mast", 0, euler_pose_matrix(0.3, 0, 0.1, 0, 0, 0)),
              ("mast", "velodyne", 0, euler_pose_matrix(0, 0, 0, 0, 0, math.pi / 2))], static=True)
    tree.add([("odom", "body", 10, euler_pose_matrix(1, 0, 0, 0, 0, 0)),
              ("odom", "body", 20, euler_pose_matrix(2, 0, 0, 0, 0, 0))], static=False)
    point = np.array([1.0, 0.0, 0.0, 1.0])          # 1 m along the sensor's x: to the body's left
    np.testing.assert_allclose(tree.lookup("body", "velodyne", 0) @ point, [0.3, 1.0, 0.1, 1.0], atol=1e-12)
    np.testing.assert_allclose(tree.lookup("velodyne", "body", 0) @ [0.3, 1.0, 0.1, 1.0], point, atol=1e-12)
    assert tree.lookup("odom", "body", 15)[0, 3] == 1 and tree.lookup("odom", "body", 25)[0, 3] == 2
    assert tree.lookup("body", "camera", 0) is None
