"""The body's pose relative to its footprint: Spot's body-control offset (height, roll, pitch, yaw, x/y shift).

The footprint frame is gravity aligned, centred between the feet in x/y at the nominal height of the hips, and
yawed with the stance. ``BodyOffset(x, y, z, roll, pitch, yaw)`` is the body in that frame, the rotation in the
SDK's ZXY Euler order (``bosdyn.geometry.EulerZXY``: yaw about z, then roll about x, then pitch about y); z is the
height above the nominal stand height.

``BodyOffsetServo`` moves the applied offset towards a target no faster than Spot-like rates, so the legs and the
base drive never see a jump; the simulator's drive and gait read ``applied`` every controller tick.

``LIMITS``: what the simulated legs carry out (beyond them a foot would leave the leg's reach); the emulator rejects
offsets outside them with the SDK's invalid-request status.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

# (lower, upper) per component: metres for x, y, z, radians for roll, pitch, yaw.
LIMITS = {"x": (-0.15, 0.15), "y": (-0.1, 0.1), "z": (-0.2, 0.08),
          "roll": (-0.4, 0.4), "pitch": (-0.4, 0.4), "yaw": (-0.5, 0.5)}
RATES = {"x": 0.25, "y": 0.25, "z": 0.25, "roll": 0.8, "pitch": 0.8, "yaw": 0.8}   # per second


@dataclass(frozen=True)
class BodyOffset:
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    def out_of_range(self) -> list[str]:
        """The components outside LIMITS, each as 'name value (lower..upper)'."""
        bad = []
        for f in fields(self):
            lo, hi = LIMITS[f.name]
            v = getattr(self, f.name)
            if not (lo - 1e-9 <= v <= hi + 1e-9):
                bad.append(f"{f.name} {v:.3f} ({lo}..{hi})")
        return bad

    def is_zero(self) -> bool:
        return all(getattr(self, f.name) == 0.0 for f in fields(self))

    def quaternion_xyzw(self) -> tuple[float, float, float, float]:
        return zxy_quaternion_xyzw(self.yaw, self.roll, self.pitch)

    def rotation(self) -> tuple[tuple[float, float, float], ...]:
        """Row-major 3x3 footprint_R_body."""
        return quaternion_matrix(self.quaternion_xyzw())


def zxy_quaternion_xyzw(yaw: float, roll: float, pitch: float) -> tuple[float, float, float, float]:
    """q = qz(yaw) * qx(roll) * qy(pitch), as (x, y, z, w)."""
    cz, sz = math.cos(yaw / 2), math.sin(yaw / 2)
    cx, sx = math.cos(roll / 2), math.sin(roll / 2)
    cy, sy = math.cos(pitch / 2), math.sin(pitch / 2)
    # qz * qx
    w1, x1, y1, z1 = cz * cx, cz * sx, sz * sx, sz * cx
    # (qz * qx) * qy
    return (x1 * cy - z1 * sy, w1 * sy + y1 * cy, z1 * cy + x1 * sy, w1 * cy - y1 * sy)


def quaternion_matrix(q_xyzw) -> tuple[tuple[float, float, float], ...]:
    x, y, z, w = q_xyzw
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


def quaternion_to_zxy(q_xyzw) -> tuple[float, float, float]:
    """(yaw, roll, pitch) of a rotation, the inverse of zxy_quaternion_xyzw (roll within +-pi/2)."""
    r = quaternion_matrix(q_xyzw)
    roll = math.asin(max(-1.0, min(1.0, r[2][1])))
    yaw = math.atan2(-r[0][1], r[1][1])
    pitch = math.atan2(-r[2][0], r[2][2])
    return yaw, roll, pitch


class BodyOffsetServo:
    """The applied offset follows the target, each component rate limited (RATES)."""

    def __init__(self):
        self.target = BodyOffset()
        self.applied = BodyOffset()

    def set(self, offset: BodyOffset) -> None:
        self.target = offset

    def step(self, dt: float) -> BodyOffset:
        if self.applied != self.target:
            values = {}
            for f in fields(BodyOffset):
                a, t = getattr(self.applied, f.name), getattr(self.target, f.name)
                limit = RATES[f.name] * dt
                values[f.name] = a + max(-limit, min(limit, t - a))
            self.applied = BodyOffset(**values)
        return self.applied

    def settled(self, tol: float = 1e-6) -> bool:
        return all(abs(getattr(self.applied, f.name) - getattr(self.target, f.name)) <= tol
                   for f in fields(BodyOffset))
