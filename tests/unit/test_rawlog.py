"""Raw driving logs: round trip, truncated tail kept with a warning, corruption named, backend-agnostic fields."""

import math
import warnings

import numpy as np
import pytest

from spot_vapor.core.types import RobotState, Scan
from spot_vapor.datasets.rawlog import (LogTick, RawLogError, RawLogTruncatedWarning, RawLogWriter, is_complete,
                                        read_rawlog, tick_from_scan)
from spot_vapor.config.perception import PerceptionConfig

N = 8
PERCEPTION = {"map_size": N, "cell_size_m": 0.25}


def _state(i, solid=None):
    return RobotState(time_s=0.1 * i, x=0.05 * i, y=-0.01 * i, yaw=0.001 * i, vx=0.5, vy=0.0, wz=0.1,
                      joint_position=np.full(12, 0.1 * i), joint_velocity=np.zeros(12), joint_load=np.ones(12),
                      foot_contact=np.array([1, 0, 1, 0], bool), battery_current_a=5.0 + i, battery_voltage_v=58.0,
                      solid_contact=solid)


def _write(path, ticks=25, footer=True, source="sim", extras=None, **kw):
    w = RawLogWriter(path, source=source, config={"seed": 3}, perception=PERCEPTION, world="w-1",
                     extras=extras, solid_contact_reported=(source == "sim"), **kw)
    for i in range(ticks):
        imap = np.full((N, N), float(i), np.float32)
        w.append(LogTick(state=_state(i, "tree" if i == 7 else None), command=(0.4, 0.0, 0.1) if i % 2 else None,
                         intensity_map=imap, height_map=imap * 2, scan_time_s=0.1 * i,
                         extras={"foot_force": np.arange(4.0)} if extras else {}))
    if footer:
        w.close({"reason": "done"})
    else:
        w.abandon()
    return w


def test_round_trip_keeps_every_field(tmp_path):
    path = tmp_path / "run.vlog"
    _write(path, extras={"foot_force": ("<f4", (4,))})
    log = read_rawlog(path)
    assert log.complete and not log.truncated and len(log) == 25
    assert log.header["format"] == "spot-vapor-rawlog/1" and log.header["source"] == "sim"
    assert log.header["config"] == {"seed": 3} and log.header["world"] == "w-1"
    assert log.footer["ticks"] == 25 and log.footer["reason"] == "done"
    t = log.ticks
    np.testing.assert_allclose(t["time_s"], 0.1 * np.arange(25))
    assert np.isnan(t["cmd"][0]).all() and np.allclose(t["cmd"][1], [0.4, 0.0, 0.1])  # unknown command -> NaN
    assert t["intensity_map"].dtype == np.float16 and t["height_map"][3].max() == 6.0
    s = log.state(7)
    assert s.solid_contact == "tree" and log.state(6).solid_contact is None
    assert s.battery_current_a == pytest.approx(12.0) and s.joint_position.shape == (12,)
    np.testing.assert_array_equal(s.extras["foot_force"], np.arange(4.0))
    assert log.solid_contact.sum() == 1


def test_real_source_without_extras_reports_no_contacts(tmp_path):
    path = tmp_path / "real.vlog"
    _write(path, source="real")
    log = read_rawlog(path)
    assert log.header["source"] == "real" and not log.solid_contact.any()
    assert not any(name.startswith("extra.") for name in log.ticks.dtype.names)


def test_truncated_log_keeps_complete_records_and_warns(tmp_path):
    path = tmp_path / "cut.vlog"
    _write(path, ticks=10, footer=False)
    data = path.read_bytes()
    path.write_bytes(data[:-7])          # the writer died in the middle of the last tick record
    with pytest.warns(RawLogTruncatedWarning, match="cut.vlog"):
        log = read_rawlog(path)
    assert log.truncated and not log.complete and len(log) == 9
    np.testing.assert_allclose(log.ticks["time_s"], 0.1 * np.arange(9))
    assert not is_complete(path)


def test_corrupt_record_is_a_clear_error_naming_the_file(tmp_path):
    path = tmp_path / "bad.vlog"
    _write(path, ticks=10)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF        # flip one byte inside a tick record
    path.write_bytes(bytes(data))
    with pytest.raises(RawLogError, match=r"bad\.vlog.*(CRC mismatch|bad record marker)"):
        read_rawlog(path)
    assert not is_complete(path)


def test_corrupt_or_foreign_header_is_a_clear_error(tmp_path):
    path = tmp_path / "foreign.vlog"
    path.write_bytes(b"hello, this is not a log at all, but long enough")
    with pytest.raises(RawLogError, match="foreign.vlog.*record 0"):
        read_rawlog(path)
    empty = tmp_path / "empty.vlog"
    empty.write_bytes(b"")
    with pytest.raises(RawLogError, match="empty.vlog.*header"):
        read_rawlog(empty)


def test_flush_about_once_per_second_of_log_time(tmp_path):
    path = tmp_path / "live.vlog"
    w = RawLogWriter(path, source="real", config={}, perception=PERCEPTION, flush_interval_s=1.0)
    for i in range(25):                  # 2.4 s at 10 Hz, writer still open (as if the process died now)
        w.append(LogTick(state=_state(i)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RawLogTruncatedWarning)
        on_disk = read_rawlog(path)
    assert 20 <= len(on_disk) <= 25      # at most ~1 s (10 ticks) not yet on disk
    w.close()
    assert len(read_rawlog(path)) == 25


def test_maps_come_from_perception(tmp_path):
    cfg = PerceptionConfig(map_size=N)
    pts = np.array([[0.9, 0.1, 0.3, 200.0], [0.95, 0.15, 0.5, 100.0]], np.float32)
    tick = tick_from_scan(_state(0), (0.1, 0, 0), Scan(points=pts, time_s=0.0), cfg)
    from spot_vapor.perception.costmaps import compute_cost_maps
    expected = compute_cost_maps(pts, cfg)
    np.testing.assert_array_equal(tick.intensity_map, expected.intensity)
    np.testing.assert_array_equal(tick.height_map, expected.height)
    assert tick.scan_time_s == 0.0 and tick_from_scan(_state(0), None, None, cfg).intensity_map is None
    assert math.isnan(tick_from_scan(_state(0), None, None, cfg).scan_time_s)
