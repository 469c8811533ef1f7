"""Trial bookkeeping shared by `spot-vapor drive`, the control loop and the evaluation: entrapment and path metrics."""

from __future__ import annotations

import math

import numpy as np

from spot_vapor.control.progress import StuckDetector

# How a run can end (the control loop's and the evaluation's vocabulary).
OUTCOMES = ("reached", "collision", "entrapped", "timeout", "out_of_bounds", "error", "stopped")


class EntrapmentDetector:
    """Entrapped: over the last ``window_s`` the body moved less than ``fraction`` of the distance the commands asked
    for or, when only turning was asked for, turned less than ``fraction`` of the commanded angle. The rule of
    progress.StuckDetector (net displacement and net yaw from odometry, against the mean commanded speeds), here with
    the outcome's window and fraction, and latched: once entrapped, always entrapped.

    Judged on where the body got to, not on instantaneous speeds: a trotting body's velocity swings with every step,
    and a robot turning in vines jitters in yaw at well over 10 % of the command while it turns by a few per cent.

    ``update(command, pose)`` once per tick of ``dt_s``: ``command`` (vx, vy, wz) is the one that was held
    up to this tick (what was sent), ``pose`` the odom (x, y, yaw). A tick without a finite pose is skipped.
    """

    def __init__(self, window_s: float = 2.0, fraction: float = 0.1, dt_s: float = 0.1):
        self.window_s, self.fraction = float(window_s), float(fraction)
        self._stuck = StuckDetector(window_s, fraction, dt_s)
        self.entrapped = False

    def update(self, command: tuple[float, float, float], pose: tuple[float, float, float]) -> bool:
        if not self.entrapped and all(math.isfinite(float(v)) for v in pose):
            self.entrapped = self._stuck.update(*(float(v) for v in pose), command)
        return self.entrapped


def path_length(xy: np.ndarray) -> float:
    """Length (m) of a polyline given as (T, 2) positions."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))) if len(xy) > 1 else 0.0


def normalized_path_length(xy: np.ndarray, start: tuple[float, float], goal: tuple[float, float]) -> float:
    """Path length over the straight-line start-goal distance (the paper's normalised trajectory length)."""
    straight = math.hypot(goal[0] - start[0], goal[1] - start[1])
    return path_length(xy) / straight if straight > 0 else float("nan")
