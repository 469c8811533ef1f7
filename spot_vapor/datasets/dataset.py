"""Goal-conditioned offline-RL datasets: the file (`spot-vapor-dataset/2`), its batch sampler, and building it from
raw driving logs (paper section III.B).

Building (``build_dataset``): per run, ``episodes_per_run`` episodes, each a random start tick and a goal tick later
in the same run whose straight-line distance from the start position is 8-20 m (DatasetConfig). The episode's
ticks run from the start tick to the first tick within d_th of the goal (terminal, "reached") or the first tick in
contact with a solid object (terminal, "collision"), whichever comes first. With k = ticks_per_transition (5 = 0.5 s
at 10 Hz), a transition starts at every tick t of the episode and spans t -> t' = min(t + k, terminal tick):
    s  = (C_i(t), C_h(t), C_g(goal in body frame at t, d_tot); S_p(t))
    a  = mean commanded velocity over ticks t .. t'-1 / action_scale, clipped to [-1, 1] (measured velocity where
         a log has no command)
    r  = sum over ticks t+1 .. t' of eq. 7 + progress shaping at that tick (datasets/rewards.py), minus
         collision_penalty on a collision terminal
    s' = the same at t';  done = reached or collision at t'.
Standing still: a share ``standing_fraction`` of each episode's ticks also gets the transition of holding zero
velocity there for the k ticks: s' = s (the robot stays where it is and sees what it saw), a = 0, r = k x the tick's
eq. 7 with no progress and the simulator's standing current, never done. Driven logs almost never stand (0.2 % of the
operator data's actions are near zero), so without these Q(s, 0) is extrapolated, and a critic that overrates it
makes the robot freeze in front of obstacles. They follow each run's driven transitions and are the rows with
next_tick == tick.
The discount learning.gamma applies per transition. k = 1 gives one-tick transitions.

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
_TRANSITION_ARRAYS = {"tick": (np.int64, ()), "next_tick": (np.int64, ()), "goal": (np.float32, (2,)),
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
                arrays = {name: npz[name] for name in (*_TICK_ARRAYS, *_OPTIONAL_TICK_ARRAYS, *_TRANSITION_ARRAYS)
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


def synthetic_dataset(ticks: int = 2000, transitions: int = 10000, map_size: int = 40, seed: int = 0,
                      action_scale=(0.7, 0.5, 0.7)) -> OfflineDataset:
    """A random in-memory OfflineDataset with the real layout, for benchmarks and plumbing tests (not for learning:
    maps, goals, actions and rewards are noise)."""
    rng = np.random.default_rng(seed)
    n = int(map_size)
    tick = rng.integers(0, ticks - 1, transitions)
    goal = rng.uniform(-15, 15, (transitions, 2)).astype(np.float32)
    arrays = {
        "intensity": (rng.random((ticks, n, n)) * 100).astype(np.float16),
        "height": (rng.random((ticks, n, n)) * 100).astype(np.float16),
        "prop": rng.random((ticks, 2)).astype(np.float32),
        "tick": tick, "next_tick": tick + 1, "goal": goal, "next_goal": goal,
        "d_tot": rng.uniform(8, 20, transitions).astype(np.float32),
        "action": rng.uniform(-1, 1, (transitions, 3)).astype(np.float32),
        "reward": rng.normal(0, 1, transitions).astype(np.float32),
        "done": rng.random(transitions) < 0.01, "reward_terms": np.zeros((transitions, 4), np.float32),
        "episode": np.zeros(transitions, np.int64),
    }
    meta = {"format": DATASET_FORMAT, "synthetic": True, "action_scale": list(action_scale),
            "perception": {"map_size": n, "cell_size_m": 0.25, "goal_weight": 100.0}}
    return OfflineDataset(arrays, meta, "<synthetic>")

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
    for group, spec in (("ticks", {**_TICK_ARRAYS, **optional}), ("transitions", _TRANSITION_ARRAYS)):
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


# ---------------------------------------------------------------------------------------------------------------
# Building a dataset from raw logs
# ---------------------------------------------------------------------------------------------------------------

# Perception parameters that change what a logged map means: every log of one dataset must agree on them.
_MAP_KEYS = ("map_size", "cell_size_m", "intensity_map", "intensity_full_scale", "height_full_scale_m", "ground_z_m")
# Logs written before a key existed made their maps the way the code did then (eq. 4's sum; not today's default,
# which follows configs/default.yaml).
_MAP_KEY_DEFAULTS = {"intensity_map": "sum"}
# A gap of more than this between ticks (s) splits a log into segments; no episode spans a gap.
MAX_TICK_GAP_S = 0.5


def _map_params(perception: dict) -> list:
    return [perception.get(k) for k in _MAP_KEYS]


class DatasetBuildWarning(UserWarning):
    """A log was skipped (bad or truncated) or is odd; the summary and meta count and list it."""


@dataclass
class RunArrays:
    """What one raw log contributes: per-tick arrays (T, ...) and its episodes' transitions."""

    intensity: np.ndarray
    height: np.ndarray
    prop: np.ndarray
    velocity: np.ndarray
    transitions: dict[str, np.ndarray]
    episodes: int
    reached: int
    collisions: int
    measured_actions: int


