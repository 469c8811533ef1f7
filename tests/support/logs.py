"""Synthetic raw logs written through the real RawLogWriter: a smooth S-curve at 0.5 m/s, maps that vary by tick."""

import math

import numpy as np

from spot_vapor.config import load_config, to_dict
from spot_vapor.core.types import RobotState
from spot_vapor.datasets.rawlog import LogTick, RawLogWriter

N = 16
PERCEPTION = {**to_dict(load_config().perception), "map_size": N}     # the logs' map parameters
SPEED = 0.5     # m/s along a gentle curve
HZ = 10.0


def pose(i):
    """A smooth S-curve: 0.05 m per tick, heading oscillating by +-0.3 rad."""
    s = i * SPEED / HZ
    return s, 1.5 * math.sin(s / 5.0), math.atan(0.3 * math.cos(s / 5.0))


def write_log(path, ticks=600, contact=(), source="sim", commands=True, footer=True, perception=None):
    rng = np.random.default_rng(len(str(path)))
    w = RawLogWriter(path, source=source, config={}, perception=PERCEPTION if perception is None else perception,
                     world="synthetic",
                     solid_contact_reported=(source == "sim"))
    for i in range(ticks):
        x, y, yaw = pose(i)
        state = RobotState(time_s=i / HZ, x=x, y=y, yaw=yaw, vx=SPEED, vy=0.0, wz=0.0,
                           joint_position=rng.normal(0, 0.1, 12), joint_velocity=np.zeros(12),
                           joint_load=rng.normal(0, 5, 12), foot_contact=np.ones(4, bool),
                           battery_current_a=6.0 + (i % 7), battery_voltage_v=58.0,
                           solid_contact="tree" if i in contact else None)
        imap = np.full((N, N), float(i % 50) / 5, np.float32)
        w.append(LogTick(state=state, command=(0.35, -0.25, 0.7) if commands else None, intensity_map=imap,
                         height_map=imap / 2, scan_time_s=i / HZ if i > 0 else math.nan))
    if footer:
        w.close()
    else:
        w.abandon()
