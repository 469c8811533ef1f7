"""Plain data types that cross the HAL boundary. SI units; body frame x forward, y left, z up.

Both backends (sim and the Spot SDK) produce exactly these; nothing downstream knows which backend made them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# The Spot SDK's joint order (robot_state.kinematic_state.joint_states): leg-major, hx, hy, kn per leg.
LEGS = ("fl", "fr", "hl", "hr")
JOINT_NAMES = tuple(f"{leg}.{j}" for leg in LEGS for j in ("hx", "hy", "kn"))
NUM_JOINTS = len(JOINT_NAMES)  # 12


@dataclass
class RobotState:
    """One proprioceptive snapshot.

    Attributes:
        time_s: backend clock time of the reading (s). For the real robot, robot time converted to local time.
        x, y, yaw: odom-frame pose of the body (m, m, rad).
        vx, vy, wz: measured body-frame velocity (m/s, m/s, rad/s).
        joint_position: (12,) float64, rad, in JOINT_NAMES order.
        joint_velocity: (12,) float64, rad/s.
        joint_load: (12,) float64, N·m (joint torque).
        foot_contact: (4,) bool, in LEGS order.
        battery_current_a: battery current (A), positive when discharging.
        battery_voltage_v: battery voltage (V).
        powered: motors powered on.
        estopped: an E-Stop is asserted (motors cut).
        solid_contact: type of the solid object ("tree", "wall", "rock") the body or a leg is touching now,
            or None. A backend that cannot know (the real robot) always reports None.
        extras: backend-specific optional readings, e.g. the simulator's "foot_force" ((4,) N). Never required
            downstream.
    """

    time_s: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    wz: float
    joint_position: np.ndarray
    joint_velocity: np.ndarray
    joint_load: np.ndarray
    foot_contact: np.ndarray
    battery_current_a: float
    battery_voltage_v: float
    powered: bool = True
    estopped: bool = False
    solid_contact: str | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def is_finite(self) -> bool:
        """True when every numeric reading is finite (the safety layer zeroes velocity otherwise)."""
        scalars = (self.time_s, self.x, self.y, self.yaw, self.vx, self.vy, self.wz,
                   self.battery_current_a, self.battery_voltage_v)
        arrays = (self.joint_position, self.joint_velocity, self.joint_load)
        return bool(np.all(np.isfinite(scalars)) and all(np.all(np.isfinite(a)) for a in arrays))


@dataclass
class Scan:
    """One LiDAR sweep in the body frame.

    Attributes:
        points: (N, 4) float32 columns x, y, z (m, body frame) and intensity (0..255 VLP-16 scale; NaN where the
            source reports no intensity, e.g. the Spot point-cloud service).
        time_s: backend clock time of the sweep (s).
        source: free-form name of where it came from ("sim", "vlp16-udp", "point-cloud-service").
        azimuth_step_deg: angle (degrees) between a ring's consecutive firings, or None where the source does not
            say. The eq.-4 intensity sum grows with the firings per revolution, so perception rescales it to the
            step its ``intensity_full_scale`` was calibrated on (PerceptionConfig.intensity_reference_azimuth_step_deg).
    """

    points: np.ndarray
    time_s: float
    source: str = ""
    azimuth_step_deg: float | None = None

    def __post_init__(self):
        self.points = np.asarray(self.points, dtype=np.float32).reshape(-1, 4)

    @property
    def has_intensity(self) -> bool:
        return not bool(np.all(np.isnan(self.points[:, 3]))) if len(self.points) else True


class BackendError(RuntimeError):
    """The backend failed in a way the user must hear about (lost connection, lease taken, E-Stop...).

    The message is written for the user: what happened and what to do. Raising it never leaves the robot moving:
    backends stop before they raise where they still can, and the control loop stops on catching it.
    """
