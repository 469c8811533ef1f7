"""Trial bookkeeping shared by `spot-vapor drive`, the control loop, the Gymnasium environment and the evaluation:
how a trial ends (EndChecks), entrapment and path metrics."""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from spot_vapor.control.progress import ANGULAR_MIN_RAD_S, LINEAR_MIN_M_S

# How a run can end (the control loop's and the evaluation's vocabulary).
OUTCOMES = ("reached", "collision", "entrapped", "timeout", "out_of_bounds", "error", "stopped")


class EntrapmentDetector:
    """Entrapped: over the last ``window_s`` the body got less than ``fraction`` of the way the commands asked for.

    Judged on net motion, not on instantaneous speeds (a trotting body's velocity swings with every step; a robot
    turning in vines jitters in yaw at well over 10 % of the command while it turns by a few per cent). The way the
    commands asked for is their dead reckoning over the window: the commanded body velocities integrated along the
    heading the body actually had, as a displacement and a yaw change; the body's own are the net change of its
    odometry pose. A component whose commanded change is below ``LINEAR_MIN_M_S`` / ``ANGULAR_MIN_RAD_S`` times
    the window places no condition (turning in place is judged on yaw alone, a command that turned one way and
    then back asks for no net turn); with no component commanded nothing is judged. Entrapped when every
    commanded component fell short; latched: once entrapped, always entrapped.

    ``update(time_s, command, pose)`` once per tick: ``command`` (vx, vy, wz) is the one held since the previous
    tick (what was sent), ``pose`` the odom (x, y, yaw) now. A tick without a finite pose is skipped.
    """

    def __init__(self, window_s: float = 2.0, fraction: float = 0.1):
        self.window_s, self.fraction = float(window_s), float(fraction)
        self.entrapped = False
        # (t, x, y, unwrapped yaw, commanded x, y and yaw so far: the dead reckoning)
        self._history: deque = deque()

    def update(self, time_s: float, command: tuple[float, float, float], pose: tuple[float, float, float]) -> bool:
        t, (x, y, yaw) = float(time_s), (float(v) for v in pose)
        if self.entrapped or not all(math.isfinite(v) for v in (t, x, y, yaw)):
            return self.entrapped
        h = self._history
        if not h:
            h.append((t, x, y, yaw, 0.0, 0.0, 0.0))
            return False
        t0, _, _, yaw0, cx, cy, cyaw = h[-1]
        dt = t - t0
        if dt <= 0:
            return False
        vx, vy, wz = (float(v) for v in command)
        c, s = math.cos(yaw0), math.sin(yaw0)
        h.append((t, x, y, yaw0 + math.remainder(yaw - yaw0, 2 * math.pi),
                  cx + (c * vx - s * vy) * dt, cy + (s * vx + c * vy) * dt, cyaw + wz * dt))
        while len(h) > 2 and t - h[1][0] >= self.window_s - 1e-9:
            h.popleft()
        start, now = h[0], h[-1]
        window = now[0] - start[0]
        if window < self.window_s - 1e-9:
            return False
        asked = (math.hypot(now[4] - start[4], now[5] - start[5]), abs(now[6] - start[6]))
        got = (math.hypot(now[1] - start[1], now[2] - start[2]), abs(now[3] - start[3]))
        floors = (LINEAR_MIN_M_S * window, ANGULAR_MIN_RAD_S * window)
        commanded = [a >= f for a, f in zip(asked, floors)]
        short = [g < self.fraction * a for g, a in zip(got, asked)]
        self.entrapped = any(commanded) and all(s or not c for s, c in zip(short, commanded))
        return self.entrapped


class EndChecks:
    """What ends a trial, checked once per tick in this order: ``collision`` (the state reports contact with a solid;
    the real robot never does), ``out_of_bounds`` (``bounds`` given and the pose outside them), ``reached`` (within
    ``tolerance_m`` of the goal), ``entrapped`` (``entrapment``, an EntrapmentDetector; only updated while nothing
    before it fired), ``timeout`` (``limit_s`` of trial time gone). The control loop and the Gymnasium environment
    (spot_vapor/gym/env.py) both judge with it, so a trial and an episode end alike."""

    def __init__(self, tolerance_m: float, limit_s: float, bounds=None, entrapment: EntrapmentDetector | None = None):
        self.tolerance_m, self.limit_s, self.bounds = float(tolerance_m), float(limit_s), bounds
        self.entrapment = entrapment if entrapment is not None else EntrapmentDetector()

    def check(self, state, pose, goal_distance_m: float, command, elapsed_s: float) -> tuple[str, str] | None:
        """(outcome, message) when this tick ends the trial, else None. ``state``: the tick's RobotState;
        ``pose`` (x, y, yaw) in the frame of ``bounds``; ``goal_distance_m`` to the goal (NaN: unknown);
        ``command`` (vx, vy, wz) held since the previous tick; ``elapsed_s`` since the trial started."""
        if state.solid_contact is not None:
            return "collision", f"touched a {state.solid_contact}"
        if self.bounds is not None and state.is_finite() and not self.bounds.contains(pose[0], pose[1]):
            return "out_of_bounds", f"left the world bounds at ({pose[0]:.2f}, {pose[1]:.2f})"
        if goal_distance_m <= self.tolerance_m:
            return "reached", f"within {goal_distance_m:.2f} m of the goal"
        entrapment = self.entrapment
        if entrapment.update(state.time_s, tuple(command), (state.x, state.y, state.yaw)):
            return "entrapped", (f"moved under {entrapment.fraction:.0%} of the commanded motion over "
                                 f"{entrapment.window_s:g} s")
        if elapsed_s >= self.limit_s:
            return "timeout", f"goal not reached within {self.limit_s:g} s"
        return None


def path_length(xy: np.ndarray) -> float:
    """Length (m) of a polyline given as (T, 2) positions."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))) if len(xy) > 1 else 0.0


def normalized_path_length(xy: np.ndarray, start: tuple[float, float], goal: tuple[float, float]) -> float:
    """Path length over the straight-line start-goal distance (the paper's normalised trajectory length)."""
    straight = math.hypot(goal[0] - start[0], goal[1] - start[1])
    return path_length(xy) / straight if straight > 0 else float("nan")
