"""The critic exported to ONNX: `spot-vapor export` writes a graph that onnxruntime runs to the torch scores, the
vapor scorers pick it by its suffix, `run` drives a trial to the goal with it, and bad files are clear errors."""

from __future__ import annotations

import json
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from spot_vapor.cli import main
from spot_vapor.config import ConfigError, load_config
from spot_vapor.control.scorers import make_scorer
from spot_vapor.control.scorers.vapor import SHIPPED_MODELS

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The shipped critic and its no-proprio ablation exported with the command; (paths, the command's JSON)."""
    folder = tmp_path_factory.mktemp("onnx")
    paths, summaries = {}, {}
    for name in ("vapor", "vapor-no-proprio"):
        paths[name] = folder / f"{name}.onnx"
        with _stdout() as out:
            assert main(["export", "--model", str(SHIPPED_MODELS / f"{name}.pt"), "--format", "onnx",
                         "--out", str(paths[name])]) == 0
        summaries[name] = json.loads(out.getvalue())
    return paths, summaries


class _stdout:
    """Capture what the command prints (the fixture is module-scoped: no capsys)."""

    def __enter__(self):
        import io

        self.buffer, self.saved = io.StringIO(), sys.stdout
        sys.stdout = self.buffer
        return self.buffer

    def __exit__(self, *exc):
        sys.stdout = self.saved


@pytest.fixture(scope="module")
def scanned():
    """Observations of real scans: perception in vegetation test worlds, a few steps in each."""
    import gymnasium

    import spot_vapor.gym  # noqa: F401

    observations = []
    for world in ("test-vine", "test-tree-ahead"):
        env = gymnasium.make("SpotVapor-v0", world=world).unwrapped
        env.reset(seed=0)
        for _ in range(3):
            env.step((0.4, 0.0, 0.1))
            observations.append(env.last_observation)
        env.close()
    return observations


def _noise_maps(count, n=40):
    """Maps of uniform noise, half of the cells empty: steeper from cell to cell than any scan."""
    rng = np.random.default_rng(5)
    for _ in range(count):
        maps = rng.uniform(0, 100, (3, n, n)).astype(np.float32)
        maps[:, rng.random((n, n)) < 0.5] = 0.0
        yield SimpleNamespace(maps=maps, stability=rng.uniform(0, 3, 2).astype(np.float32))


@pytest.mark.parametrize("name", ["vapor", "vapor-no-proprio"])
def test_onnxruntime_reproduces_the_torch_critics_scores(exported, scanned, name):
    paths, summaries = exported
    assert summaries[name]["max_abs_diff"] < 1e-4 and summaries[name]["probe_candidates"] >= 200
    config = load_config()
    torch_scorer, onnx_scorer = make_scorer(name, config), make_scorer(name, config, str(paths[name]))
    assert type(onnx_scorer).__name__ == "OnnxVaporScorer" and onnx_scorer.info()["runtime"] == "onnxruntime"
    rng = np.random.default_rng(6)
    limits = np.array([0.7, 0.5, 0.7])
    spread = 0.0
    for i, obs in enumerate(scanned):
        k = (1, 7, 226, 500)[i % 4]
        candidates = (rng.uniform(-1.2, 1.2, (k, 3)) * limits).astype(np.float32)    # beyond the scale: clipped
        got = onnx_scorer.score(obs, candidates)
        assert got.shape == (k,)
        np.testing.assert_allclose(got, torch_scorer.score(obs, candidates), rtol=0, atol=1e-4)
        spread = max(spread, float(np.ptp(got)))
    assert spread > 0.1                       # the candidates are really told apart
    # Noise maps sample the grid far more steeply: the runtimes' last-bit differences grow, still under 1e-5 of Q.
    for obs in _noise_maps(3):
        candidates = (rng.uniform(-1.0, 1.0, (500, 3)) * limits).astype(np.float32)
        np.testing.assert_allclose(onnx_scorer.score(obs, candidates), torch_scorer.score(obs, candidates),
                                   rtol=1e-5, atol=1e-4)


def test_run_drives_a_trial_to_the_goal_with_the_onnx_critic(exported, capsys):
    paths, _ = exported
    code = main(["run", "--backend", "sim", "--world", "test-bare", "--planner", "vapor", "--model",
                 str(paths["vapor"]), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["outcome"] == "reached" and result["scorer"] == "vapor", result["message"]


def test_bad_onnx_files_and_uses_are_clear_errors_naming_the_file(exported, tmp_path):
    import onnx
    from onnx import TensorProto, helper

    paths, _ = exported
    config = load_config()
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"not a graph at all")
    foreign = tmp_path / "foreign.onnx"
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])
    graph = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "g", [x],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), str(foreign))
    for path, message in ((garbage, "not a readable ONNX model"), (foreign, "not a spot-vapor critic"),
                          (tmp_path / "missing.onnx", "no such model file")):
        with pytest.raises(ConfigError, match=message) as err:
            make_scorer("vapor", config, str(path))
        assert str(path) in str(err.value)
    with pytest.raises(ConfigError, match="ablation") as err:
        make_scorer("vapor-no-proprio", config, str(paths["vapor"]))
    assert str(paths["vapor"]) in str(err.value)
    with pytest.raises(ConfigError, match="only the vapor critics") as err:
        make_scorer("cql-sac", config, str(paths["vapor"]))
    small_maps = load_config(overrides={"perception.map_size": 32})
    with pytest.raises(ConfigError, match="map_size"):
        make_scorer("vapor", small_maps, str(paths["vapor"]))


def test_export_refuses_what_it_cannot_write(tmp_path, capsys):
    assert main(["export", "--format", "onnx", "--out", str(tmp_path / "critic.pt")]) == 2
    assert "critic.pt" in capsys.readouterr().err
    assert main(["export", "--model", str(SHIPPED_MODELS / "bc.pt"), "--format", "onnx",
                 "--out", str(tmp_path / "bc.onnx")]) == 2
    err = capsys.readouterr().err
    assert "bc.pt" in err and "no critic" in err and not (tmp_path / "bc.onnx").exists()
