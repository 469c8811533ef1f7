"""Scorer registry: ``make_scorer(name, config, model_path=None)``.

Built-in: ``dwa`` (classical Dynamic Window Approach baseline) and ``goal`` (progress toward the goal; smoke tests).
Learned scorers live in their own modules, imported only when asked for (torch stays out of a DWA run):
- ``vapor`` and its ablations (any name starting with ``vapor``): spot_vapor.control.scorers.vapor
- end-to-end policies ``cql-sac``, ``iql``, ``bc``: spot_vapor.control.scorers.policy

Each learned-scorer module defines ``build(name: str, config: Config, model_path: str | None) -> Scorer`` and
raises ConfigError (naming the checkpoint file) for a missing or incompatible model.

The model file's suffix picks the runtime: a ``.onnx`` critic (`spot-vapor export --format onnx`) runs the vapor
scorers on onnxruntime (spot_vapor.control.scorers.vapor_onnx), anything else is a torch model file.
"""

from __future__ import annotations

import importlib

from spot_vapor.control.scorers.base import Policy, Scorer, best_index, is_policy

BUILTIN = ("dwa", "goal")
LEARNED = {
    "vapor": "spot_vapor.control.scorers.vapor",
    "vapor-no-proprio": "spot_vapor.control.scorers.vapor",
    "vapor-no-attention": "spot_vapor.control.scorers.vapor",
    "cql-sac": "spot_vapor.control.scorers.policy",
    "iql": "spot_vapor.control.scorers.policy",
    "bc": "spot_vapor.control.scorers.policy",
}
SCORER_NAMES = BUILTIN + tuple(LEARNED)
ONNX_SUFFIX = ".onnx"
ONNX_MODULE = "spot_vapor.control.scorers.vapor_onnx"


class UnknownScorerError(ValueError):
    """The scorer name is not one this build knows."""


def make_scorer(name: str, config, model_path: str | None = None) -> Scorer:
    """Build the scorer ``name`` from the whole ``Config`` (scorers read ``config.control`` and perception sizes).

    A model file given to a built-in scorer, which has none to load, is a ConfigError naming the file."""
    if name in BUILTIN and model_path:
        from spot_vapor.config import ConfigError

        raise ConfigError(str(model_path), "", f"the {name} planner takes no model file (only the learned ones do: "
                                               f"{', '.join(LEARNED)})")
    if name == "dwa":
        from spot_vapor.control.scorers.dwa import DwaScorer

        return DwaScorer(config)
    if name == "goal":
        from spot_vapor.control.scorers.goal import GoalScorer

        return GoalScorer(config)
    module_name = LEARNED.get(name) or (LEARNED["vapor"] if name.startswith("vapor") else None)
    if module_name is None:
        raise UnknownScorerError(f"unknown planner/scorer {name!r}; known: {', '.join(SCORER_NAMES)}")
    if model_path and str(model_path).lower().endswith(ONNX_SUFFIX):
        if module_name != LEARNED["vapor"]:
            from spot_vapor.config import ConfigError

            raise ConfigError(str(model_path), "", f"only the vapor critics run from ONNX files; {name} needs its "
                                                   f"torch model file (.pt)")
        module_name = ONNX_MODULE
    return importlib.import_module(module_name).build(name, config, model_path)


__all__ = ["Scorer", "Policy", "is_policy", "best_index", "make_scorer", "SCORER_NAMES", "UnknownScorerError"]
