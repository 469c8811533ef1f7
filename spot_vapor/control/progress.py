"""Stuck detection shared by the loop's recovery and the data-collection drivers (wanderer, operator).

Stuck: over the last ``window_s`` the body moved (or, when only turning was asked for, turned) less than
``fraction`` of what the commands asked for. Judged on odometry displacement, not on instantaneous speed: a robot
caught in vines or pressed into a bush jitters at 0.1-0.5 m/s while going nowhere. The entrapment outcome
(outcome.EntrapmentDetector) is judged on net motion too, against the commands' dead reckoning, over 2 s at 10 %.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

LINEAR_MIN_M_S = 0.1     # below this mean commanded speed the command counts as a turn in place ...
ANGULAR_MIN_RAD_S = 0.2  # ... and a turn this slow counts as standing still


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class StuckDetector:
    """``update(x, y, yaw, command) -> bool`` once per tick of ``dt_s``; ``reset()`` forgets the history (after a
    recovery manoeuvre). Poses in odom (m, rad); command (vx, vy, wz) in m/s and rad/s."""

    def __init__(self, window_s: float, fraction: float, dt_s: float):
        self.window_s, self.fraction, self.dt = float(window_s), float(fraction), float(dt_s)
        self._history: deque = deque(maxlen=max(2, int(round(window_s / dt_s)) + 1))

    def reset(self) -> None:
        self._history.clear()

    def update(self, x: float, y: float, yaw: float, command) -> bool:
        vx, vy, wz = (float(v) for v in command)
        self._history.append((x, y, yaw, math.hypot(vx, vy), abs(wz)))
        if len(self._history) < self._history.maxlen:
            return False
        x0, y0, yaw0 = self._history[0][:3]
        lin = float(np.mean([h[3] for h in self._history]))
        ang = float(np.mean([h[4] for h in self._history]))
        window = (len(self._history) - 1) * self.dt
        moved = math.hypot(x - x0, y - y0)
        turned = abs(wrap_angle(yaw - yaw0))
        lin_stuck = lin > LINEAR_MIN_M_S and moved < self.fraction * lin * window
        ang_stuck = lin <= LINEAR_MIN_M_S and ang > ANGULAR_MIN_RAD_S and turned < self.fraction * ang * window
        return lin_stuck or ang_stuck
