"""Whether a critic fits the scorer it is loaded for and the maps this configuration makes: shared by the torch
model files (scorers/vapor.py, scorers/policy.py) and the exported ONNX critics (scorers/vapor_onnx.py), without
importing either runtime."""

from __future__ import annotations

import numpy as np

from spot_vapor.config import ConfigError

# The vapor scorer names and the ablation each needs its model trained with.
ABLATION_OF = {"vapor": "none", "vapor-no-proprio": "no-proprio", "vapor-no-attention": "no-attention"}


def check_perception(model, config) -> None:
    """The model (anything with ``meta``, its training metadata, and ``path``: a LoadedModel, an ONNX critic) must
    have been trained on maps made the way this configuration makes them; else ConfigError naming the file."""
    trained = {"intensity_map": "sum", **(model.meta.get("perception") or {})}   # older files: eq. 4's sum
    live = config.perception
    keys = ("map_size", "cell_size_m", "goal_weight", "intensity_map")
    if trained["intensity_map"] == "sum":          # a mean map does not depend on eq. 4's scale
        keys += ("intensity_full_scale",)
    for key in keys:
        if key not in trained or not hasattr(live, key):
            continue
        value, wanted = getattr(live, key), trained[key]
        same = value == wanted if isinstance(wanted, str) else np.isclose(float(wanted), float(value))
        if not same:
            raise ConfigError(model.path, f"perception.{key}", f"model was trained with {wanted}, the "
                                                               f"configuration has {value}")


def vapor_ablation(name: str) -> str:
    """The ablation a vapor scorer ``name`` needs its model trained with; ConfigError naming --planner otherwise."""
    if name not in ABLATION_OF:
        raise ConfigError("--planner", "", f"unknown vapor variant {name!r}; known: {', '.join(ABLATION_OF)}")
    return ABLATION_OF[name]


def check_vapor_model(name: str, model, config) -> None:
    """A critic (``meta``, ``path``) for the vapor scorer ``name``: trained with its ablation, on maps made the way
    this configuration makes them; ConfigError naming the file otherwise."""
    want, ablation = vapor_ablation(name), model.meta.get("ablation")
    if ablation != want:
        raise ConfigError(model.path, "ablation", f"scorer {name!r} needs a model trained with ablation {want!r}, "
                                                  f"this one has {ablation!r}")
    check_perception(model, config)
