"""Proprioceptive stability S_p (paper section III.C.2, after PRO-Nav).

Per tick, a 13-value feature row from RobotState (``stability_features``):
    [fl.hx, fl.hy, fr.hx, fr.hy, hl.hx, hl.hy, hr.hx, hr.hy]  hip joint positions (rad)       8
    [load_fl, load_fr, load_hl, load_hr]                      per-leg load: the Euclidean norm
                                                              of the leg's hx, hy, kn joint
                                                              torques (N·m)                     4
    [battery_current_a]                                       (A, positive when discharging)   1
Only fields that every backend reports are used (joint_position, joint_load, battery_current_a); the
simulator's optional foot forces are not, so a model fitted in simulation applies to the robot's readings.

``StabilityModel`` is a StandardScaler + PCA(2), fitted once offline with scikit-learn (``fit_stability_model``)
and stored as plain arrays (``to_dict``/``from_dict``, format ``spot-vapor-stability-pca/1``); at run time the
projection is plain numpy and the model is never refitted.

Processing (the paper's "processed data", after PRO-Nav): each row is replaced by the causal moving mean of the
last ``smoothing_ticks`` rows (default 5 = 0.5 s at 10 Hz, about one trot cycle of 1.8-2.4 Hz) BEFORE the scaler
and the PCA, in fitting and at run time alike. Why: raw per-tick joint loads swing by +-25 N·m between stance and
swing, so without it PC1 is the trot's phase and S_p measures "walking", not terrain; measured in the simulator
(docs/perception.md), smoothing makes S_p on steady bare-ground walking ~0.1-0.3 against ~1-3 in bushes and ~1.5
for turning in vines. The smoothing length is part of the model file.

``StabilityTracker`` keeps the last ``window`` processed, projected rows; S_p = [var PC1, var PC2] (population
variance, ddof = 0) over them. Before ``min_samples`` rows have been pushed S_p is [0, 0]; between ``min_samples``
and ``window`` it is the variance over the rows there are (and the moving mean, too, averages what is there). The
same tracker serves the live loop (one push per tick) and offline dataset building (logged states pushed in
order); ``stability_series`` runs it over a logged sequence.
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from spot_vapor.core.atomic import atomic_file
from spot_vapor.config import ConfigError, read_text
from spot_vapor.core.types import JOINT_NAMES, LEGS, RobotState

STABILITY_FORMAT = "spot-vapor-stability-pca/1"
NUM_FEATURES = 13
DEFAULT_SMOOTHING_TICKS = 5
FEATURE_NAMES = (
    tuple(f"{leg}.{j}" for leg in LEGS for j in ("hx", "hy"))
    + tuple(f"load_{leg}" for leg in LEGS)
    + ("battery_current_a",)
)
_HIP_INDICES = np.array([JOINT_NAMES.index(f"{leg}.{j}") for leg in LEGS for j in ("hx", "hy")])
DEFAULT_MODEL_PATH = Path(__file__).resolve().parent.parent / "data" / "stability_pca.json"


class StabilityModelError(ConfigError):
    """A stability model file or dict is invalid; the message names the source and the key."""


def stability_features(state: RobotState) -> np.ndarray:
    """The 13-value feature row (float64) of one RobotState; order in FEATURE_NAMES."""
    position = np.asarray(state.joint_position, dtype=np.float64)
    load = np.asarray(state.joint_load, dtype=np.float64).reshape(len(LEGS), 3)
    row = np.empty(NUM_FEATURES, dtype=np.float64)
    row[:8] = position[_HIP_INDICES]
    row[8:12] = np.sqrt((load * load).sum(axis=1))
    row[12] = state.battery_current_a
    return row


@dataclass
class StabilityModel:
    """Moving mean over ``smoothing_ticks`` rows, then StandardScaler + PCA(2):
    z = ((smoothed_row - mean) / scale - pca_mean) @ components.T.

    Attributes:
        mean, scale: (13,) scaler statistics (scale > 0).
        pca_mean: (13,) PCA centring in scaled space (about zero after scaling).
        components: (2, 13) principal axes in scaled space.
        explained_variance: (2,) variance of the training data along each axis.
        smoothing_ticks: length of the causal moving mean applied to the feature rows (1 = none).
        info: free-form provenance (where the training rows came from, how many, the config that made them).
    """

    mean: np.ndarray
    scale: np.ndarray
    pca_mean: np.ndarray
    components: np.ndarray
    explained_variance: np.ndarray
    smoothing_ticks: int = DEFAULT_SMOOTHING_TICKS
    info: dict[str, Any] = field(default_factory=dict)

    def project(self, rows: np.ndarray) -> np.ndarray:
        """(T, 13) feature rows -> (T, 2) principal-component coordinates, row by row (no smoothing here; the
        projection is linear, so the tracker averages projections instead of rows)."""
        rows = np.asarray(rows, dtype=np.float64).reshape(-1, NUM_FEATURES)
        return ((rows - self.mean) / self.scale - self.pca_mean) @ self.components.T

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": STABILITY_FORMAT,
            "feature_names": list(FEATURE_NAMES),
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "pca_mean": self.pca_mean.tolist(),
            "components": self.components.tolist(),
            "explained_variance": self.explained_variance.tolist(),
            "smoothing_ticks": int(self.smoothing_ticks),
            "info": self.info,
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "<stability model>") -> "StabilityModel":
        if not isinstance(data, dict):
            raise StabilityModelError(source, "", "expected a JSON object")
        if data.get("format") != STABILITY_FORMAT:
            raise StabilityModelError(source, "format", f"expected {STABILITY_FORMAT!r}, got {data.get('format')!r}")
        if list(data.get("feature_names", [])) != list(FEATURE_NAMES):
            raise StabilityModelError(source, "feature_names", f"expected {list(FEATURE_NAMES)}")
        shapes = {"mean": (NUM_FEATURES,), "scale": (NUM_FEATURES,), "pca_mean": (NUM_FEATURES,),
                  "components": (2, NUM_FEATURES), "explained_variance": (2,)}
        arrays = {}
        for key, shape in shapes.items():
            try:
                value = np.asarray(data[key], dtype=np.float64)
            except KeyError:
                raise StabilityModelError(source, key, "required key is missing") from None
            except (TypeError, ValueError):
                raise StabilityModelError(source, key, "expected numbers") from None
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise StabilityModelError(source, key, f"expected {shape} finite numbers, got shape {value.shape}")
            arrays[key] = value
        if np.any(arrays["scale"] <= 0):
            raise StabilityModelError(source, "scale", "every value must be > 0")
        smoothing = data.get("smoothing_ticks")
        if isinstance(smoothing, bool) or not isinstance(smoothing, int) or smoothing < 1:
            raise StabilityModelError(source, "smoothing_ticks", f"expected an integer >= 1, got {smoothing!r}")
        info = data.get("info", {})
        return cls(smoothing_ticks=smoothing, info=info if isinstance(info, dict) else {"note": str(info)},
                   **arrays)

    def save(self, path: str | Path) -> None:
        """Write atomically (temp file + rename)."""
        with atomic_file(path, "w") as fh:
            json.dump(self.to_dict(), fh, indent=1)
            fh.write("\n")


def load_stability_model(path: str | Path | None = None) -> StabilityModel:
    """Load a model JSON; ``None`` or "" loads the shipped default spot_vapor/data/stability_pca.json."""
    path = Path(path) if path else DEFAULT_MODEL_PATH
    text = read_text(path, StabilityModelError, "stability model file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise StabilityModelError(str(path), "", f"invalid JSON at line {exc.lineno}: {exc.msg}") from None
    return StabilityModel.from_dict(data, str(path))


def moving_mean(rows: np.ndarray, ticks: int) -> np.ndarray:
    """Causal moving mean of (T, F) rows over the last ``ticks`` rows (fewer at the start), (T, F) float64.
    Non-finite rows are skipped first, as the tracker skips them."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, NUM_FEATURES)
    rows = rows[np.all(np.isfinite(rows), axis=1)]
    csum = np.vstack([np.zeros((1, rows.shape[1])), np.cumsum(rows, axis=0)])
    end = np.arange(1, rows.shape[0] + 1)
    start = np.maximum(end - ticks, 0)
    return (csum[end] - csum[start]) / (end - start)[:, None]


