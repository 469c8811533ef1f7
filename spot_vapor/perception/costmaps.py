"""Robot-centric cost maps from a LiDAR scan and a goal (paper section III.C.1, eqs. 4-6).

Grid (eq. 3 of the paper, with the robot at cell (n/2, n/2)): maps are (n, n) float32; cell (l, m) covers body-frame
x in [(l - n/2) beta, (l - n/2 + 1) beta) and y in [(m - n/2) beta, (m - n/2 + 1) beta). Row index l runs along x
(forward), column index m along y (left). So map[n/2, n/2] is the cell just ahead-left of the body centre and
map[n/2 + 4, n/2] is 1 m straight ahead (beta = 0.25).

Every cost map is on the fixed range [0, 100]; the scales are configuration (PerceptionConfig), never derived from
the scan itself, so training data and live data are preprocessed identically (the official code did not). Heights
are floats end to end: nothing is ever cast to uint8 (the official code wrapped heights modulo 256).

Points dropped before any map is built: non-finite x, y or z; points inside the robot's own box (RobotBoxConfig);
points outside the map. A point with NaN intensity (a source without intensity, e.g. Spot's point-cloud service)
still counts for the height map but contributes nothing to the intensity maps; the result is flagged as degraded
(``CostMaps.intensity_valid`` is False, Observation.intensity_valid carries it on) and a warning is issued once per
call site. An all-NaN-intensity scan therefore gives an all-zero intensity map and an all-NaN mean-intensity map,
never a silently plausible one.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit

from spot_vapor.config.perception import PerceptionConfig, RobotBoxConfig

_DEFAULTS = PerceptionConfig()
MAP_MAX = 100.0            # every cost map is on [0, MAP_MAX] (paper: C(l, m) in [0, 100])
INTENSITY_MAX = 255.0      # i_m, the VLP-16 intensity scale


class IntensityMissingWarning(UserWarning):
    """A scan had points without intensity: the intensity maps are degraded (see CostMaps.intensity_valid)."""


@dataclass
class CostMaps:
    """The exteroceptive maps of one scan.

    Attributes:
        intensity: (n, n) float32 in [0, 100], eq. 4 scaled by ``intensity_full_scale`` (``intensity_map: mean``:
            the mean return intensity x 100 / 255, 0 where no return).
        height: (n, n) float32 in [0, 100], eq. 5 scaled by ``height_full_scale_m``; 0 where no return.
        mean_intensity: (n, n) float32, mean return intensity per cell on 0..255; NaN where no return with intensity.
        intensity_valid: False when any used point had NaN intensity (the intensity maps undercount).
        points_used: number of points that landed in the map.
    """

    intensity: np.ndarray
    height: np.ndarray
    mean_intensity: np.ndarray
    intensity_valid: bool
    points_used: int


def cell_centers(n: int, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame centres of the cells: xs (n,) for rows l, ys (n,) for columns m, metres."""
    offsets = (np.arange(n, dtype=np.float64) - n / 2 + 0.5) * beta
    return offsets.copy(), offsets.copy()


def robot_box_bounds(box: RobotBoxConfig) -> np.ndarray:
    """(6,) float32 [x_min, x_max, y_min, y_max, z_min, z_max]: the box as the point kernels test it, in the
    points' own precision (scans are float32)."""
    return np.array([box.x_min, box.x_max, box.y_min, box.y_max, box.z_min, box.z_max], dtype=np.float32)


