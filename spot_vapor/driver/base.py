"""The hardware abstraction layer's protocol.

Semantics follow the Spot SDK so that both backends behave alike:
- ``send_velocity(vx, vy, wz, duration_s)`` is a body-frame velocity command valid for ``duration_s`` seconds; when
  it expires the robot stops by itself. A new command replaces the previous one. Limits are the backend's own
  (velocity and acceleration limits from config; both backends say theirs in ``velocity_limits``: max |vx|, |vy|,
  |wz|, what a command is clamped to); a duration above the backend's maximum raises BackendError.
- ``read_state()`` returns the latest RobotState; ``read_scan()`` the latest Scan (or None before the first).
- ``sleep(duration_s)`` lets backend time pass: the real backend sleeps on the wall clock, the simulator steps its
  physics. The control loop paces itself with ``now()`` and ``sleep()`` only, so the same loop runs in real time
  on a robot and faster than real time in simulation.
- ``stop()`` commands zero velocity now. ``close()`` stops, sits, powers off and releases everything (lease,
  E-Stop keep-alive, threads); it is idempotent and safe to call after any error. The context manager calls
  ``connect()`` on enter and ``close()`` on every exit path.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from spot_vapor.core.types import RobotState, Scan


@runtime_checkable
class Backend(Protocol):
    name: str

    def connect(self) -> None: ...

    def stand(self) -> None: ...

    def send_velocity(self, vx: float, vy: float, wz: float, duration_s: float) -> None: ...

    def read_state(self) -> RobotState: ...

    def read_scan(self) -> Scan | None: ...

    def now(self) -> float: ...

    def sleep(self, duration_s: float) -> None: ...

    def stop(self) -> None: ...

    def close(self) -> None: ...

    def __enter__(self) -> "Backend": ...

    def __exit__(self, *exc) -> None: ...


class BackendBase:
    """Shared context-manager behaviour: connect on enter; close (which stops) on every exit path."""

    name = "base"

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc):
        self.close()
        return None
