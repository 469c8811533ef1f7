"""Perception configuration (section ``perception``).

Scales are FIXED (never per-scan normalisation), so a map means the same thing in training, deployment and
evaluation. docs/perception.md explains how the defaults were chosen.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from spot_vapor.core.validation import at_least, non_negative, positive, within

INTENSITY_MAPS = ("sum", "mean")     # PerceptionConfig.intensity_map


@dataclass
class RobotBoxConfig:
    """Body-frame box (m) around the robot itself. LiDAR returns inside it are the robot's own body and legs (or
    vegetation pressed under it, which the maps cannot use either) and are dropped before any map is built."""

    # Spot: body 0.85 x 0.24 x 0.18 m, feet within about +-0.45 m (x) and +-0.2 m (y) of the centre while trotting;
    # the LiDAR sits 0.2 m above the body centre.
    x_min: float = -0.55
    x_max: float = 0.55
    y_min: float = -0.3
    y_max: float = 0.3
    z_min: float = -0.7
    z_max: float = 0.35

    def validate(self):
        problems = []
        for axis in ("x", "y", "z"):
            if getattr(self, f"{axis}_min") >= getattr(self, f"{axis}_max"):
                problems.append((f"{axis}_min", f"must be < {axis}_max"))
        return problems


@dataclass
class MemoryConfig:
    """The terrain memory (perception/memory.py): remembered solids and dense vegetation, odom frame."""

    enabled: bool = True
    margin_m: float = 8.0            # the memory covers the start-goal box grown by this on every side ...
    max_size_m: float = 60.0         # ... at most this long per side: toward a farther goal it covers the way there
    low_min_m: float = 0.03          # bright returns between these heights above the ground mark a solid ...
    low_max_m: float = 0.35          # ... (a fallen branch); higher returns feed the elevated mean intensity
    solid_intensity: float = 0.72    # x i_m: bright return (low) or solid cell mean (elevated); see memory.py
    min_solid_hits: int = 2          # bright low returns (over the run) that make a cell solid
    dense_intensity: float = 0.42    # x i_m: elevated mean at or above this is a bush or vine (grass ~0.25)
    shadow_m: float = 1.0            # unseen cells this far behind a dense return count as dense too

    def validate(self):
        problems = positive(self, "margin_m", "low_max_m") + non_negative(self, "shadow_m")
        if not self.max_size_m > 2 * self.margin_m:
            problems.append(("max_size_m", "must be > 2 x margin_m"))
        if not 0.0 <= self.low_min_m < self.low_max_m:
            problems.append(("low_min_m", "must be within 0..low_max_m"))
        problems += within(self, 0, 1, "solid_intensity", "dense_intensity", bounds="(]")
        if self.dense_intensity >= self.solid_intensity:
            problems.append(("dense_intensity", "must be < solid_intensity"))
        return problems + at_least(self, 1, "min_solid_hits")


@dataclass
class PerceptionConfig:
    map_size: int = 40            # n: maps are n x n cells, robot at (n/2, n/2)
    cell_size_m: float = 0.25     # beta
    goal_weight: float = 100.0    # alpha_g in eq. 6
    # Eq. 4 gives sum(intensity)/beta^2 per cell (VLP-16 units per m^2). This sum maps to 100 (values above clip).
    # Calibrated in the simulator (16 x 900 rays, standing at the start of the test worlds, docs/perception.md):
    # bare ground reads 1-3, grass beyond 1.5 m 1-10, bush cells 1-2.5 m away 35-75, a tree trunk 2 m away 100.
    # The sum grows with the firings per revolution: a scan that reports its azimuth step (Scan.azimuth_step_deg;
    # the simulator's and the VLP-16 stream's do) has its sums scaled by step / intensity_reference_azimuth_step_deg
    # first, so a VLP-16 at 10 Hz (16 x 1800, 0.2 degrees) makes the same maps as the simulator's 16 x 900.
    intensity_full_scale: float = 150000.0
    # What C_i holds per cell: "sum" is eq. 4 (above). "mean" (not in the paper) is the mean return intensity of the
    # cell's points on [0, 100] (x 100 / 255, 0 where no return): the reflectance alone, which eq. 4's sum mixes
    # with the point density (a trunk and a bush both clip to 100 near the robot). docs/perception.md. Logs and model
    # files written before the key existed hold "sum" maps (datasets/dataset.py, control/scorers/model_checks.py).
    intensity_map: str = "mean"
    intensity_reference_azimuth_step_deg: float = 0.4   # the sweeps intensity_full_scale was calibrated on
    # Eq. 5: heights (m above the ground under the robot) are clipped to [0, height_full_scale_m] -> [0, 100].
    height_full_scale_m: float = 2.0
    # Body-frame z of the ground under the robot: minus Spot's nominal standing body height (sim.drive.stand_height_m).
    ground_z_m: float = -0.50
    robot_box: RobotBoxConfig = field(default_factory=RobotBoxConfig)
    # S_p: variance of the PCA projection over this many most recent ticks (20 ticks = 2 s at 10 Hz).
    stability_window: int = 20
    # Fewer samples than this in the window -> S_p = [0, 0] (a variance of 1-2 samples means nothing).
    stability_min_samples: int = 3
    # JSON file of the fitted StandardScaler + PCA(2); empty = the shipped spot_vapor/data/stability_pca.json.
    stability_model_path: str = ""
    memory: MemoryConfig = field(default_factory=MemoryConfig)

    def validate(self):
        problems = []
        if self.map_size < 2 or self.map_size % 2:
            problems.append(("map_size", "must be an even integer >= 2"))
        problems += positive(self, "cell_size_m", "goal_weight", "intensity_full_scale", "height_full_scale_m",
                             "intensity_reference_azimuth_step_deg")
        if self.intensity_map not in INTENSITY_MAPS:
            problems.append(("intensity_map", f"must be one of {', '.join(INTENSITY_MAPS)}"))
        if self.stability_min_samples < 2:
            problems.append(("stability_min_samples", "must be >= 2 (a variance needs two samples)"))
        if self.stability_window < self.stability_min_samples:
            problems.append(("stability_window", "must be >= stability_min_samples"))
        return problems
