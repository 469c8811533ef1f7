"""Goal-conditioned offline-RL datasets: the file (`spot-vapor-dataset/2`) and its batch sampler. datasets/build.py
makes them from raw driving logs (paper section III.B).

Storage: maps and S_p are stored once per TICK (never per episode): ``intensity``, ``height`` (T, n, n) float16 in
[0, 100] exactly as perception made them when the log was written, ``prop`` (T, 2) float32 S_p computed here with
perception's StabilityTracker over the logged states, and in files built since the Gymnasium environment exists
``velocity`` (T, 3) float32, the measured body velocity vx, vy (m/s), wz (rad/s) (the environment's observation holds
it; gym/minari_dataset.py needs it, training does not). Per transition: global tick and next tick, goal (2,) in
the body frame at both ticks, d_tot, action (3,), reward, done, the unweighted reward terms (4,) and the episode
index. The sampler makes the goal maps per batch with perception's ``goal_maps`` (the same function the live loop
uses).

File: one .npz written atomically (temp + os.replace). ``meta`` (JSON inside the file) holds the format version, the
dataset / reward / perception configuration, the stability model, action_scale, counts, the source logs and any
skipped logs with the reason.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from spot_vapor.config import ConfigError

DATASET_FORMAT = "spot-vapor-dataset/2"      # /2: k-tick transitions, four reward terms

# Arrays every dataset file holds: name -> (dtype, trailing shape; "n" is the map size).
_TICK_ARRAYS = {"intensity": (np.float16, ("n", "n")), "height": (np.float16, ("n", "n")),
                "prop": (np.float32, (2,))}
# Tick arrays that older files of the same format lack (checked where present).
_OPTIONAL_TICK_ARRAYS = {"velocity": (np.float32, (3,))}
TRANSITION_ARRAYS = {"tick": (np.int64, ()), "next_tick": (np.int64, ()), "goal": (np.float32, (2,)),
                      "next_goal": (np.float32, (2,)), "d_tot": (np.float32, ()), "action": (np.float32, (3,)),
                      "reward": (np.float32, ()), "done": (np.bool_, ()), "reward_terms": (np.float32, (4,)),
                      "episode": (np.int64, ())}


class DatasetError(ConfigError):
    """A dataset file is missing, corrupt, of another format version, or inconsistent. Names the file."""


@dataclass
class Batch:
    """One sampled batch, torch float32 tensors on the CPU (move with ``.to(device)``).

    maps, next_maps: (B, 3, n, n) channels (intensity, height, goal) in [0, 100].
    prop, next_prop: (B, 2) S_p = [var PC1, var PC2] (raw, not normalised).
    action: (B, 3) (vx, vy, wz) / action_scale, in [-1, 1].
    reward: (B,). done: (B,) 1.0 where s' is terminal (goal reached or collision), else 0.0.
    """

    maps: torch.Tensor
    prop: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_maps: torch.Tensor
    next_prop: torch.Tensor
    done: torch.Tensor

    def to(self, device) -> "Batch":
        return Batch(**{k: v.to(device, non_blocking=True) for k, v in vars(self).items()})


class OfflineDataset:
    """A loaded dataset. ``len(ds)`` transitions; ``ds.sample(batch_size, rng)`` -> Batch; ``ds.meta`` dict;
    ``ds.action_scale`` (3,) float32 (m/s, m/s, rad/s per unit action)."""

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict[str, Any], source: str = "<memory>"):
        self.source = source
        self.meta = meta
        _check_arrays(arrays, meta, source)
        self.arrays = arrays
        self.action_scale = np.asarray(meta["action_scale"], dtype=np.float32)
        perception = meta["perception"]
        self.map_size = int(perception["map_size"])
        self.cell_size_m = float(perception["cell_size_m"])
        self.goal_weight = float(perception["goal_weight"])
        # Maps stay float16 in memory (half the RAM); batches are gathered and converted by torch.
        self._intensity = arrays["intensity"]
        self._height = arrays["height"]
        self._prop = arrays["prop"].astype(np.float32)
        self._intensity_t = torch.from_numpy(self._intensity)
        self._height_t = torch.from_numpy(self._height)
        self._terminal_idx: dict[str, np.ndarray] = {}   # terminal kind -> indices of those transitions, on first use

    def __len__(self) -> int:
        return int(self.arrays["tick"].shape[0])

    @classmethod
    def load(cls, path: str | Path) -> "OfflineDataset":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as npz:
                if "meta_json" not in npz.files:
                    raise DatasetError(str(path), "meta_json", "not a spot-vapor dataset (no meta record)")
                meta = json.loads(bytes(npz["meta_json"]).decode("utf-8"))
                if meta.get("format") != DATASET_FORMAT:
                    raise DatasetError(str(path), "format",
                                       f"expected {DATASET_FORMAT!r}, got {meta.get('format')!r}")
                arrays = {name: npz[name] for name in (*_TICK_ARRAYS, *_OPTIONAL_TICK_ARRAYS, *TRANSITION_ARRAYS)
                          if name in npz.files}
        except DatasetError:
            raise
        except FileNotFoundError:
            raise DatasetError(str(path), "", "no such dataset file") from None
        except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, UnicodeDecodeError) as exc:
            raise DatasetError(str(path), "", f"corrupt or unreadable dataset file ({exc})") from None
        return cls(arrays, meta, str(path))

    def goal_maps(self, goals_body: np.ndarray, d_tot: np.ndarray) -> np.ndarray:
        """(B, n, n) float32 goal maps (eq. 6) made by perception's goal_maps with this dataset's parameters."""
        from spot_vapor.perception.costmaps import goal_maps

        return goal_maps(goals_body, d_tot, self.map_size, self.cell_size_m, self.goal_weight)

    def _maps(self, ticks: np.ndarray, goals: np.ndarray, d_tot: np.ndarray) -> torch.Tensor:
        """(B, 3, n, n) float32 state maps of ``ticks`` with the goal maps of ``goals`` (B, 2) / ``d_tot`` (B,)."""
        n = self.map_size
        t = torch.from_numpy(np.asarray(ticks, dtype=np.int64))
        out = torch.empty((len(ticks), 3, n, n), dtype=torch.float32)
        # torch's float16 -> float32 gather is ~10x faster than numpy's.
        out[:, 0] = self._intensity_t.index_select(0, t)
        out[:, 1] = self._height_t.index_select(0, t)
        out[:, 2] = torch.from_numpy(self.goal_maps(goals, d_tot))
        return out

    def terminal_indices(self, kind: str = "any") -> np.ndarray:
        """Indices of the terminal transitions: "any" (done), or "collision" (done with the goal not reached at s',
        i.e. farther than the reward config's d_th_m: the episode ended in contact with a solid). The dataset does
        not store why an episode ended, so this reads it from the geometry; a contact within d_th_m of the goal
        (rare: the builder then applies both the arrival reward and the penalty) counts as an arrival here."""
        if kind not in self._terminal_idx:
            done = np.asarray(self.arrays["done"], dtype=bool)
            if kind == "collision":
                d_th = (self.meta.get("reward_config") or {}).get("d_th_m")
                if d_th is None:
                    raise DatasetError(self.source, "meta_json.reward_config.d_th_m",
                                       "missing: cannot tell collisions from goal arrivals")
                d_th = float(d_th)
                done = done & (np.linalg.norm(self.arrays["next_goal"], axis=1) > d_th)
            elif kind != "any":
                raise ValueError(f"unknown terminal kind {kind!r}")
            self._terminal_idx[kind] = np.flatnonzero(done)
        return self._terminal_idx[kind]

    def sample(self, batch_size: int, rng: np.random.Generator, mirror: bool = False,
               terminal_fraction: float = 0.0, terminal_kind: str = "any") -> Batch:
        """Uniformly sample ``batch_size`` transitions (with replacement) using ``rng``; with ``mirror``, each one is
        mirrored left-right with probability 1/2 (see ``batch``). With ``terminal_fraction`` > 0, that share of the
        batch (rounded) is drawn uniformly from the terminal transitions of ``terminal_kind`` instead (see
        ``terminal_indices``), and a dataset without any is an error; 0 draws exactly what it drew before the
        option existed."""
        if len(self) == 0:
            raise DatasetError(self.source, "", "dataset holds no transitions")
        idx = rng.integers(0, len(self), size=int(batch_size))
        n_terminal = int(round(terminal_fraction * batch_size))
        if n_terminal:
            terminal = self.terminal_indices(terminal_kind)
            if not len(terminal):
                which = "(goal reached or collision)" if terminal_kind == "any" else "ending in a collision"
                raise DatasetError(self.source, "done", f"holds no terminal transitions {which} for "
                                   f"learning.train.terminal_fraction {terminal_fraction} "
                                   f"(terminal_kind {terminal_kind}) to draw from")
            idx[:n_terminal] = terminal[rng.integers(0, len(terminal), size=n_terminal)]
        flip = rng.random(len(idx)) < 0.5 if mirror else None
        return self.batch(idx, flip)

    def batch(self, idx: np.ndarray, mirror: np.ndarray | None = None) -> Batch:
        """The Batch of the transitions ``idx`` (B,) int, in that order. ``mirror`` (B,) bool: those transitions are
        reflected across the body x axis (y -> -y): intensity and height maps flipped along their y axis (cell m ->
        n - 1 - m, exact for the centred grid), goals' y negated (so the goal maps are flipped too), actions' vy and
        wz negated; S_p, rewards and done are unchanged (vegetation and the reward have no handedness)."""
        a = self.arrays
        idx = np.asarray(idx, dtype=np.int64)
        t, tn, d_tot = a["tick"][idx], a["next_tick"][idx], a["d_tot"][idx]
        both = np.concatenate([t, tn])
        goals = np.concatenate([a["goal"][idx], a["next_goal"][idx]])
        action = np.array(a["action"][idx], dtype=np.float32)
        flipped = np.flatnonzero(np.concatenate([mirror, mirror])) if mirror is not None else np.zeros(0, np.int64)
        if flipped.size:                          # rows of s and s' to reflect
            goals[flipped, 1] *= -1.0
            action[mirror, 1:] *= -1.0
        # One goal_maps call for s and s' together: half the per-call overhead.
        maps = self._maps(both, goals, np.concatenate([d_tot, d_tot]))
        if flipped.size:
            rows = torch.from_numpy(flipped)
            maps[rows, :2] = maps[rows, :2].flip(-1)
        prop = self._prop[both]
        b = len(idx)
        return Batch(
            maps=maps[:b],
            prop=torch.from_numpy(prop[:b]),
            action=torch.from_numpy(action),
            reward=torch.from_numpy(np.ascontiguousarray(a["reward"][idx], dtype=np.float32)),
            next_maps=maps[b:],
            next_prop=torch.from_numpy(prop[b:]),
            done=torch.from_numpy(a["done"][idx].astype(np.float32)),
        )

    def save(self, path: str | Path) -> None:
        save_dataset(path, self.arrays, self.meta)


def _check_arrays(arrays: dict[str, np.ndarray], meta: dict[str, Any], source: str) -> None:
    """Every array present with the documented dtype and shape, indices in range: else DatasetError."""
    try:
        n = int(meta["perception"]["map_size"])
        if len(meta["action_scale"]) != 3:
            raise ValueError("action_scale must have 3 entries")
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetError(source, "meta", f"incomplete dataset metadata ({exc})") from None
    lengths = {}
    optional = {name: spec for name, spec in _OPTIONAL_TICK_ARRAYS.items() if name in arrays}
    for group, spec in (("ticks", {**_TICK_ARRAYS, **optional}), ("transitions", TRANSITION_ARRAYS)):
        for name, (dtype, trailing) in spec.items():
            if name not in arrays:
                raise DatasetError(source, name, "array missing")
            arr = arrays[name]
            want = tuple(n if d == "n" else d for d in trailing)
            if arr.dtype != np.dtype(dtype) or arr.shape[1:] != want:
                raise DatasetError(source, name, f"expected {np.dtype(dtype)} (*, {want}), got {arr.dtype} {arr.shape}")
            lengths.setdefault(group, arr.shape[0])
            if arr.shape[0] != lengths[group]:
                raise DatasetError(source, name, f"length {arr.shape[0]} != {lengths[group]} of the other {group}")
    n_ticks = lengths["ticks"]
    for name in ("tick", "next_tick"):
        ticks = arrays[name]
        if ticks.size and (ticks.min() < 0 or ticks.max() >= n_ticks):
            raise DatasetError(source, name, f"tick index out of range [0, {n_ticks})")


def save_dataset(path: str | Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Write arrays + meta to ``path`` atomically (temp file in the same directory, then os.replace)."""
    path = Path(path)
    _check_arrays(arrays, meta, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    meta_bytes = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, meta_json=meta_bytes, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)      # mkstemp makes 0600; a dataset is shared with the trainer and other users
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