def _stability_per_tick(log, model, window: int, min_samples: int) -> np.ndarray:
    """(T, 2) float32 S_p after each logged tick, with perception's StabilityTracker (reset at segment starts)."""
    from spot_vapor.perception.stability import StabilityTracker

    tracker = StabilityTracker(model, window, min_samples)
    out = np.zeros((len(log), 2), dtype=np.float32)
    times = log.ticks["time_s"]
    for i in range(len(log)):
        if i and not times[i] - times[i - 1] <= MAX_TICK_GAP_S:
            tracker.reset()
        tracker.push(log.state(i))
        out[i] = tracker.features()
    return out


def _standing_transitions(ticks: np.ndarray, goal_body: np.ndarray, d_g: np.ndarray, d_tot: float,
                          intensity_maps: np.ndarray, standing_current_a: float, masks: np.ndarray, rcfg, k: int,
                          episode: int) -> dict[str, np.ndarray]:
    """Standing-still transitions at ``ticks`` (m,) of one episode: s' = s, a = 0, and the reward of k ticks spent
    where s is: eq. 8 at the goal distance d_g (m,), eq. 9 on the tick's own intensity map, eq. 10 at the standing
    current, no progress, never terminal (the episode's ticks are all before its terminal one)."""
    from spot_vapor.datasets.rewards import total_reward

    m = len(ticks)
    r, terms = total_reward(d_g, np.full(m, d_tot), intensity_maps[ticks], np.full(m, standing_current_a),
                            np.zeros(m, bool), masks, rcfg, d_prev=d_g)
    return {"tick": ticks, "next_tick": ticks, "goal": goal_body.astype(np.float32),
            "next_goal": goal_body.astype(np.float32), "d_tot": np.full(m, d_tot, np.float32),
            "action": np.zeros((m, 3), np.float32), "reward": (k * r).astype(np.float32),
            "done": np.zeros(m, bool), "reward_terms": (k * terms).astype(np.float32),
            "episode": np.full(m, episode, np.int64)}


