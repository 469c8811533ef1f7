"""Safety layer between the scorer and the backend.

Every command the loop sends passes ``Safety.filter``. It becomes zero velocity when:
- the state is non-finite (``RobotState.is_finite``) or older than ``max_state_age_s`` (backend clock),
- there is no scan yet or it is older than ``max_scan_age_s``,
- anything that decided the command is non-finite: the observation (maps, stability, goal, velocity), the chosen
  score (every score non-finite), or the command itself,
- the robot is within goal tolerance (the trial ends there anyway),
- the backend raised (the loop calls ``backend.stop()`` and ends the trial with outcome "error").
Otherwise the command is clamped to V_s. Raw scan points that are NaN/Inf are not a stop reason: perception drops
them (a LiDAR reports no-return that way), and NaN intensity is a sensor without intensity, reported separately.

``StopSignals`` turns SIGINT/SIGTERM into a flag the loop polls, so Ctrl-C stops the robot cleanly (outcome
"stopped") instead of unwinding through the backend mid-command.
"""

from __future__ import annotations

import signal
import threading

import numpy as np

from spot_vapor.config.control import ControlConfig
from spot_vapor.control.window import clip_to_limits

ZERO = np.zeros(3)


def observation_is_finite(obs) -> bool:
    """Maps, stability, goal and velocity are finite (mean_intensity may hold NaN for empty cells)."""
    return all(bool(np.all(np.isfinite(np.asarray(getattr(obs, k), dtype=np.float64))))
               for k in ("maps", "stability", "goal_body", "velocity"))


class Safety:
    def __init__(self, config: ControlConfig):
        self.config = config

    def input_problem(self, state, scan, now: float) -> str | None:
        """Why the inputs cannot be trusted this tick, or None."""
        cfg = self.config.safety
        if state is None:
            return "no_state"
        if not state.is_finite():
            return "nonfinite_state"
        if not np.isfinite(now) or now - state.time_s > cfg.max_state_age_s:
            return "stale_state"
        if scan is None:
            return "no_scan"
        if not np.isfinite(scan.time_s) or now - scan.time_s > cfg.max_scan_age_s:
            return "stale_scan"
        return None

    def filter(self, command, problem: str | None = None) -> tuple[np.ndarray, str | None]:
        """(command to send (3,), reason it was zeroed or None). ``problem`` from earlier checks zeroes it."""
        if problem is not None:
            return ZERO.copy(), problem
        v = np.asarray(command, dtype=np.float64).reshape(-1)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            return ZERO.copy(), "nonfinite_command"
        return clip_to_limits(v, self.config), None


class StopSignals:
    """Context manager: while active, SIGINT and SIGTERM set ``requested`` instead of raising.

    Only installs handlers in the main thread (signal module restriction); elsewhere it is a passive flag that
    ``request()`` can set. Previous handlers are restored on exit.
    """

    def __init__(self, install: bool = True):
        self.install = install
        self.requested: str | None = None
        self._previous = {}

    def request(self, why: str = "requested") -> None:
        self.requested = why

    def _handler(self, signum, frame):
        self.requested = signal.Signals(signum).name

    def __enter__(self):
        if self.install and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        return None
