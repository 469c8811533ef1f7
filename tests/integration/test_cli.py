"""Every command-line number gets a range check: an `error: --flag: ...` line and exit 2, before any work."""

import pytest

from spot_vapor.cli import main as cli_main


@pytest.mark.parametrize("argv, message", [
    (["drive", "--velocity", "1", "0", "0", "--duration", "0"], "error: --duration: must be > 0, got 0.0"),
    (["drive", "--velocity", "nan", "0", "0", "--duration", "1"], "error: --velocity: expected finite numbers"),
    (["drive", "--velocity", "1", "0", "0", "--duration", "1", "--seed", "-2"], "error: --seed: must be within"),
    (["collect", "--worlds", "0", "--minutes", "1", "--out", "x"], "error: --worlds: must be >= 1, got 0"),
    (["collect", "--worlds", "1", "--minutes", "inf", "--out", "x"], "error: --minutes: expected a finite number"),
    (["collect", "--worlds", "1", "--minutes", "1", "--workers", "0", "--out", "x"], "error: --workers: must be within"),
    (["collect", "--worlds", "1", "--minutes", "1", "--driver", "operator", "--near-misses", "-1", "--out", "x"],
     "error: --near-misses: must be >= 0, got -1.0"),
    (["dataset", "--logs", "x", "--out", "y.npz", "--episodes-per-run", "0"],
     "error: --episodes-per-run: must be >= 1, got 0"),
    (["dataset", "--logs", "x", "--out", "y.npz", "--seed", "-1"], "error: --seed: must be within [0, 4294967295]"),
    (["train", "--dataset", "x.npz", "--algo", "bc", "--out", "o", "--threads", "0"], "error: --threads: must be >= 1"),
    (["train", "--dataset", "x.npz", "--algo", "bc", "--out", "o", "--updates", "-5"], "error: --updates: must be >= 1"),
    (["eval", "--workers", "0"], "error: --workers: must be within [1, 1024], got 0"),
    (["eval", "--trials", "1000000000"], "error: --trials: must be within [1, 10000], got 1000000000"),
    (["collect", "--worlds", "1", "--minutes", "1", "--workers", "5000", "--out", "x"],
     "error: --workers: must be within [1, 1024]"),
    (["eval", "--methods", "dwa", "--seed", "-1"], "error: --seed: must be within"),
    (["emulate", "--port", "70000"], "error: --port: must be within [0, 65535], got 70000"),
    (["emulate", "--duration", "-1"], "error: --duration: must be > 0"),
    (["emulate", "--clock-offset", "nan"], "error: --clock-offset: expected a finite number, got nan"),
    (["record", "--hostname", "127.0.0.1", "--out", "x", "--rate-hz", "0"], "error: --rate-hz: must be within [0.5, 50]"),
    (["record", "--hostname", "127.0.0.1", "--out", "x", "--duration", "0"], "error: --duration: must be > 0"),
    (["import-bag", "x.bag", "--out", "x", "--rate-hz", "0"], "error: --rate-hz: must be within [0.5, 50]"),
    (["import-bag", "x.bag", "--out", "x", "--azimuth-step", "-0.2"], "error: --azimuth-step: must be > 0"),
    (["import-bag", "x.bag", "--out", "x", "--lidar-mount", "0", "0", "nan", "0", "0", "0"],
     "error: --lidar-mount: expected finite numbers"),
    (["eval", "--ray-address", "127.0.0.1:6379"], "error: --ray-address: only with --engine ray"),
    (["collect", "--worlds", "1", "--minutes", "1", "--out", "x", "--ray-address", "127.0.0.1:6379"],
     "error: --ray-address: only with --engine ray"),
])
def test_a_number_out_of_range_is_an_error_naming_the_flag(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli_main(argv) == 2
    assert capsys.readouterr().err.startswith(message)


def test_dataset_out_must_be_a_file_not_a_folder(capsys, tmp_path):
    assert cli_main(["dataset", "--logs", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith(f"error: {tmp_path}: is a folder: --out names the dataset file")


def test_a_folder_where_a_file_is_written_is_an_error_naming_it(capsys, tmp_path):
    """Any other file that cannot be written or read: the OSError's file and reason, exit 2."""
    assert cli_main(["world", "generate", "--seed", "1", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith(f"error: {tmp_path}: Is a directory")
