"""Training checkpoints (`spot-vapor-checkpoint/1`) and the atomic torch-file I/O the model file shares.

A checkpoint is one torch file holding everything a resumed run needs to continue exactly as if never interrupted:
the algorithm's networks, target networks, optimizers and torch.Generator, the numpy Generator that samples batches,
the update count, the learning configuration, the algorithm / ablation / seed / dataset it was started with, and the
format version. Written to a temp file in the same directory, then os.replace: a crash leaves the previous
checkpoint intact.
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from spot_vapor.core.atomic import atomic_file
from spot_vapor.config import ConfigError

CHECKPOINT_FORMAT = "spot-vapor-checkpoint/1"


class CheckpointError(ConfigError):
    """A checkpoint or model file is missing, corrupt, of another format version or does not fit. Names the file."""


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    with atomic_file(path, "wb", fsync=True) as f:
        torch.save(obj, f)


def read_torch_file(path: str | Path, expected_format: str, what: str, map_location="cpu") -> dict:
    """Load a torch file written by atomic_torch_save and check its ``format``; CheckpointError otherwise."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(str(path), "", f"no such {what} file")
    try:
        # weights_only: plain containers and tensors only, never arbitrary pickled code.
        data = torch.load(path, map_location=map_location, weights_only=True)
    except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError, zipfile.BadZipFile,
            AttributeError, KeyError, IndexError, TypeError) as exc:
        raise CheckpointError(str(path), "", f"corrupt or unreadable {what} file ({type(exc).__name__}: "
                                             f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if not isinstance(data, dict) or "format" not in data:
        raise CheckpointError(str(path), "format", f"not a spot-vapor {what} file (no format record)")
    if data["format"] != expected_format:
        raise CheckpointError(str(path), "format", f"expected {expected_format!r}, got {data['format']!r} "
                                                   f"(written by another version of spot-vapor)")
    return data


def save_checkpoint(path: str | Path, payload: dict) -> None:
    """``payload`` keys: algo, ablation, seed, dataset, learning (config dict), updates, algorithm (state dict),
    numpy_rng (bit-generator state)."""
    atomic_torch_save({"format": CHECKPOINT_FORMAT, **payload}, path)


def load_checkpoint(path: str | Path, map_location="cpu") -> dict:
    data = read_torch_file(path, CHECKPOINT_FORMAT, "checkpoint", map_location)
    for key in ("algo", "ablation", "seed", "learning", "updates", "algorithm", "numpy_rng"):
        if key not in data:
            raise CheckpointError(str(path), key, "missing from checkpoint")
    return data
