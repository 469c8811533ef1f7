"""The context switch, eq. 11: holonomic (vx, vy, 0) versus non-holonomic (vx, 0, wz) planning.

Condition C (paper eq. 11): sqrt(s1^2 + s2^2) > Gamma, AND the intensity within A_2 lies in [0.5 i_m, 0.75 i_m].

How "within A_2" is read here (config ``control.context``): A_2 is the set of map cells whose centre lies within
``radius_m`` (1.5 m) of the robot. Of those, only the cells holding LiDAR returns count (``mean_intensity`` is NaN
where a cell has none). The intensity part holds when at least ``min_cells`` cells have returns and the fraction of
them whose mean intensity lies in [intensity_low * i_m, intensity_high * i_m] (inclusive) is >= ``min_fraction``.
The paper's "for all (l, m) in A_2" is min_fraction = 1.0; with the default 0.5 a few ground or trunk returns
do not veto a vine patch.

The stability part is strict (> Gamma), as in the paper.

No intensity (``obs.intensity_valid`` False, e.g. Spot's point-cloud service): the intensity part cannot be
evaluated. With ``no_intensity: stability`` (default) C is decided on the stability term alone; with
``nonholonomic`` the planner never switches. Either way a warning is logged once per switch object.

Hysteresis: after a mode change the mode is held for at least ``min_dwell_s`` of observation time, so the planner
does not chatter between planes on a noisy threshold. ``min_dwell_s: 0`` gives the raw condition every tick.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from spot_vapor.config.control import ContextConfig

log = logging.getLogger(__name__)


def a2_mask(n: int, cell_size_m: float, radius_m: float) -> np.ndarray:
    """(n, n) bool: cells (l, m) whose centre ((l - n/2 + 0.5) beta, (m - n/2 + 0.5) beta) is within radius_m."""
    c = (np.arange(n) - n / 2 + 0.5) * cell_size_m
    return (c[:, None] ** 2 + c[None, :] ** 2) <= radius_m ** 2 + 1e-12


@dataclass
class ContextDecision:
    holonomic: bool          # the mode to plan in this tick (after hysteresis)
    condition: bool          # condition C this tick (before hysteresis)
    stability_norm: float    # sqrt(s1^2 + s2^2)
    intensity_fraction: float  # fraction of A_2 cells with returns inside the band (NaN when not evaluable)
    cells_with_returns: int


class ContextSwitch:
    """Stateful eq. 11 switch. ``update(obs) -> ContextDecision``; ``reset()`` between trials."""

    def __init__(self, config: ContextConfig, cell_size_m: float):
        self.config = config
        self.cell_size_m = cell_size_m
        self._mask_cache: dict[int, np.ndarray] = {}
        self._warned = False
        self.reset()

    def reset(self) -> None:
        self.holonomic = False
        self._since: float | None = None

    def _mask(self, n: int) -> np.ndarray:
        if n not in self._mask_cache:
            self._mask_cache[n] = a2_mask(n, self.cell_size_m, self.config.radius_m)
        return self._mask_cache[n]

    def intensity_part(self, mean_intensity: np.ndarray) -> tuple[bool, float, int]:
        """(holds, fraction in band, cells with returns) over A_2."""
        cfg = self.config
        values = np.asarray(mean_intensity, dtype=np.float64)[self._mask(mean_intensity.shape[0])]
        values = values[np.isfinite(values)]
        if len(values) < cfg.min_cells:
            return False, float("nan") if len(values) == 0 else 0.0, int(len(values))
        lo, hi = cfg.intensity_low * cfg.intensity_max, cfg.intensity_high * cfg.intensity_max
        fraction = float(np.mean((values >= lo) & (values <= hi)))
        return fraction >= cfg.min_fraction, fraction, int(len(values))

    def condition(self, obs) -> ContextDecision:
        """Condition C for one observation, without hysteresis (``holonomic`` = C)."""
        s = np.asarray(obs.stability, dtype=np.float64).reshape(-1)[:2]
        norm = float(math.hypot(s[0], s[1])) if np.all(np.isfinite(s)) else float("nan")
        stable_part = bool(norm > self.config.gamma)  # NaN compares False: no switch on bad data
        if getattr(obs, "intensity_valid", True):
            inten, fraction, cells = self.intensity_part(obs.mean_intensity)
        else:
            if not self._warned:
                log.warning("scan has no intensity: context switch decides on the stability term only (%s)",
                            self.config.no_intensity)
                self._warned = True
            inten, fraction, cells = self.config.no_intensity == "stability", float("nan"), 0
        c = stable_part and inten
        return ContextDecision(c, c, norm, fraction, cells)

    def update(self, obs) -> ContextDecision:
        d = self.condition(obs)
        t = float(obs.time_s)
        if self._since is None:
            self._since = t
        if d.condition != self.holonomic and t - self._since >= self.config.min_dwell_s - 1e-9:
            self.holonomic = d.condition
            self._since = t
        d.holonomic = self.holonomic
        return d


def plans_holonomic(planning_mode: str, decision: ContextDecision) -> bool:
    """The plane to plan in: a scorer's fixed one (``planning_mode`` "holonomic" or "nonholonomic", scorers/base.py)
    or, for "context" and anything else, the switch's ``decision``."""
    return {"holonomic": True, "nonholonomic": False}.get(planning_mode, decision.holonomic)
