"""The shipped S_p model (spot_vapor/data/stability_pca.json): fitted on simulated driving over bare ground, grass,
bushes and vines until a model fitted on real logs replaces it. perception/stability.py holds the model and the
features; this drives the simulator to collect them.

    python -m spot_vapor.collection.stability_fit      # refit and write the shipped model
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from spot_vapor.perception.stability import (DEFAULT_MODEL_PATH, NUM_FEATURES, StabilityModel, fit_stability_model,
                                             stability_features)

DEFAULT_FIT_WORLDS = ("test-bare", "test-grass", "test-bush", "test-vine")
# (vx m/s, vy m/s, wz rad/s, seconds): walking, turning on the spot, arcs, sideways and backwards, so the PCA sees
# every gait the planner can command (holonomic and non-holonomic).
DEFAULT_DRIVE_PATTERN = (
    (0.0, 0.0, 0.0, 1.0),
    (0.5, 0.0, 0.0, 3.0),
    (0.0, 0.0, 0.6, 2.0),
    (0.4, 0.0, -0.5, 2.0),
    (0.0, 0.3, 0.0, 2.0),
    (-0.3, 0.0, 0.0, 2.0),
    (0.3, -0.2, 0.3, 2.0),
)


def drive_and_record(world_name: str, pattern=DEFAULT_DRIVE_PATTERN, seed: int = 0, rate_hz: float = 10.0,
                     sim_config=None) -> np.ndarray:
    """Drive the simulator through ``pattern`` in a bundled world (or world file) and return the (T, 13) feature
    rows, one per tick at ``rate_hz``, as the live loop would see them."""
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.sim.world import load_world, resolve_world

    world = load_world(resolve_world(world_name))
    dt = 1.0 / rate_hz
    rows = []
    with SimBackend(world, sim_config, seed=seed) as backend:
        backend.stand()
        for vx, vy, wz, seconds in pattern:
            for _ in range(max(1, int(round(seconds * rate_hz)))):
                backend.send_velocity(vx, vy, wz, 0.5)
                backend.sleep(dt)
                rows.append(stability_features(backend.read_state()))
    return np.asarray(rows, dtype=np.float64).reshape(-1, NUM_FEATURES)


def fit_default_stability_model(path: str | Path | None = DEFAULT_MODEL_PATH, seed: int = 0,
                                worlds=DEFAULT_FIT_WORLDS, pattern=DEFAULT_DRIVE_PATTERN) -> StabilityModel:
    """Fit the shipped model on simulated driving over bare ground, grass, bushes and vines; write it to ``path``
    (None: do not write). ``python -m spot_vapor.collection.stability_fit`` runs this."""
    per_world = [drive_and_record(name, pattern, seed=seed + k) for k, name in enumerate(worlds)]
    info = {
        "source": "simulated driving (fit_default_stability_model)",
        "worlds": list(worlds),
        "pattern": [list(step) for step in pattern],
        "rate_hz": 10.0,
        "seed": seed,
        "rows_per_world": [int(r.shape[0]) for r in per_world],
    }
    model = fit_stability_model(per_world, info=info)
    if path is not None:
        model.save(path)
    return model


if __name__ == "__main__":
    fitted = fit_default_stability_model()
    print(json.dumps({"written": str(DEFAULT_MODEL_PATH), "explained_variance": fitted.explained_variance.tolist(),
                      "info": fitted.info}, indent=1))