def episodes_from_log(log, rng: np.random.Generator, dcfg, rcfg, action_scale: np.ndarray, model, window: int,
                      min_samples: int, standing_rng: np.random.Generator | None = None,
                      standing_current_a: float = 0.0) -> RunArrays:
    """Goal-relabelled episodes of one log (see the module docstring). Tick indices are local to the log.
    ``standing_rng`` draws the ticks of the standing-still transitions (DatasetConfig.standing_fraction), apart from
    ``rng`` so that the driven transitions do not depend on them; ``standing_current_a`` is their eq. 10 current."""
    if standing_rng is None:
        standing_rng = np.random.default_rng(0)
    from spot_vapor.datasets.rewards import neighbourhood_masks, total_reward
    from spot_vapor.perception.costmaps import world_to_body

    t = log.ticks
    T = len(log)
    n = int(log.header["map"]["map_size"])
    beta = float(log.header["map"]["cell_size_m"])
    xy = t["pose"][:, :2].astype(np.float64)
    yaw = t["pose"][:, 2].astype(np.float64)
    collided = log.solid_contact
    current = t["battery_current_a"].astype(np.float64)
    has_maps = np.isfinite(t["scan_time_s"])
    gaps = np.concatenate([[0], (np.diff(t["time_s"]) > MAX_TICK_GAP_S).astype(np.int64)])
    segment = np.cumsum(gaps)

    cmd = t["cmd"].astype(np.float64)
    measured = ~np.all(np.isfinite(cmd), axis=1)
    cmd[measured] = t["vel"][measured]           # a log without commands: the measured velocity is the action
    actions = np.clip(cmd / action_scale, -1.0, 1.0).astype(np.float32)
    masks = neighbourhood_masks(n, beta, rcfg.veg_radii_m)

    k = int(dcfg.ticks_per_transition)
    parts: list[dict[str, np.ndarray]] = []
    reached = collisions = episodes = 0
    starts_ok = np.flatnonzero(has_maps[:-1] & ~collided[:-1]) if T > 1 else np.zeros(0, np.int64)
    attempts = 0
    while episodes < dcfg.episodes_per_run and attempts < 20 * dcfg.episodes_per_run and starts_ok.size:
        attempts += 1
        s = int(rng.choice(starts_ok))
        hi = min(T - 1, s + dcfg.max_episode_ticks)
        later = np.arange(s + 1, hi + 1)
        later = later[(segment[later] == segment[s]) & has_maps[later]]
        if not later.size:
            continue
        dist = np.linalg.norm(xy[later] - xy[s], axis=1)
        eligible = later[(dist >= dcfg.goal_min_m) & (dist <= dcfg.goal_max_m)]
        if not eligible.size:
            continue
        g = int(rng.choice(eligible))
        goal = xy[g]
        d_tot = float(np.linalg.norm(goal - xy[s]))
        ticks = np.arange(s + 1, g + 1)
        d_g = np.linalg.norm(xy[ticks] - goal, axis=1)
        terminal = (d_g <= rcfg.d_th_m) | collided[ticks]
        end = int(ticks[np.argmax(terminal)])        # the goal tick itself has d_g = 0, so a terminal exists
        # Per-tick rewards r(tick) for the ticks s+1 .. end (the state each step led to), then each transition
        # cur -> nxt = min(cur + k, end) sums its ticks' rewards (prefix sums) and averages its commands.
        steps = np.arange(s + 1, end + 1)
        d_span = np.linalg.norm(xy[s:end + 1] - goal, axis=1)      # ticks s .. end: before and after each step
        tick_r, tick_terms = total_reward(d_span[1:], np.full(len(steps), d_tot), t["intensity_map"][steps],
                                          current[steps], (steps == end) & collided[end], masks, rcfg,
                                          d_prev=d_span[:-1])
        cum_r = np.concatenate([[0.0], np.cumsum(tick_r, dtype=np.float64)])
        cum_terms = np.concatenate([np.zeros((1, tick_terms.shape[1])), np.cumsum(tick_terms, axis=0,
                                                                                   dtype=np.float64)])
        cum_a = np.concatenate([np.zeros((1, 3)), np.cumsum(actions[s:end], axis=0, dtype=np.float64)])
        cur = np.arange(s, end)
        nxt = np.minimum(cur + k, end)
        i, j = cur - s, nxt - s                   # transition cur -> nxt holds the steps cur+1 .. nxt
        reward = (cum_r[j] - cum_r[i]).astype(np.float32)
        terms = (cum_terms[j] - cum_terms[i]).astype(np.float32)
        action = ((cum_a[j] - cum_a[i]) / (j - i)[:, None]).astype(np.float32)
        done = nxt == end
        # world_to_body broadcasts over arrays of poses: the goal in the body frame at every tick of the episode.
        goal_body = world_to_body(goal, xy[cur, 0], xy[cur, 1], yaw[cur]).reshape(-1, 2)
        goal_next = world_to_body(goal, xy[nxt, 0], xy[nxt, 1], yaw[nxt]).reshape(-1, 2)
        parts.append({"tick": cur, "next_tick": nxt, "goal": goal_body.astype(np.float32),
                      "next_goal": goal_next.astype(np.float32), "d_tot": np.full(len(cur), d_tot, np.float32),
                      "action": action, "reward": reward, "done": done, "reward_terms": terms,
                      "episode": np.full(len(cur), episodes, np.int64)})
        n_stand = int(round(dcfg.standing_fraction * len(cur)))
        if n_stand:
            rows = np.sort(standing_rng.choice(len(cur), size=min(n_stand, len(cur)), replace=False))
            parts.append(_standing_transitions(cur[rows], goal_body[rows], d_span[rows], d_tot, t["intensity_map"],
                                               standing_current_a, masks, rcfg, k, episodes))
        episodes += 1
        if collided[end]:
            collisions += 1
        else:
            reached += 1
    transitions = {name: (np.concatenate([p[name] for p in parts]) if parts else
                          np.zeros((0, *(() if not shape else shape)), dtype=dtype))
                   for name, (dtype, shape) in _TRANSITION_ARRAYS.items()}
    for name, (dtype, _) in _TRANSITION_ARRAYS.items():
        transitions[name] = transitions[name].astype(dtype, copy=False)
    prop = _stability_per_tick(log, model, window, min_samples)
    return RunArrays(intensity=np.ascontiguousarray(t["intensity_map"], dtype=np.float16),
                     height=np.ascontiguousarray(t["height_map"], dtype=np.float16), prop=prop,
                     velocity=np.ascontiguousarray(t["vel"], dtype=np.float32),
                     transitions=transitions, episodes=episodes, reached=reached, collisions=collisions,
                     measured_actions=int(measured[np.unique(transitions["tick"])].sum()) if parts else 0)


