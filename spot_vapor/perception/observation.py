"""The Observation the planner, the critic and the offline-RL pipeline all consume, and the Perception that makes it.

s = [S_e, S_p] (paper section III.C): S_e = maps (3, n, n) [intensity, height, goal], S_p = stability (2,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spot_vapor.core.types import RobotState, Scan
from spot_vapor.config.perception import PerceptionConfig
from spot_vapor.perception.costmaps import goal_map, scan_cost_maps, world_to_body
from spot_vapor.perception.memory import TerrainMemory
from spot_vapor.perception.stability import StabilityModel, StabilityTracker, load_stability_model

MAP_CHANNELS = ("intensity", "height", "goal")


@dataclass
class Observation:
    """One tick's perception output.

    Attributes:
        maps: (3, n, n) float32 in [0, 100], channels MAP_CHANNELS (eqs. 4, 5, 6); grid as in costmaps.py.
        mean_intensity: (n, n) float32, mean return intensity 0..255 per cell, NaN where no return (eq. 11 uses it).
        stability: (2,) float32 S_p = [var PC1, var PC2] (>= 0).
        goal_body: (2,) float64 goal in the body frame (m).
        velocity: (3,) float64 measured body velocity vx, vy (m/s), wz (rad/s).
        time_s: backend time of the state (s).
        intensity_valid: False when the scan had points without intensity (the intensity maps are degraded).
        scan_time_s: backend time of the scan the maps came from (s); NaN when there was no scan.
        remembered_solid: (n, n) bool, solid cells of the terrain memory in this grid (perception/memory.py) and
            the cells outside the geofence (perception/geofence.py); None without either (offline datasets).
    """

    maps: np.ndarray
    mean_intensity: np.ndarray
    stability: np.ndarray
    goal_body: np.ndarray
    velocity: np.ndarray
    time_s: float
    intensity_valid: bool
    scan_time_s: float = float("nan")
    remembered_solid: np.ndarray | None = None

    @property
    def goal_distance_m(self) -> float:
        return float(np.hypot(self.goal_body[0], self.goal_body[1]))


def network_inputs(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """The state s as the networks read it: maps (3, n, n) float32 in [0, 100] and S_p (2,) float32, each a new
    array. A non-finite reading becomes 0 (a non-finite map cell +inf becomes 100): training data never holds one,
    and it must not turn every score into NaN. The critic's scorers and the Gymnasium observation use it."""
    maps = np.nan_to_num(np.asarray(obs.maps, dtype=np.float32), nan=0.0, posinf=100.0, neginf=0.0)
    prop = np.nan_to_num(np.asarray(obs.stability, dtype=np.float32).reshape(2), nan=0.0, posinf=0.0, neginf=0.0)
    return maps, prop


class Perception:
    """Turns (RobotState, Scan) into Observations for one run towards one goal.

    The stability model is fitted offline and only loaded here (never refitted). ``reset`` starts a run: it sets
    the goal (odom/world frame) and d_tot = |goal - start| (eq. 6), clears the stability window and the terrain
    memory (``memory``, None when ``config.memory.enabled`` is false).
    """

    def __init__(self, config: PerceptionConfig | None = None, stability_model: StabilityModel | None = None):
        self.config = config or PerceptionConfig()
        if stability_model is None:
            stability_model = load_stability_model(self.config.stability_model_path or None)
        self.stability_model = stability_model
        self.tracker = StabilityTracker(stability_model, self.config.stability_window,
                                        self.config.stability_min_samples)
        self.goal_world = np.zeros(2)
        self.d_tot = 1.0
        self._has_goal = False
        self.geofence = None
        m = self.config.memory
        self.memory = TerrainMemory(m, self.config.robot_box, self.config.ground_z_m, self.config.cell_size_m) \
            if m.enabled else None
        scan_cost_maps(None, self.config)      # compiles the cost maps' kernel now, not in the first tick

    def reset(self, goal_world_xy, start_xy, geofence=None) -> None:
        """``geofence``: a perception.geofence.Geofence in the same frame as the goal and start, or None."""
        self.geofence = geofence
        self.goal_world = np.asarray(goal_world_xy, dtype=np.float64).reshape(2)
        start = np.asarray(start_xy, dtype=np.float64).reshape(2)
        self.d_tot = float(np.hypot(*(self.goal_world - start)))
        self.tracker.reset()
        if self.memory is not None:
            self.memory.reset(start, self.goal_world, geofence)
        self._has_goal = True

    def observe(self, state: RobotState, scan: Scan | None, goal_xy=None) -> Observation:
        """One tick: push the state into the stability window, add the scan to the memory, build the maps. ``scan``
        None gives empty scan maps (the safety layer decides what stale or missing data means; perception only
        reports it via scan_time_s). ``goal_xy`` (odom) replaces the run's goal in the goal map for this tick (the
        route planner's sub-goal); d_tot stays the run's, so the map keeps its scale."""
        if not self._has_goal:
            raise RuntimeError("Perception.observe called before reset(goal_world_xy, start_xy)")
        cfg = self.config
        self.tracker.push(state)
        scan_maps = scan_cost_maps(scan, cfg)
        remembered = None
        if self.memory is not None:
            self.memory.update(state, scan)
            remembered = self.memory.solid_in_body(state.x, state.y, state.yaw, cfg.map_size, cfg.cell_size_m)
        elif self.geofence is not None:
            remembered = self.geofence.outside_in_body(state.x, state.y, state.yaw, cfg.map_size, cfg.cell_size_m)
        goal = self.goal_world if goal_xy is None else np.asarray(goal_xy, dtype=np.float64).reshape(2)
        goal_body = world_to_body(goal, state.x, state.y, state.yaw)
        maps = np.stack([scan_maps.intensity, scan_maps.height,
                         goal_map(goal_body, self.d_tot, cfg.map_size, cfg.cell_size_m, cfg.goal_weight)])
        return Observation(
            maps=maps.astype(np.float32, copy=False),
            mean_intensity=scan_maps.mean_intensity,
            stability=self.tracker.features(),
            goal_body=goal_body,
            velocity=np.array([state.vx, state.vy, state.wz], dtype=np.float64),
            time_s=float(state.time_s),
            intensity_valid=scan_maps.intensity_valid,
            scan_time_s=float(scan.time_s) if scan is not None else float("nan"),
            remembered_solid=remembered,
        )
