"""Datasets as Minari datasets: `spot-vapor dataset --format minari` writes the .npz's episodes as SpotVapor-v0 steps,
`minari.load_dataset` loads them, the round trip gives the .npz's training batches, and `train --dataset minari:NAME`
trains from it. Synthetic logs written through the real RawLogWriter (tests/unit/test_dataset.py's)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from spot_vapor.cli import main
from spot_vapor.datasets.dataset import DatasetError, OfflineDataset
from support.logs import write_log as _write_log

NAME = "spot-vapor/test-v0"
# Maps of the synthetic logs' size, a few episodes per log (with standing-still transitions, which the Minari
# dataset holds as one-step episodes), tiny networks for the training run.
CONFIG = ("perception: {map_size: 16}\nlearning:\n  dataset: {episodes_per_run: 3, standing_fraction: 0.05}\n"
          "  batch_size: 16\n"
          "  network: {head_hidden: [32, 32], proprio_hidden: [16, 16], action_hidden: [16, 16]}\n"
          "  train: {checkpoint_every: 2, log_every: 1}\n")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One synthetic log made into a .npz and into the Minari dataset NAME with the same seed: (npz path, the
    Minari command's JSON summary, the configuration file). Minari's root is a folder of this module's."""
    import contextlib
    import io

    folder = tmp_path_factory.mktemp("minari")
    logs = folder / "logs"
    logs.mkdir()
    _write_log(logs / "run-0000.vlog", ticks=500)
    config = folder / "small.yaml"
    config.write_text(CONFIG)
    common = ["dataset", "--logs", str(logs), "--seed", "4", "--config", str(config)]
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("MINARI_DATASETS_PATH", str(folder / "root"))
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            assert main(common + ["--out", str(folder / "ds.npz")]) == 0
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            assert main(common + ["--format", "minari", "--out", NAME]) == 0
        yield folder / "ds.npz", json.loads(out.getvalue()), config


@pytest.fixture(autouse=True)
def minari_root(built, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(built[0].parent / "root"))


def test_the_minari_dataset_holds_the_npz_episodes_as_spot_vapor_steps(built):
    import minari

    npz_path, summary, _ = built
    npz = OfflineDataset.load(npz_path)
    data = minari.load_dataset(NAME)
    k = npz.meta["dataset_config"]["ticks_per_transition"]
    standing = npz.arrays["tick"] == npz.arrays["next_tick"]
    assert standing.any()
    # k chains per driven episode, and each standing-still transition an episode of one step, truncated
    assert data.total_episodes == summary["minari_episodes"] == sum(
        min(k, n) for n in np.bincount(npz.arrays["episode"][~standing])) + standing.sum()
    assert data.total_steps == len(npz) == summary["transitions"]
    assert data.spec.env_spec.id == "SpotVapor-v0" and data.spec.env_spec.kwargs["setting"] == "local"
    episode = data[0]
    rows = episode.infos["transition"][1:]
    a = npz.arrays
    assert episode.observations["maps"].shape == (len(rows) + 1, 3, 16, 16)
    np.testing.assert_array_equal(episode.observations["maps"][:-1, 0], a["intensity"][a["tick"][rows]])
    np.testing.assert_array_equal(episode.observations["goal"][:-1], a["goal"][rows])
    np.testing.assert_array_equal(episode.rewards, a["reward"][rows])
    np.testing.assert_array_equal(episode.terminations, a["done"][rows])
    assert episode.terminations[-1] and not episode.terminations[:-1].any() and not episode.truncations.any()
    np.testing.assert_array_equal(a["next_tick"][rows[:-1]], a["tick"][rows[1:]])     # a chain of steps
    np.testing.assert_allclose(episode.actions, a["action"][rows] * np.asarray(npz.meta["action_scale"]))
    # The environment it recovers has these spaces.
    env = data.recover_environment()
    assert env.observation_space["maps"].shape[-1] == 16 and env.action_space.contains(episode.actions[0])
    env.close()
    alone = data[data.total_episodes - 1]
    row = alone.infos["transition"][1:]
    assert standing[row].all() and len(row) == 1 and alone.truncations[-1] and not alone.terminations.any()
    np.testing.assert_array_equal(alone.observations["maps"][0], alone.observations["maps"][1])


def test_round_trip_gives_the_npz_training_batches(built):
    from spot_vapor.gym.minari_dataset import load_minari

    npz_path, _, _ = built
    npz, back = OfflineDataset.load(npz_path), load_minari(NAME)
    assert len(back) == len(npz)
    for mirror in (False, True):
        rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
        expected = npz.sample(64, rng_a, mirror=mirror, terminal_fraction=0.25)
        got = back.sample(64, rng_b, mirror=mirror, terminal_fraction=0.25)
        for field, value in vars(expected).items():
            assert torch.equal(getattr(got, field), value), field


def test_train_reads_a_minari_dataset(built, tmp_path, capsys):
    from spot_vapor.models.model_file import load_model_file

    _, _, config = built
    out = tmp_path / "run"
    assert main(["train", "--dataset", f"minari:{NAME}", "--algo", "cql-sac", "--out", str(out), "--updates", "2",
                 "--threads", "1", "--config", str(config), "--no-progress"]) == 0
    model = load_model_file(out / "model.pt")
    assert model.meta["dataset"]["path"] == f"minari:{NAME}" and model.meta["perception"]["map_size"] == 16


def test_minari_names_and_missing_datasets_are_clear_errors(built, tmp_path, capsys):
    logs = str(built[0].parent / "logs")
    assert main(["dataset", "--logs", logs, "--format", "minari", "--out", NAME]) == 2
    assert "exists already" in capsys.readouterr().err
    assert main(["dataset", "--logs", logs, "--format", "minari", "--out", "no version"]) == 2
    assert "not a Minari dataset id" in capsys.readouterr().err
    assert main(["train", "--dataset", "minari:spot-vapor/absent-v0", "--algo", "bc", "--out",
                 str(tmp_path / "r")]) == 2
    assert "minari:spot-vapor/absent-v0" in capsys.readouterr().err
    from spot_vapor.gym.minari_dataset import write_minari

    old = OfflineDataset.load(built[0])
    del old.arrays["velocity"]                       # a file built before the velocity was stored
    with pytest.raises(DatasetError, match="velocity"):
        write_minari(old, "spot-vapor/old-v0")
