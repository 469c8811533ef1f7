"""Simulator configuration (section ``sim`` of configs/default.yaml)."""

from __future__ import annotations

from dataclasses import dataclass, field

from spot_vapor.core.validation import at_least, non_negative, positive


@dataclass
class LocomotionConfig:
    """Body-velocity interface limits, as Spot's mobility API applies them."""

    max_vx: float = 1.0          # m/s, |vx| limit honoured by the simulated robot
    max_vy: float = 0.6          # m/s
    max_wz: float = 1.2          # rad/s
    max_linear_accel: float = 1.5    # m/s^2
    max_angular_accel: float = 4.0   # rad/s^2
    max_command_duration_s: float = 5.0  # longer commands are rejected, like the SDK's "too distant" end time

    def validate(self):
        return positive(self, *vars(self))


@dataclass
class LidarConfig:
    """VLP-16-like sensor (spot_vapor/sim/lidar.py; intensity model in docs/lidar.md)."""

    rings: int = 16
    azimuth_count: int = 900
    vertical_fov_deg: float = 30.0   # rings spread over +-15 degrees
    rate_hz: float = 10.0
    max_range_m: float = 100.0
    min_range_m: float = 0.3
    mount_z_m: float = 0.20          # above the body centre
    range_noise_m: float = 0.01      # std of range noise along the ray
    intensity_noise: float = 4.0     # std of additive intensity noise, VLP-16 units
    incidence_floor: float = 0.7     # a in f(theta) = (a + (1-a) cos theta) / (a + (1-a) pi/4)
    falloff_start_m: float = 10.0    # g(r) = 1 up to here ...
    falloff_exponent: float = 0.5    # ... then (falloff_start_m / r) ** falloff_exponent

    def validate(self):
        problems = at_least(self, 1, "rings", "azimuth_count") + positive(self, "rate_hz")
        if not 0 < self.vertical_fov_deg < 180:
            problems.append(("vertical_fov_deg", "must be in (0, 180)"))
        problems += non_negative(self, "min_range_m")
        if self.max_range_m <= self.min_range_m:
            problems.append(("max_range_m", "must be > min_range_m"))
        problems += non_negative(self, "range_noise_m", "intensity_noise", "falloff_exponent")
        if not 0 <= self.incidence_floor <= 1:
            problems.append(("incidence_floor", "must be in [0, 1]"))
        return problems + positive(self, "falloff_start_m")


@dataclass
class PowerConfig:
    """Battery current model (sim/power.py). Calibration in docs/simulator.md."""

    voltage_v: float = 58.0
    idle_current_a: float = 4.3      # standing, motors powered (computers, sensors, holding torque)
    efficiency: float = 0.6          # battery -> mechanical
    walking_power_w: float = 66.0    # fixed cost of stepping (drives, swing losses), while the gait runs
    joint_power_scale: float = 0.03  # the sim's stiff position-controlled legs deliver ~10x a real Spot's sum |tau qdot|
    drive_power_scale: float = 0.2   # weight of the push effort |F_drive| * |commanded speed|
    accel_power_scale: float = 2.0   # weight of M |a_cmd| (|v| + 0.3 m/s): speeding up and braking both cost
    filter_time_s: float = 0.2       # low-pass of the reported current, like a battery monitor

    def validate(self):
        return positive(self, "voltage_v", "efficiency") + \
            non_negative(self, "idle_current_a", "walking_power_w", "joint_power_scale", "drive_power_scale",
                         "accel_power_scale", "filter_time_s")


@dataclass
class DriveConfig:
    """Base drive (sim/locomotion.py BaseDrive): force-limited constraint on a short leash."""

    stand_height_m: float = 0.50     # body centre above the ground
    lead_m: float = 0.04             # the target pose runs at most this far ahead of the body
    lead_rad: float = 0.06
    max_force_n: float = 300.0       # per-row limit: N on the linear rows, N·m on the angular rows
    max_power_w: float = 260.0       # above P/F_max the limit falls as P / speed
    erp: float = 0.2

    def validate(self):
        return positive(self, *vars(self))


@dataclass
class GaitConfig:
    """Trot gait in joint position control (sim/locomotion.py TrotGait)."""

    min_frequency_hz: float = 1.8
    max_frequency_hz: float = 2.4
    swing_height_m: float = 0.09
    max_stride_m: float = 0.30
    position_gain: float = 0.35
    velocity_gain: float = 1.0
    ramp_per_s: float = 4.0

    def validate(self):
        return positive(self, *vars(self))


@dataclass
class VegetationConfig:
    """Vegetation proxies (sim/vegetation.py): spring-jointed stalks near the robot, tethering vines."""

    active_radius_m: float = 0.25    # stalks closer than this to the robot's footprint are dynamic
    stem_min_radius_m: float = 0.015  # collision radius floor of thin stems (grass, vines)
    grass_torque_nm: float = 3.0     # yield torque of one grass stem's joint
    vine_torque_nm: float = 0.6
    bush_torque_nm: float = 20.0     # per bush branch
    bush_branches_per_m2: float = 10.0
    bush_branch_radius_m: float = 0.03
    bush_clear_base_m: float = 0.25  # bush branches collide from this height up (no rigid posts at the feet)
    stalk_friction: float = 0.1      # lateral friction of stalks (pybullet multiplies it with the robot's 0.9):
                                     # bent stalks under the body slide along it instead of braking it
    grass_axial_force_n: float = 6.0  # stems telescope (are trampled) above this end-on force
    vine_axial_force_n: float = 3.0
    bush_axial_force_n: float = 20.0
    tether_stiffness_n_per_m: float = 4000.0
    tether_force_n: float = 90.0     # a fresh vine tether holds this much ...
    tether_wrap_gain: float = 3.0    # ... times exp(gain * wrap angle) (capstan effect) ...
    tether_max_force_n: float = 1000.0   # ... up to this
    tether_snap_stretch_m: float = 0.12  # a tether that has slipped this far snaps ...
    tether_wrap_slack_m: float = 0.4     # ... plus this much per radian of wrap (wound vine has to unwind first)
    tether_unwind_rad_per_s: float = 1.0  # stepping straight / sideways without turning unwinds this fast
    # Bush branches snag legs like weak vines (same tether model, own grip): a straight or sideways push drags
    # fresh snags off; turning winds them round the legs (capstan), so turning inside a bush is harder.
    bush_snag_force_n: float = 10.0      # a fresh snag holds this much (15 N already stalls straight pushes) ...
    bush_snag_wrap_gain: float = 5.0     # ... times exp(gain * wrap angle) ...
    bush_snag_max_force_n: float = 500.0  # ... up to this
    bush_snag_snap_m: float = 0.03       # a snag slips off after this much slip ...
    bush_snag_wrap_slack_m: float = 0.4  # ... plus this much per radian of wrap
    bush_snag_regrab_s: float = 1.0      # a branch that slipped off can snag again after this long
    max_tethers: int = 12                # vine tethers and bush snags together

    def validate(self):
        may_be_zero = ("bush_clear_base_m",)
        return positive(self, *(k for k in vars(self) if k not in may_be_zero)) + non_negative(self, *may_be_zero)


@dataclass
class SimConfig:
    physics_hz: float = 240.0
    locomotion: LocomotionConfig = field(default_factory=LocomotionConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    power: PowerConfig = field(default_factory=PowerConfig)
    drive: DriveConfig = field(default_factory=DriveConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    vegetation: VegetationConfig = field(default_factory=VegetationConfig)

    def validate(self):
        return at_least(self, 240, "physics_hz")