def fit_stability_model(feature_rows, info: dict[str, Any] | None = None,
                        smoothing_ticks: int = DEFAULT_SMOOTHING_TICKS) -> StabilityModel:
    """Fit StandardScaler + PCA(2) (scikit-learn) on feature rows: one (T, 13) array of consecutive ticks, or a
    list of such arrays (separate runs, smoothed separately so no moving mean spans two runs). T >= 3 in all."""
    from sklearn.decomposition import PCA
    from sklearn.preprocessing import StandardScaler

    sequences = feature_rows if isinstance(feature_rows, (list, tuple)) else [feature_rows]
    for seq in sequences:
        shape = np.shape(seq)
        if len(shape) != 2 or shape[1] != NUM_FEATURES:
            raise ValueError(f"fit_stability_model: expected (T, {NUM_FEATURES}) rows, got shape {shape}")
    if smoothing_ticks < 1:
        raise ValueError("fit_stability_model: smoothing_ticks must be >= 1")
    rows = np.vstack([moving_mean(seq, smoothing_ticks) for seq in sequences])
    if rows.shape[0] < 3:
        raise ValueError("fit_stability_model: need at least 3 finite rows")
    scaler = StandardScaler().fit(rows)
    scale = np.where(scaler.scale_ > 0, scaler.scale_, 1.0)  # a constant feature keeps scale 1
    pca = PCA(n_components=2).fit((rows - scaler.mean_) / scale)
    meta = {"rows": int(rows.shape[0]), "sequences": len(sequences)}
    meta.update(info or {})
    return StabilityModel(mean=scaler.mean_.copy(), scale=scale, pca_mean=pca.mean_.copy(),
                          components=pca.components_.copy(), explained_variance=pca.explained_variance_.copy(),
                          smoothing_ticks=int(smoothing_ticks), info=meta)