def _bin_scan(points: np.ndarray, n: int, beta: float, robot_box: RobotBoxConfig, ground_z: float = 0.0):
    """One pass over the points that land in the map: per-cell sums and counts of their finite intensities, and
    the top of each cell for the height map.

    Returns (sums (n*n,) float64 of intensities clipped to [0, 255], counts (n*n,) int64, top (n*n,) float32 =
    max(0, z - ground_z), all intensities finite (bool), points used (int)). A NaN intensity is warned about."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 4))
    sums, counts, top, all_finite, used = _bin_kernel(pts, n, np.float32(1.0 / beta), robot_box_bounds(robot_box),
                                                      np.float32(ground_z), np.float32(INTENSITY_MAX))
    if not all_finite:
        warnings.warn("scan points without intensity: intensity cost maps are degraded "
                      "(Observation.intensity_valid is False)", IntensityMissingWarning, stacklevel=3)
    return sums, counts, top, bool(all_finite), int(used)


@njit(cache=True, nogil=True)
def _bin_kernel(points, n, inv_beta, box, ground_z, intensity_max):
    """_bin_scan's loop, in the points' float32 (a cell index is floor(x / beta) + n/2, exact in float32 for these
    small whole numbers). Bit-identical to the numpy binning it replaced (np.bincount sums in point order in
    float64; np.maximum.at from 0), 3x faster."""
    size = n * n
    sums = np.zeros(size)
    counts = np.zeros(size, dtype=np.int64)
    top = np.zeros(size, dtype=np.float32)
    half, zero = np.float32(n // 2), np.float32(0.0)
    all_finite, used = True, 0
    for k in range(points.shape[0]):
        x, y, z = points[k, 0], points[k, 1], points[k, 2]
        if not np.isfinite(x + y + z):             # NaN or inf in any coordinate makes the sum non-finite
            continue
        row, col = np.floor(x * inv_beta) + half, np.floor(y * inv_beta) + half
        if not (0 <= row < n and 0 <= col < n):
            continue                               # off the map
        if box[0] <= x <= box[1] and box[2] <= y <= box[3] and box[4] <= z <= box[5]:
            continue                               # the robot's own body and legs
        cell = int(row) * n + int(col)
        used += 1
        top[cell] = max(top[cell], z - ground_z)
        intensity = points[k, 3]
        if np.isfinite(intensity):
            sums[cell] += np.float64(min(max(intensity, zero), intensity_max))
            counts[cell] += 1
        else:
            all_finite = False
    return sums, counts, top, all_finite, used


def _scale_intensity(sums, n, beta, full_scale):
    # Eq. 4: C_i(l, m) = sum(i_j) / beta^2, then a fixed linear scale to [0, 100], clipped.
    per_m2 = sums * (1.0 / (beta * beta))
    return np.minimum(per_m2 * (MAP_MAX / full_scale), MAP_MAX).astype(np.float32).reshape(n, n)


def _mean_intensity(sums, counts, n):
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = sums / counts
    mean[counts == 0] = np.nan
    return mean.astype(np.float32).reshape(n, n)


def _height(top, n, full_scale_m):
    # Eq. 5: C_h(l, m) = max z_j, measured from the ground under the robot, clipped to [0, full scale] -> [0, 100].
    # ``top`` starts from 0 (_bin_kernel), so empty cells are 0 and below-ground returns 0.
    return (np.minimum(top, np.float32(full_scale_m)) * np.float32(MAP_MAX / full_scale_m)).reshape(n, n)


def intensity_map(points: np.ndarray, n: int = _DEFAULTS.map_size, beta: float = _DEFAULTS.cell_size_m, *,
                  full_scale: float = _DEFAULTS.intensity_full_scale,
                  robot_box: RobotBoxConfig | None = None) -> np.ndarray:
    """Eq. 4 intensity cost map (n, n) float32 in [0, 100] from points (N, 4) body frame x, y, z (m), intensity.

    ``full_scale`` is the eq.-4 value (intensity units per m^2) that maps to 100. NaN intensities are left out
    (and warned about): use ``compute_cost_maps`` to get the ``intensity_valid`` flag.
    """
    sums, _, _, _, _ = _bin_scan(points, n, beta, robot_box or _DEFAULTS.robot_box)
    return _scale_intensity(sums, n, beta, full_scale)


def mean_intensity_map(points: np.ndarray, n: int = _DEFAULTS.map_size, beta: float = _DEFAULTS.cell_size_m, *,
                       robot_box: RobotBoxConfig | None = None) -> np.ndarray:
    """Mean return intensity per cell (n, n) float32 on 0..255; NaN where a cell has no return with intensity.

    The context switch (eq. 11) compares this with [0.5, 0.75] * i_m, i_m = 255.
    """
    sums, counts, _, _, _ = _bin_scan(points, n, beta, robot_box or _DEFAULTS.robot_box)
    return _mean_intensity(sums, counts, n)


def height_map(points: np.ndarray, n: int = _DEFAULTS.map_size, beta: float = _DEFAULTS.cell_size_m,
               ground_z: float = _DEFAULTS.ground_z_m, *, full_scale_m: float = _DEFAULTS.height_full_scale_m,
               robot_box: RobotBoxConfig | None = None) -> np.ndarray:
    """Eq. 5 height cost map (n, n) float32 in [0, 100]: max (z - ground_z) per cell, clipped to
    [0, full_scale_m] and scaled by 100 / full_scale_m; 0 where a cell has no return."""
    _, _, top, _, _ = _bin_scan(points, n, beta, robot_box or _DEFAULTS.robot_box, ground_z)
    return _height(top, n, full_scale_m)


def scan_cost_maps(scan, config: PerceptionConfig) -> CostMaps:
    """``compute_cost_maps`` of a Scan, at its own azimuth step (None: no scan, empty maps): the one call the loop's
    perception, the recorder and the collector share."""
    if scan is None:
        return compute_cost_maps(np.empty((0, 4), dtype=np.float32), config)
    return compute_cost_maps(scan.points, config, scan.azimuth_step_deg)


def compute_cost_maps(points: np.ndarray, config: PerceptionConfig, azimuth_step_deg: float | None = None) -> CostMaps:
    """All scan maps at once (one binning pass), with the intensity-validity flag. What Perception uses.

    ``azimuth_step_deg``: the sweep's angle between a ring's firings (Scan.azimuth_step_deg). Given, the eq.-4 sums
    are scaled by it / ``config.intensity_reference_azimuth_step_deg`` (twice the firings, half the weight each);
    None leaves them as they are."""
    n, beta = config.map_size, config.cell_size_m
    sums, counts, top, all_finite, used = _bin_scan(points, n, beta, config.robot_box, config.ground_z_m)
    full_scale = config.intensity_full_scale
    if azimuth_step_deg is not None:      # the reference step itself gives a factor of exactly 1.0
        full_scale *= config.intensity_reference_azimuth_step_deg / azimuth_step_deg
    mean = _mean_intensity(sums, counts, n)
    if config.intensity_map == "mean":     # the reflectance alone (PerceptionConfig.intensity_map)
        intensity = np.nan_to_num(mean, nan=0.0) * np.float32(MAP_MAX / INTENSITY_MAX)
    else:
        intensity = _scale_intensity(sums, n, beta, full_scale)
    return CostMaps(
        intensity=intensity,
        height=_height(top, n, config.height_full_scale_m),
        mean_intensity=mean,
        intensity_valid=all_finite,
        points_used=used,
    )


def goal_maps(goals_body: np.ndarray, d_tot: np.ndarray, n: int = _DEFAULTS.map_size,
              beta: float = _DEFAULTS.cell_size_m, alpha_g: float = _DEFAULTS.goal_weight) -> np.ndarray:
    """Eq. 6 goal cost maps for a batch: (B, n, n) float32 in [0, 100].

    C_g(l, m) = alpha_g * |goal - centre(l, m)| / d_tot, clipped to [0, 100]. Distances are measured from cell
    CENTRES (the paper's x_{l,m} is a cell corner; the centre keeps the map symmetric about the goal). With the
    default alpha_g = 100 a cell reads 100 at d_tot or more from the goal and 0 on it, so at the start of a run the
    robot's own cell reads about 100 and the map falls towards the goal.

    Args:
        goals_body: (B, 2) goal positions in the body frame (m).
        d_tot: (B,) total start-to-goal distance (m); floored at one cell size so a start on the goal is defined.
    """
    goals = np.asarray(goals_body, dtype=np.float64).reshape(-1, 2)
    d = np.maximum(np.asarray(d_tot, dtype=np.float64).reshape(-1), beta)
    if d.shape[0] != goals.shape[0]:
        raise ValueError(f"goal_maps: {goals.shape[0]} goals but {d.shape[0]} d_tot values")
    xs, ys = cell_centers(n, beta)
    # Offsets in float64 (goals can be far), the (B, n, n) work in float32 (the offline-RL sampler's batches).
    dx = (goals[:, 0, None] - xs[None, :]).astype(np.float32)[:, :, None]     # (B, n, 1)
    dy = (goals[:, 1, None] - ys[None, :]).astype(np.float32)[:, None, :]     # (B, 1, n)
    scale = (alpha_g / d).astype(np.float32)[:, None, None]
    out = np.square(dx) + np.square(dy)
    np.sqrt(out, out=out)
    out *= scale
    return np.minimum(out, np.float32(MAP_MAX), out=out)


def goal_map(goal_body_xy: np.ndarray, d_tot: float, n: int = _DEFAULTS.map_size,
             beta: float = _DEFAULTS.cell_size_m, alpha_g: float = _DEFAULTS.goal_weight) -> np.ndarray:
    """Eq. 6 goal cost map (n, n) float32 in [0, 100] for one goal (2,) in the body frame; see ``goal_maps``."""
    return goal_maps(np.asarray(goal_body_xy, dtype=np.float64).reshape(1, 2), np.array([d_tot]), n, beta,
                     alpha_g)[0]


def world_to_body(xy_world: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """Odom/world-frame point(s) (..., 2) into the body frame of a robot at pose (x, y, yaw)."""
    p = np.asarray(xy_world, dtype=np.float64)
    dx, dy = p[..., 0] - x, p[..., 1] - y
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)
