"""A goal-conditioned dataset (datasets/dataset.py) as a Minari dataset of SpotVapor-v0 steps, and back.

Writing (``write_minari(dataset, dataset_id)``): the transitions of a `spot-vapor dataset` span k ticks and start at
every tick of their episode (k = ticks_per_transition), so consecutive transitions overlap and no single chain of
steps holds them all. Each goal-conditioned episode of the dataset becomes the chains of transitions that follow one
another (s' of one is s of the next): one Minari episode per tick offset within the first k ticks, min(k, length)
of them, together holding each of the episode's transitions exactly once, each ending in the episode's terminal
(goal reached or collision: ``terminations``). Each standing-still transition (s' = s, a = 0; datasets/dataset.py)
is a Minari episode of one step, truncated. A step is one SpotVapor-v0 step:

    observations  maps (3, n, n) float32 [intensity, height, goal map of the episode's goal and d_tot, made by
                  perception's goal_maps], stability (2,) S_p, goal (2,) body frame (m), velocity (3,) measured
                  vx, vy, wz: per step and one more for the last s'
    actions       (3,) float64 vx, vy (m/s), wz (rad/s): the dataset's normalised action times its action_scale
    rewards       float32, the dataset's (eqs. 7-10, progress, collision penalty)
    infos         (T + 1 entries, the first for the reset as Gymnasium's data collectors store them) transition: the
                  transition's index in the dataset (-1 first), episode: its goal-conditioned episode, d_tot (m),
                  reward_terms (4,) r_goal, r_veg, r_energy, r_progress (zeros first)

The dataset's metadata (format, configurations, action_scale, perception, stability model, counts) is kept in the
Minari metadata under ``spot_vapor``; ``recover_environment()`` gives SpotVapor-v0 in the local setting (the datasets'
goals are the goal itself) on ``env_world`` (default: the environment's default world). The dataset is written into
a temporary folder in Minari's root and renamed into place: a crash leaves no half dataset under its id.

Reading (``load_minari(dataset_id)``): the OfflineDataset of those steps, its transitions in the dataset's order
again (``infos.transition``), so a training batch drawn from it equals the .npz's batch for the same indices. The
ticks are the Minari observations, one per step (the .npz shares a tick among all episodes that pass it: the Minari
dataset is larger).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from spot_vapor.datasets.dataset import DatasetError, OfflineDataset

MINARI_PREFIX = "minari:"
EPISODES_PER_WRITE = 64          # episodes buffered in memory between writes
META_KEY = "spot_vapor"


def require_minari(flag: str) -> None:
    """A DatasetError (a ConfigError) naming ``flag`` when Minari (the [gym] extra) is not installed."""
    try:
        import minari  # noqa: F401
    except ImportError:
        raise DatasetError(flag, "", "Minari datasets need the minari package: pip install 'spot-vapor[gym]'") \
            from None


def check_dataset_id(dataset_id: str, flag: str) -> None:
    """DatasetError naming ``flag`` unless ``dataset_id`` is an id Minari takes: [namespace/]name-v<version>."""
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        parse_dataset_id(dataset_id)
    except (ValueError, TypeError):      # TypeError: Minari's parser on an id without its version
        raise DatasetError(flag, "", f"{dataset_id!r} is not a Minari dataset id: [namespace/]name-v<version>, "
                                     f"e.g. spot-vapor/sim-v0") from None


def check_new_dataset_id(dataset_id: str, flag: str) -> Path:
    """The folder a new Minari dataset ``dataset_id`` goes to; DatasetError for a malformed id or one in use."""
    check_dataset_id(dataset_id, flag)
    folder = datasets_root() / dataset_id
    if folder.exists():
        raise DatasetError(str(folder), flag, f"a Minari dataset {dataset_id!r} exists already (Minari datasets are "
                                              f"not overwritten: remove it or give another version)")
    return folder


def datasets_root() -> Path:
    """Where Minari keeps local datasets: $MINARI_DATASETS_PATH, else ~/.minari/datasets."""
    from minari.storage.datasets_root_dir import get_dataset_path

    return Path(get_dataset_path())


def transition_chains(dataset: OfflineDataset) -> list[np.ndarray]:
    """The dataset's transitions as chains that follow one another (next_tick of one is tick of the next, same
    episode), each ending in a terminal: a list of row-index arrays, in episode order, then tick order. Then each
    standing-still transition (next_tick == tick: not a step of the drive) as a chain of its own."""
    a = dataset.arrays
    order = np.lexsort((a["tick"], a["episode"]))
    standing = a["next_tick"][order] == a["tick"][order]
    alone = [order[standing][i:i + 1] for i in range(int(standing.sum()))]
    order = order[~standing]
    chains = []
    bounds = np.flatnonzero(np.diff(a["episode"][order])) + 1
    for rows in np.split(order, bounds):
        successor = {int(a["tick"][r]): int(r) for r in rows}
        followed = {successor[int(a["next_tick"][r])] for r in rows if int(a["next_tick"][r]) in successor}
        for first in (int(r) for r in rows if int(r) not in followed):
            chain = [first]
            while not a["done"][chain[-1]]:
                following = successor.get(int(a["next_tick"][chain[-1]]))
                if following is None:
                    raise DatasetError(dataset.source, "next_tick", f"transition {chain[-1]} of episode "
                                       f"{int(a['episode'][first])} is followed by none and is not terminal")
                chain.append(following)
            chains.append(np.asarray(chain, dtype=np.int64))
    return chains + alone


def action_scale(meta: dict) -> np.ndarray:
    """(3,) float64 m/s, m/s, rad/s per unit action, as the metadata holds it: physical = normalised x scale and back
    are then exact for float32 normalised actions (the environment's action space is float64 for it)."""
    return np.asarray(meta["action_scale"], dtype=np.float64).reshape(3)


def episode_buffer(dataset: OfflineDataset, rows: np.ndarray):
    """The Minari EpisodeBuffer of one chain of transition ``rows``."""
    from minari.data_collector import EpisodeBuffer

    a = dataset.arrays
    ticks = np.append(a["tick"][rows], a["next_tick"][rows[-1]])
    goals = np.concatenate([a["goal"][rows], a["next_goal"][rows[-1:]]])
    d_tot = np.full(len(ticks), a["d_tot"][rows[0]], dtype=np.float32)
    maps = np.stack([a["intensity"][ticks].astype(np.float32), a["height"][ticks].astype(np.float32),
                     dataset.goal_maps(goals, d_tot)], axis=1)
    observations = {"maps": maps, "stability": a["prop"][ticks].astype(np.float32), "goal": goals,
                    "velocity": a["velocity"][ticks].astype(np.float32)}
    infos = {"transition": np.concatenate([[-1], rows]),
             "episode": np.full(len(ticks), a["episode"][rows[0]], dtype=np.int64), "d_tot": d_tot,
             "reward_terms": np.concatenate([np.zeros((1, 4), np.float32), a["reward_terms"][rows]])}
    return EpisodeBuffer(observations=observations,
                         actions=a["action"][rows].astype(np.float64) * action_scale(dataset.meta),
                         rewards=a["reward"][rows], terminations=a["done"][rows],
                         truncations=(np.arange(len(rows)) == len(rows) - 1) & ~a["done"][rows[-1]], infos=infos)


@contextmanager
def _datasets_root(root: Path):
    """Minari reads its root from the environment at each call: point it at ``root`` for the calls within."""
    saved = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if saved is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = saved


def write_minari(dataset: OfflineDataset, dataset_id: str, *, env_world: str | None = None,
                 env_config: str | None = None, progress=None) -> tuple[Path, int]:
    """Write ``dataset`` as the Minari dataset ``dataset_id`` under datasets_root(); returns its folder and its
    number of episodes. An id that exists already, a dataset without the velocity array (built before it was stored)
    or one whose maps are not the environment's size is a DatasetError."""
    import minari
    from gymnasium.envs.registration import EnvSpec
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.namespace import create_namespace, list_local_namespaces

    from spot_vapor.gym import ENTRY_POINT, ENV_ID

    final = check_new_dataset_id(dataset_id, "--out")
    root = datasets_root()
    if "velocity" not in dataset.arrays:
        raise DatasetError(dataset.source, "velocity", "missing: the dataset was built before the measured velocity "
                                                       "was stored; build it again from its logs")
    # The environment these are steps of (making one loads a world and perception, no simulator).
    config = str(Path(env_config).resolve()) if env_config else None        # recovered from any folder
    env = EnvSpec(ENV_ID, entry_point=ENTRY_POINT,
                  kwargs={"world": env_world or "demo", "setting": "local", "config": config}).make()
    n = env.observation_space["maps"].shape[-1]
    if n != dataset.map_size:
        raise DatasetError(dataset.source, "perception.map_size", f"the logs' maps are {dataset.map_size} x "
                           f"{dataset.map_size}, SpotVapor-v0's with {env_config or 'the default configuration'} "
                           f"{n} x {n}")
    chains = transition_chains(dataset)
    say = progress or (lambda message: None)
    staging = Path(tempfile.mkdtemp(prefix=".spot-vapor-", dir=root))
    try:
        with _datasets_root(staging), warnings.catch_warnings():
            # Minari asks for an author, an e-mail and a code permalink; a dataset built here has none of them.
            warnings.filterwarnings("ignore", message=r"`(author|author_email|code_permalink)` is set to None")
            written = None
            for start in range(0, len(chains), EPISODES_PER_WRITE):
                buffers = [episode_buffer(dataset, rows) for rows in chains[start:start + EPISODES_PER_WRITE]]
                if written is None:
                    written = minari.create_dataset_from_buffers(
                        dataset_id, buffers, env=env, eval_env=env.spec, data_format="hdf5", jpeg_encoding=False,
                        algorithm_name=f"goal relabelling of driving logs ({dataset.meta.get('format')})",
                        description=f"spot-vapor goal-conditioned episodes from {dataset.source}")
                else:
                    written.update_dataset_from_buffer(buffers)
                say(f"  {min(start + EPISODES_PER_WRITE, len(chains))}/{len(chains)} Minari episodes")
            written.storage.update_metadata({META_KEY: dataset.meta})
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / dataset_id, final)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        env.close()
    namespace = parse_dataset_id(dataset_id)[0]
    with _datasets_root(root):
        if namespace is not None and namespace not in list_local_namespaces():
            create_namespace(namespace)
    return final, len(chains)


