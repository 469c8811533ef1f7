"""The critic as an ONNX graph (`spot-vapor-critic-onnx/1`): what the `vapor` scorer computes in one tick.

Graph (one state, K candidates; K is free):
    inputs   maps        (1, 3, n, n) float32  [intensity, height, goal] in [0, 100] (perception's network_inputs)
             stability   (1, 2) float32        S_p (absent from a no-proprio critic's graph, which reads none)
             candidates  (K, 3) float32        vx, vy (m/s), wz (rad/s), body frame, physical units
    output   q           (K,) float32          Q_min(s, a_k), higher is better

inside: a_k = clip(candidate_k / action_scale, -1, 1); the state encoded once (the CBAM trunk and the S_p branch);
the Q head on the features broadcast over the K actions, reading the maps along each action's path where the critic
has one (networks.ActionPath, ONNX GridSample). The same numbers as scorers/vapor.VaporScorer.score (tested to
1e-4); the CBAM blocks are exported as their torch operations (networks.CBAM.forward_torch), which the numba kernel
of the tick equals.

Metadata (the graph's metadata_props): ``format`` and ``spot_vapor``, the JSON of the model file's algo, ablation,
map_size, action_scale, perception, network, updates, dataset, versions and source path: what the ONNX scorer
(control/scorers/vapor_onnx.py) checks against the configuration, as the torch scorer checks a model file.
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import torch

from spot_vapor.core.atomic import atomic_file
from spot_vapor.config import ConfigError
from spot_vapor.models.onnx_format import INPUTS, ONNX_CRITIC_FORMAT, OUTPUT
from spot_vapor.models.model_file import LoadedModel

OPSET = 17                       # GridSample (the action path) needs 16
META_KEYS = ("algo", "ablation", "map_size", "action_scale", "perception", "network", "updates", "dataset",
             "versions")


class TickCritic(torch.nn.Module):
    """The scorer's computation as one module: (maps (1, 3, n, n), stability (1, 2), candidates (K, 3)) -> (K,)."""

    def __init__(self, model: LoadedModel):
        super().__init__()
        self.critic = model.critic
        self.register_buffer("action_scale", torch.as_tensor(model.action_scale, dtype=torch.float32))

    def forward(self, maps: torch.Tensor, stability: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
        actions = torch.clamp(candidates / self.action_scale, -1.0, 1.0)[None]          # (1, K, 3)
        features = self.critic.encode(maps, stability)                                   # (1, F)
        return self.critic.q(features, actions, 0, maps)[0]                              # (K,)


def export_critic(model: LoadedModel, out_path: str | Path) -> Path:
    """Write ``model``'s critic as an ONNX file at ``out_path`` (atomically); ConfigError naming the model file when
    it has no critic, or ``--out`` when onnx is not installed."""
    try:
        import onnx
    except ImportError:
        raise ConfigError("--format", "", "exporting to ONNX needs the onnx package: pip install 'spot-vapor[onnx]'") \
            from None
    if model.critic is None:
        raise ConfigError(model.path, "critic", f"a {model.algo} model has no critic to export")
    n = int(model.meta["map_size"])
    tick = TickCritic(model).eval()
    example = (torch.zeros(1, 3, n, n), torch.zeros(1, 2), torch.zeros(7, 3))
    buffer = io.BytesIO()
    with torch.no_grad(), warnings.catch_warnings():
        # The TorchScript-tracing exporter: this small fixed graph needs none of the dynamo exporter's reach, and
        # it brings no further package (onnxscript) with it; torch warns that it is the older one. Tracing also warns
        # that the encoder's batch-size branch (networks.MapEncoder.forward) is fixed: one state, as intended.
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"torch\.onnx|spot_vapor")
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        torch.onnx.export(tick, example, buffer, dynamo=False, opset_version=OPSET, input_names=list(INPUTS),
                          output_names=[OUTPUT], dynamic_axes={"candidates": {0: "K"}, OUTPUT: {0: "K"}})
    graph = onnx.load_from_string(buffer.getvalue())
    meta = {key: model.meta.get(key) for key in META_KEYS}
    meta.update(source=str(model.path), critic_head=(model.meta.get("critic") or {}).get("head"))
    for key, value in (("format", ONNX_CRITIC_FORMAT), ("spot_vapor", json.dumps(meta, sort_keys=True))):
        entry = graph.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(graph)
    out_path = Path(out_path)
    with atomic_file(out_path, "wb", fsync=True) as fh:
        fh.write(graph.SerializeToString())
    return out_path
