"""Battery current model: idle draw plus locomotion power over an efficiency.

    I = I_idle + (P_walk * a + k_j * sum_j |tau_j * qdot_j| + k_d * P_push + k_a * P_accel) / (eta * V)

- ``a`` in 0..1 is the gait amplitude (0 standing, 1 trotting): stepping has a fixed cost of its own.
- ``tau_j, qdot_j`` are the 12 joint torques (N·m) and velocities (rad/s) from the physics engine. The sim's stiff
  position-controlled legs deliver several times the joint power of a real Spot, hence the scale ``k_j``.
- ``P_push = |F_drive| |v_cmd| + |tau_drive| |wz_cmd|`` is the effort of the base drive (locomotion.BaseDrive):
  the force the legs give the body times the speed they step at. It is small on flat ground at steady speed and
  large when pushing through vegetation (force at the limit while the feet keep stepping) or accelerating hard.
- ``P_accel = M |a_cmd| (|v| + 0.3 m/s)``: changing speed costs whichever way (no regenerative braking; the legs
  accelerate their own masses too), so jerky commands draw more than steady ones at the same mean speed.
The reported current is low-pass filtered with ``filter_time_s`` like a battery monitor's reading.
Calibration (docs/simulator.md): standing 4.3 A, walking 0.5-1 m/s on flat ground ~6.6-7.5 A.
"""

from __future__ import annotations

import numpy as np

from spot_vapor.config.sim import PowerConfig


class PowerModel:
    def __init__(self, config: PowerConfig):
        self.config = config
        self.current_a = config.idle_current_a
        self.last_raw_a = config.idle_current_a

    def reset(self) -> None:
        self.current_a = self.config.idle_current_a

    def step(self, joint_torque: np.ndarray, joint_velocity: np.ndarray, push_power_w: float,
             gait_amplitude: float, accel_power_w: float, dt: float) -> float:
        """Advance by dt seconds; returns the filtered battery current (A, positive when discharging)."""
        c = self.config
        joint_power = float(np.sum(np.abs(np.asarray(joint_torque) * np.asarray(joint_velocity))))
        mech = (c.walking_power_w * float(gait_amplitude) + c.joint_power_scale * joint_power
                + c.drive_power_scale * abs(float(push_power_w)) + c.accel_power_scale * abs(float(accel_power_w)))
        raw = c.idle_current_a + mech / (c.efficiency * c.voltage_v)
        self.last_raw_a = raw
        alpha = min(1.0, dt / c.filter_time_s) if c.filter_time_s > 0 else 1.0
        self.current_a += alpha * (raw - self.current_a)
        return self.current_a