class StabilityTracker:
    """Sliding-window S_p = [var PC1, var PC2] (see the module docstring for the warm-up rule)."""

    def __init__(self, model: StabilityModel, window: int = 20, min_samples: int = 3):
        if window < min_samples or min_samples < 2:
            raise ValueError(f"StabilityTracker: need window >= min_samples >= 2, got {window}, {min_samples}")
        self.model, self.window, self.min_samples = model, int(window), int(min_samples)
        self._recent: deque[np.ndarray] = deque(maxlen=max(1, int(model.smoothing_ticks)))  # for the moving mean
        self._projected: deque[np.ndarray] = deque(maxlen=self.window)

    def reset(self) -> None:
        self._recent.clear()
        self._projected.clear()

    def __len__(self) -> int:
        return len(self._projected)

    def push(self, state: RobotState) -> None:
        self.push_features(stability_features(state))

    def push_features(self, row: np.ndarray) -> None:
        """Push one 13-value feature row. A non-finite row is skipped (S_p must stay finite)."""
        row = np.asarray(row, dtype=np.float64)
        if np.all(np.isfinite(row)):
            # Projection is linear: the mean of the last k projections is the projection of the moving mean.
            self._recent.append(self.model.project(row)[0])
            self._projected.append(np.mean(np.asarray(self._recent), axis=0))

    def features(self) -> np.ndarray:
        """S_p (2,) float32, >= 0."""
        if len(self._projected) < self.min_samples:
            return np.zeros(2, dtype=np.float32)
        return np.var(np.asarray(self._projected), axis=0).astype(np.float32)


def stability_series(model: StabilityModel, rows: Iterable[np.ndarray], window: int = 20,
                     min_samples: int = 3) -> np.ndarray:
    """S_p after each row of a logged sequence, (T, 2) float32: what the live tracker would have reported."""
    tracker = StabilityTracker(model, window, min_samples)
    out = []
    for row in rows:
        tracker.push_features(row)
        out.append(tracker.features())
    return np.asarray(out, dtype=np.float32).reshape(-1, 2)