def default_action_scale(config) -> np.ndarray:
    """(vx, vy, wz) scale: DatasetConfig.action_scale, else from the planner's velocity box (control.limits)."""
    if config.learning.dataset.action_scale is not None:
        return np.asarray(config.learning.dataset.action_scale, dtype=np.float64)
    lim = config.control.limits
    return np.array([max(abs(lim.vx_min), lim.vx_max), lim.vy_max, lim.wz_max], dtype=np.float64)


def find_logs(logs_dir: str | Path) -> list[Path]:
    logs_dir = Path(logs_dir)
    if not logs_dir.is_dir():
        raise DatasetError(str(logs_dir), "--logs", "not a directory")
    return sorted(p for p in logs_dir.iterdir() if p.suffix == ".vlog" and p.is_file())


def build_dataset(log_paths: list[Path], out_path: str | Path, config, seed: int,
                  progress=None) -> dict[str, Any]:
    """Build the dataset file from ``log_paths`` (processed in sorted order); returns the summary (also in meta).

    Bad or truncated logs: skipped with a DatasetBuildWarning, counted and listed (``on_bad_log: skip``), or a
    DatasetError naming the file (``on_bad_log: error``). No usable log at all is always an error.
    """
    dataset = assemble_dataset(log_paths, config, seed, progress, target=str(out_path))
    save_dataset(out_path, dataset.arrays, dataset.meta)
    return dataset.meta["counts"]


