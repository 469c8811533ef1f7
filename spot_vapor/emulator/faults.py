"""Fault injection for the emulator: ``--fault KIND@T``, T in seconds after the motors were first powered on (so a
fault lands at the same point of a session however long the client takes to start).

Kinds:
    lease-takeover  another client (the "tablet") takes the body lease: the holder's lease becomes OLDER and the
                    robot stops.
    estop           the external E-Stop (or, without one, the robot's hardware E-Stop) asserts CUT: motors off.
    drop            the robot stops answering every RPC (calls hang until the client's deadline), like a lost radio
                    link; its own E-Stop timeout then cuts the motors.
    stale-scan      the LiDAR stops producing new data: no more VLP-16 packets, the point-cloud service keeps
                    returning its last cloud with its old acquisition time.
"""

from __future__ import annotations

from dataclasses import dataclass

FAULT_KINDS = ("lease-takeover", "estop", "drop", "stale-scan")


class FaultSpecError(ValueError):
    pass


@dataclass(frozen=True)
class Fault:
    kind: str
    at_s: float


def parse_fault(text: str) -> Fault:
    """Parse ``KIND@T``; raises FaultSpecError with the accepted forms."""
    kind, sep, at = text.partition("@")
    if not sep or kind not in FAULT_KINDS:
        raise FaultSpecError(f"--fault {text!r}: expected KIND@SECONDS with KIND one of {', '.join(FAULT_KINDS)}")
    try:
        at_s = float(at)
    except ValueError:
        raise FaultSpecError(f"--fault {text!r}: {at!r} is not a number of seconds") from None
    if not at_s >= 0:
        raise FaultSpecError(f"--fault {text!r}: the time must be >= 0 s")
    return Fault(kind, at_s)


class FaultSchedule:
    """Which faults are active at elapsed time t. A fault, once triggered, stays on (a dropped link stays dropped)."""

    def __init__(self, faults=()):
        self.faults = tuple(faults)
        self._fired: set[Fault] = set()

    def due(self, elapsed_s: float) -> list[Fault]:
        """Faults whose time has come and that have not fired yet (each is returned once)."""
        new = [f for f in self.faults if f.at_s <= elapsed_s and f not in self._fired]
        self._fired.update(new)
        return new

    def active(self, kind: str) -> bool:
        return any(f.kind == kind for f in self._fired)
