"""Building a goal-conditioned dataset (datasets/dataset.py) from raw driving logs (paper section III.B).

``build_dataset``: per run, ``episodes_per_run`` episodes, each a random start tick and a goal tick later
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
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from spot_vapor.datasets.dataset import DATASET_FORMAT, TRANSITION_ARRAYS, DatasetError, OfflineDataset, save_dataset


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
                   for name, (dtype, shape) in TRANSITION_ARRAYS.items()}
    for name, (dtype, _) in TRANSITION_ARRAYS.items():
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
    for name in TRANSITION_ARRAYS:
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
