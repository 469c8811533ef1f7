"""The `vapor` scorer on an exported critic (a `.onnx` file from `spot-vapor export`), run by onnxruntime: no torch.

The same contract as scorers/vapor.VaporScorer: the state encoded once, all K candidates scored in one call, (K,)
Q_min, higher is better. The graph (models/onnx_export.py) normalises the physical candidates itself. One thread,
as the tick is measured (`spot-vapor bench tick`: tick_vapor_onnx_ms beside tick_vapor_ms).

A file that is not such a graph is a ConfigError naming it: unreadable, not exported by spot-vapor (no metadata),
another format version, other inputs or outputs, another ablation than the scorer's, maps made another way than this
configuration makes them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from spot_vapor.config import ConfigError
from spot_vapor.control.scorers.base import Scorer
from spot_vapor.control.scorers.model_checks import check_vapor_model, vapor_ablation
from spot_vapor.models.onnx_format import INPUTS, ONNX_CRITIC_FORMAT, OUTPUT
from spot_vapor.perception.observation import network_inputs


class OnnxCritic:
    """An exported critic loaded for inference. ``meta``: the model file's metadata the export kept; ``path``."""

    def __init__(self, path: str | Path, threads: int = 1):
        try:
            import onnxruntime
        except ImportError:
            raise ConfigError(str(path), "", "ONNX critics need onnxruntime: pip install 'spot-vapor[onnx]'") from None
        self.path = str(path)
        if not Path(path).is_file():
            raise ConfigError(self.path, "", "no such model file")
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = int(threads)
        try:
            self.session = onnxruntime.InferenceSession(self.path, options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types for any unreadable graph
            raise ConfigError(self.path, "", f"not a readable ONNX model ({str(exc).splitlines()[0]})") from None
        props = self.session.get_modelmeta().custom_metadata_map
        if "format" not in props:
            raise ConfigError(self.path, "metadata.format", "not a spot-vapor critic (export one with `spot-vapor "
                                                            "export --format onnx`)")
        if props["format"] != ONNX_CRITIC_FORMAT:
            raise ConfigError(self.path, "metadata.format", f"expected {ONNX_CRITIC_FORMAT!r}, got "
                                                            f"{props['format']!r}")
        try:
            self.meta = json.loads(props["spot_vapor"])
            self.action_scale = np.asarray(self.meta["action_scale"], dtype=np.float32).reshape(3)
            self.map_size = int(self.meta["map_size"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(self.path, "metadata.spot_vapor", f"missing or malformed ({exc})") from None
        # A critic without the proprioception branch (ablation no-proprio) reads no S_p: its graph has no such input.
        expected = tuple(i for i in INPUTS if i != "stability" or self.meta.get("ablation") != "no-proprio")
        self.inputs = tuple(i.name for i in self.session.get_inputs())
        outputs = tuple(o.name for o in self.session.get_outputs())
        if self.inputs != expected or outputs != (OUTPUT,):
            raise ConfigError(self.path, "graph", f"expected inputs {list(expected)} and output {OUTPUT!r}, got "
                                                  f"{list(self.inputs)} and {list(outputs)}")

    def q(self, maps: np.ndarray, stability: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """maps (3, n, n), stability (2,) float32; candidates (K, 3) physical -> (K,) float32."""
        feeds = {"maps": maps[None], "stability": stability[None],
                 "candidates": np.ascontiguousarray(candidates, dtype=np.float32).reshape(-1, 3)}
        return self.session.run([OUTPUT], {name: feeds[name] for name in self.inputs})[0]


class OnnxVaporScorer(Scorer):
    def __init__(self, critic: OnnxCritic, name: str = "vapor"):
        self.critic, self.name = critic, name

    def score(self, obs, candidates: np.ndarray) -> np.ndarray:
        """(K, 3) physical candidates -> (K,) Q_min(s, a_k), state encoded once."""
        maps, prop = network_inputs(obs)
        return self.critic.q(maps, prop, candidates)

    def info(self) -> dict:
        m = self.critic.meta
        return {"scorer": self.name, "model": self.critic.path, "runtime": "onnxruntime", "algo": m.get("algo"),
                "ablation": m.get("ablation"), "updates": m.get("updates"), "q_head": m.get("critic_head")}


def build(name: str, config, model_path: str | None = None) -> OnnxVaporScorer:
    vapor_ablation(name)
    critic = OnnxCritic(model_path)
    check_vapor_model(name, critic, config)
    return OnnxVaporScorer(critic, name)
