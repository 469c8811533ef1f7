"""Planner, scorer, safety and control-loop configuration (section ``control``).

Units are SI. Defaults follow the official VAPOR code where the paper is silent (velocity and acceleration limits,
dt), the BARN challenge's DWA for the ``dwa`` scorer, and the simulator calibration recorded in docs/control.md for
the context switch threshold Gamma.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from spot_vapor.core.validation import at_least, non_negative, positive, within


@dataclass
class VelocityLimits:
    """V_s (paper section III.E): the commandable velocity box, body frame."""

    vx_min: float = -0.6   # m/s (backwards)
    vx_max: float = 0.7    # m/s (forwards)
    vy_max: float = 0.5    # m/s, |vy| limit
    wz_max: float = 0.7    # rad/s, |wz| limit; enough to turn Spot through a 1.2 m gap (official +-0.05 cannot)

    def validate(self):
        problems = []
        if not self.vx_min <= 0.0 < self.vx_max:
            problems.append(("vx_min", "need vx_min <= 0 < vx_max"))
        return problems + positive(self, "vy_max", "wz_max")


@dataclass
class WindowConfig:
    """V_r (paper section III.E): what is reachable from the current command within dt, and the candidate grid."""

    linear_accel: float = 1.0     # m/s^2, \dot v_max
    angular_accel: float = 3.2    # rad/s^2, \dot omega_max
    dt_s: float = 0.5             # Delta t
    # Grid resolution: number of samples per axis over the reachable interval (odd counts include the current
    # value; zero velocity is always added). Holonomic: vx x vy; non-holonomic: vx x wz.
    samples_vx: int = 9
    samples_vy: int = 9
    samples_wz: int = 11

    def validate(self):
        return positive(self, "linear_accel", "angular_accel", "dt_s") + \
            at_least(self, 2, "samples_vx", "samples_vy", "samples_wz")


@dataclass
class ContextConfig:
    """Eq. 11: plan holonomically when sqrt(s1^2 + s2^2) > Gamma AND the intensity within A_2 lies in
    [0.5, 0.75] i_m.

    "Within A_2" is read as: over the cells of A_2 (centres within ``radius_m`` of the robot) that hold LiDAR
    returns, the fraction whose mean intensity lies in [low * i_m, high * i_m] is >= ``min_fraction``, and at least
    ``min_cells`` cells have returns (an empty neighbourhood is not vegetation). The paper's "for all cells" is
    min_fraction = 1.0, which one stray ground return would break.
    """

    gamma: float = 0.95              # Gamma on S_p = [var PC1, var PC2]; calibrated in docs/control.md
    radius_m: float = 1.5            # A_2
    intensity_low: float = 0.5       # times i_m
    intensity_high: float = 0.75     # times i_m
    intensity_max: float = 255.0     # i_m, VLP-16 scale
    min_fraction: float = 0.5
    min_cells: int = 3
    # Hysteresis: once switched, a mode is held at least this long (s) so the planner does not chatter.
    min_dwell_s: float = 1.0
    # When the scan has no intensity (intensity_valid False) the intensity term cannot be evaluated:
    # "stability" -> decide on the stability term alone; "nonholonomic" -> never switch. A warning is logged.
    no_intensity: str = "stability"

    def validate(self):
        problems = non_negative(self, "gamma") + positive(self, "radius_m")
        if not 0.0 <= self.intensity_low <= self.intensity_high <= 1.0:
            problems.append(("intensity_low", "need 0 <= intensity_low <= intensity_high <= 1"))
        problems += positive(self, "intensity_max") + within(self, 0, 1, "min_fraction", bounds="(]") + \
            at_least(self, 1, "min_cells") + non_negative(self, "min_dwell_s")
        if self.no_intensity not in ("stability", "nonholonomic"):
            problems.append(("no_intensity", "expected 'stability' or 'nonholonomic'"))
        return problems


@dataclass
class AdmissibleConfig:
    """The planner's admissible velocities V_a (control/admissible.py): no candidate that reaches a solid cell
    (mean intensity >= solid_intensity x i_m) before Spot could stop."""

    enabled: bool = True
    solid_intensity: float = 0.75        # times context.intensity_max; the top of eq. 11's vegetation band
    footprint_circles: int = 3           # circles along the body x axis ...
    footprint_half_length_m: float = 0.35  # ... centres from -this to +this ...
    footprint_radius_m: float = 0.28     # ... each this big: Spot's 1.1 x 0.5 m body plus 3 cm

    def validate(self):
        return within(self, 0, 1, "solid_intensity", bounds="(]") + at_least(self, 1, "footprint_circles") + \
            non_negative(self, "footprint_half_length_m") + positive(self, "footprint_radius_m")


@dataclass
class RouteConfig:
    """The route planner (control/route.py): a sub-goal from a grid search over the terrain memory."""

    enabled: bool = True
    lookahead_m: float = 4.0         # the sub-goal lies at most this far along the route (inside the 10 m maps) ...
    min_lookahead_m: float = 1.0     # ... and at least this far, in sight or not
    subgoal_distance_m: float = 4.0  # a nearer sub-goal moves out on its bearing, in sight, up to this (0: off)
    replan_period_s: float = 1.0
    blocked_cost: float = 60.0       # cost per metre within clearance_m of a solid (or the geofence), and where stuck
    clearance_m: float = 0.45        # Spot's half width (0.25 m) plus a margin, from solid cell centres
    hysteresis: float = 0.2          # the last route's cells cost this fraction less at the next replan

    def validate(self):
        problems = positive(self, "lookahead_m", "min_lookahead_m", "replan_period_s", "blocked_cost") + \
            non_negative(self, "clearance_m", "subgoal_distance_m")
        if self.min_lookahead_m > self.lookahead_m:
            problems.append(("min_lookahead_m", "must be <= lookahead_m"))
        return problems + within(self, 0, 1, "hysteresis", bounds="[)")


@dataclass
class StuckCriterion:
    """When the robot counts as stuck (control/progress.py StuckDetector): over the last ``stuck_window_s`` the body
    moved (or, when only turning was asked for, turned) less than ``stuck_fraction`` of what the commands asked for.

    One criterion, one set of keys, for the three that ask: the loop's recovery (``control.recovery``) and the
    data-collection drivers (``learning.collect.wander``, ``learning.collect.operator``). Their sections inherit
    these fields, so the keys stay where they were in the YAML."""

    stuck_window_s: float = 3.0      # stuck: over this long the body moved < stuck_fraction of the commanded motion
    stuck_fraction: float = 0.25     # ... (displacement, or yaw change for a turn in place), in (0, 1)

    def validate(self):
        return positive(self, "stuck_window_s") + within(self, 0, 1, "stuck_fraction", bounds="()")


@dataclass
class RecoveryConfig(StuckCriterion):
    """Recovery when stuck (control/recovery.py); stuck: ``stuck_window_s``, ``stuck_fraction`` (StuckCriterion)."""

    enabled: bool = True
    backup_speed_m_s: float = 0.3    # then move straight away from where it pushed ...
    backup_s: float = 1.5            # ... for this long
    mark_depth_m: float = 0.6        # and remember this deep a strip ahead of the body as dense

    def validate(self):
        return super().validate() + positive(self, "backup_speed_m_s", "backup_s") + \
            non_negative(self, "mark_depth_m")


@dataclass
class SafetyConfig:
    max_state_age_s: float = 0.5     # older state -> zero velocity
    max_scan_age_s: float = 0.5      # older scan (or none yet) -> zero velocity

    def validate(self):
        return positive(self, "max_state_age_s", "max_scan_age_s")


@dataclass
class DwaConfig:
    """The classical Dynamic Window Approach baseline (defaults after the BARN challenge's DWA)."""

    horizon_s: float = 2.0
    sim_rate_hz: float = 20.0
    heading_weight: float = 0.75
    clearance_weight: float = 1.0
    speed_weight: float = 0.1
    # A 2D LiDAR's view: height-map cells above this (m) are obstacles, so tall grass blocks it.
    obstacle_height_m: float = 0.35
    robot_radius_m: float = 0.55     # Spot is 1.1 m long; a circle around the body centre
    clearance_max_m: float = 3.0     # free path length along an arc saturates here (normalisation)
    # Which plane DWA plans in: "nonholonomic" (classical DWA, (vx, wz)) or "context" (eq. 11 switch like VAPOR).
    mode: str = "nonholonomic"

    def validate(self):
        problems = positive(self, "horizon_s", "sim_rate_hz", "robot_radius_m", "clearance_max_m") + \
            non_negative(self, "heading_weight", "clearance_weight", "speed_weight", "obstacle_height_m")
        if self.mode not in ("nonholonomic", "context"):
            problems.append(("mode", "expected 'nonholonomic' or 'context'"))
        return problems


@dataclass
class ControlConfig:
    rate_hz: float = 10.0
    command_duration_s: float = 0.5
    goal_tolerance_m: float = 1.0    # used when no world gives one (real robot)
    time_limit_s: float = 120.0      # used when no world gives one (real robot)
    entrapment_window_s: float = 2.0  # same definition as `spot-vapor drive` (outcome.EntrapmentDetector)
    # A decision (plan + score + argmax, or a policy's act) is held this long: one dataset transition (0.5 s).
    # Re-decided early when the context switch changes the plane or the held command stops being admissible.
    # 0 = decide every tick.
    decision_period_s: float = 0.5
    limits: VelocityLimits = field(default_factory=VelocityLimits)
    window: WindowConfig = field(default_factory=WindowConfig)
    context: ContextConfig = field(default_factory=ContextConfig)
    admissible: AdmissibleConfig = field(default_factory=AdmissibleConfig)
    route: RouteConfig = field(default_factory=RouteConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    dwa: DwaConfig = field(default_factory=DwaConfig)

    def validate(self):
        problems = []
        if not 10.0 <= self.rate_hz <= 20.0:
            problems.append(("rate_hz", "must be within 10..20 Hz"))
        if not 0.3 <= self.command_duration_s <= 0.6:
            problems.append(("command_duration_s", "must be within 0.3..0.6 s"))
        if not (self.goal_tolerance_m > 0 and math.isfinite(self.goal_tolerance_m)):
            problems.append(("goal_tolerance_m", "must be > 0"))
        problems += positive(self, "time_limit_s", "entrapment_window_s")
        if not 0.0 <= self.decision_period_s <= self.command_duration_s + 1e-9:
            problems.append(("decision_period_s", "must be within 0..command_duration_s"))
        return problems