def assemble_dataset(log_paths: list[Path], config, seed: int, progress=None,
                     target: str = "<dataset>") -> OfflineDataset:
    """The dataset of ``log_paths`` in memory (build_dataset without the file; ``target`` names what it is for in
    errors): what `spot-vapor dataset` writes as a .npz or as a Minari dataset."""
    from spot_vapor.datasets.rewards import TERM_NAMES
    import warnings

    from spot_vapor.config import to_dict
    from spot_vapor.datasets.rawlog import RawLogError, RawLogTruncatedWarning, read_rawlog
    from spot_vapor.perception.stability import StabilityModelError, load_stability_model

    dcfg, rcfg, pcfg = config.learning.dataset, config.learning.rewards, config.perception
    action_scale = default_action_scale(config)
    try:
        model = load_stability_model(pcfg.stability_model_path or None)
    except StabilityModelError as exc:
        raise DatasetError(pcfg.stability_model_path or "<shipped stability model>",
                           "perception.stability_model_path", str(exc)) from None
    say = progress or (lambda message: None)
    paths = sorted(Path(p) for p in log_paths)
    if not paths:
        raise DatasetError(target, "--logs", "no raw logs (*.vlog) to build from")

    runs: list[RunArrays] = []
    sources, skipped = [], []
    perception_meta: dict[str, Any] | None = None

    def skip(path: Path, reason: str) -> None:
        if dcfg.on_bad_log == "error":
            raise DatasetError(str(path), "", reason)
        warnings.warn(f"{path}: skipped: {reason}", DatasetBuildWarning, stacklevel=3)
        skipped.append({"path": str(path), "reason": reason})

    for run_index, path in enumerate(paths):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", RawLogTruncatedWarning)
                log = read_rawlog(path)
        except RawLogTruncatedWarning:
            skip(path, "truncated (the run did not finish; rerun collect to redo it)")
            continue
        except RawLogError as exc:
            skip(path, str(exc))
            continue
        if not log.complete:
            skip(path, "no footer (the run did not finish; rerun collect to redo it)")
            continue
        perception = {**_MAP_KEY_DEFAULTS, **log.header.get("perception", {})}
        if perception_meta is None:
            perception_meta = perception
        elif _map_params(perception) != _map_params(perception_meta):
            skip(path, f"map parameters {_map_params(perception)} ({', '.join(_MAP_KEYS)}) differ from the first "
                       f"log's {_map_params(perception_meta)}")
            continue
        if len(log) < 2:
            skip(path, f"only {len(log)} ticks")
            continue
        rng = np.random.default_rng([int(seed), run_index, 0xDA7A])
        run = episodes_from_log(log, rng, dcfg, rcfg, action_scale, model, pcfg.stability_window,
                                pcfg.stability_min_samples, np.random.default_rng([int(seed), run_index, 0x57A4D]),
                                config.sim.power.idle_current_a)
        runs.append(run)
        sources.append({"path": str(path), "world": log.header.get("world"), "source": log.header.get("source"),
                        "ticks": len(log), "episodes": run.episodes, "transitions": len(run.transitions["tick"])})
        say(f"  {path.name}: {len(log)} ticks, {run.episodes} episodes, {len(run.transitions['tick'])} transitions")

    if not runs:
        raise DatasetError(target, "--logs", f"no usable raw log among {len(paths)} "
                           f"({len(skipped)} skipped: {skipped[0]['reason'] if skipped else ''})")
    current = to_dict(pcfg)
    differing = [k for k in _MAP_KEYS if k in perception_meta and perception_meta[k] != current.get(k)]
    if differing:
        warnings.warn(f"the logs' maps were made with {', '.join(f'{k}={perception_meta[k]}' for k in differing)} but "
                      f"the configuration now says {', '.join(f'{k}={current.get(k)}' for k in differing)}: a model "
                      f"trained on this dataset expects the logs' values", DatasetBuildWarning, stacklevel=2)
    offsets = np.cumsum([0] + [len(r.prop) for r in runs])
    arrays: dict[str, np.ndarray] = {
        "intensity": np.concatenate([r.intensity for r in runs]),
        "height": np.concatenate([r.height for r in runs]),
        "prop": np.concatenate([r.prop for r in runs]),
        "velocity": np.concatenate([r.velocity for r in runs]),
    }
    episode_offset = 0
    parts = []
    for r, off in zip(runs, offsets[:-1]):
        tr = dict(r.transitions)
        tr["tick"] = tr["tick"] + off
        tr["next_tick"] = tr["next_tick"] + off
        tr["episode"] = tr["episode"] + episode_offset
        episode_offset += r.episodes
        parts.append(tr)
    for name in _TRANSITION_ARRAYS:
        arrays[name] = np.concatenate([p[name] for p in parts])
    n_trans = len(arrays["tick"])
    if n_trans == 0:
        raise DatasetError(target, "--logs", "the logs hold no 8-20 m segments: no episodes (drive longer)")
    terms = arrays["reward_terms"]
    summary = {
        "logs": len(paths), "logs_used": len(runs), "logs_skipped": len(skipped), "skipped": skipped,
        "ticks": int(offsets[-1]), "episodes": episode_offset, "transitions": n_trans,
        "terminal_reached": sum(r.reached for r in runs), "terminal_collision": sum(r.collisions for r in runs),
        "transitions_with_measured_action": sum(r.measured_actions for r in runs),
        "standing_transitions": int(np.sum(arrays["tick"] == arrays["next_tick"])),
        "reward": _stats(arrays["reward"]),
        "reward_terms": {name: _stats(terms[:, k]) for k, name in enumerate(TERM_NAMES)},
        "episode_length": _stats(np.bincount(arrays["episode"]).astype(np.float64)),
    }
    meta = {
        "format": DATASET_FORMAT, "seed": int(seed), "action_scale": action_scale.tolist(),
        "action_order": ["vx", "vy", "wz"], "map_channels": ["intensity", "height", "goal"],
        "prop": ["var_pc1", "var_pc2"],
        # Scan maps were made at record time (the logs' parameters); goal maps are made per batch with this
        # build's goal weight (alpha_g, eq. 6), which is what deployment uses too.
        "perception": {**perception_meta, "goal_weight": float(pcfg.goal_weight)},
        "stability_model": model.to_dict(),
        "stability_window": pcfg.stability_window, "stability_min_samples": pcfg.stability_min_samples,
        "dataset_config": to_dict(dcfg), "reward_config": to_dict(rcfg), "gamma": config.learning.gamma,
        "sources": sources, "run_tick_offsets": offsets.tolist(), "counts": summary,
    }
    return OfflineDataset(arrays, meta, target)


def _stats(x: np.ndarray) -> dict[str, float]:
    x = np.asarray(x, dtype=np.float64)
    if not x.size:
        return {"mean": 0.0, "std": 0.0, "min": 0.0, "max": 0.0}
    return {"mean": float(x.mean()), "std": float(x.std()), "min": float(x.min()), "max": float(x.max())}