def load_minari(dataset_id: str) -> OfflineDataset:
    """The OfflineDataset of a Minari dataset written by write_minari; DatasetError naming it otherwise."""
    import minari

    source = MINARI_PREFIX + dataset_id
    check_dataset_id(dataset_id, "--dataset")
    try:
        data = minari.load_dataset(dataset_id)
    except FileNotFoundError:
        raise DatasetError(source, "", f"no such Minari dataset under {datasets_root()} (MINARI_DATASETS_PATH)") \
            from None
    except Exception as exc:  # Minari's own errors for a damaged dataset come in several types
        raise DatasetError(source, "", f"unreadable Minari dataset ({type(exc).__name__}: {exc})") from None
    meta = data.storage.metadata.get(META_KEY)
    if not isinstance(meta, dict) or "action_scale" not in meta:
        raise DatasetError(source, f"metadata.{META_KEY}", "missing: not a dataset written by `spot-vapor dataset "
                                                           "--format minari`")
    scale = action_scale(meta)
    ticks = {"intensity": [], "height": [], "prop": [], "velocity": []}
    steps = {name: [] for name in ("tick", "goal", "next_goal", "d_tot", "action", "reward", "done", "reward_terms",
                                   "episode", "transition")}
    base = 0
    for episode in data.iterate_episodes():
        obs, info, count = episode.observations, episode.infos, len(episode.rewards)
        ticks["intensity"].append(obs["maps"][:, 0].astype(np.float16))
        ticks["height"].append(obs["maps"][:, 1].astype(np.float16))
        ticks["prop"].append(np.asarray(obs["stability"], dtype=np.float32))
        ticks["velocity"].append(np.asarray(obs["velocity"], dtype=np.float32))
        steps["tick"].append(base + np.arange(count))
        steps["goal"].append(obs["goal"][:-1])
        steps["next_goal"].append(obs["goal"][1:])
        steps["d_tot"].append(info["d_tot"][1:])
        steps["action"].append((np.asarray(episode.actions, dtype=np.float64) / scale).astype(np.float32))
        steps["reward"].append(episode.rewards)
        steps["done"].append(episode.terminations)
        steps["reward_terms"].append(info["reward_terms"][1:])
        steps["episode"].append(info["episode"][1:])
        steps["transition"].append(info["transition"][1:])
        base += count + 1
    if not base:
        raise DatasetError(source, "", "holds no episodes")
    arrays = {name: np.concatenate(parts) for name, parts in ticks.items()}
    joined = {name: np.concatenate(parts) for name, parts in steps.items()}
    transition = joined.pop("transition")
    order = np.argsort(transition, kind="stable")
    if not np.array_equal(transition[order], np.arange(len(order))):
        raise DatasetError(source, "infos.transition", "does not hold each transition once")
    joined["next_tick"] = joined["tick"] + 1
    for name, values in joined.items():
        arrays[name] = values[order]
    casts = {"goal": np.float32, "next_goal": np.float32, "d_tot": np.float32, "reward": np.float32,
             "done": np.bool_, "reward_terms": np.float32, "episode": np.int64, "tick": np.int64,
             "next_tick": np.int64}
    for name, dtype in casts.items():
        arrays[name] = arrays[name].astype(dtype, copy=False)
    return OfflineDataset(arrays, {**meta, "minari": {"dataset_id": dataset_id}}, source)
