"""A.3: offline random-policy datasets.

The random policy draws temporally correlated actions with the filtering scheme of
Nagabandi et al. (2020, PDDM):

    u_t = beta * n_t + (1 - beta) * u_{t-1},   n_t ~ N(0, diag(sigma^2)),  u_{-1} = 0,

with beta = 0.5 and sigma from Table 4, clipped to [-1, 1] when executed. The
stationary std of u is sqrt(beta / (2 - beta)) * sigma.

A dataset is ``episodes`` trajectories of 30 actions and 31 frames. Episode i is
generated from its own seed (``SeedSequence([seed, i])``), so the data do not
depend on how many worker processes share the work. Work is done in shards that
are written atomically, so an interrupted collection resumes from the last shard.
The shards are then joined into one ``.npy`` file per field (memory-mappable):

    images (N, 31, 64, 64, 3) uint8   actions (N, 30, 4) float32
    ee_pos (N, 31, 3)  arm_qpos (N, 31, 7)  obj_pos (N, 31, K, 3)  state (N, 31, S)

and the train/val/test split (Table 2: 0.9/0.05/0.05) is by trajectory.
"""
from __future__ import annotations

import errno
import functools
import json
import logging
import multiprocessing as mp
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mbold.core import cache, context, settings
from mbold.envs import SPECS, make
from mbold.envs.sawyer import ENV_VERSION

FIELDS = ("images", "actions", "ee_pos", "arm_qpos", "obj_pos", "state")
EPISODE_STEPS = 30
STATE_BOUND = 64  # numbers of a simulator state vector counted by ``episode_bytes``
log = logging.getLogger(__name__)


@dataclass
class CollectConfig:
    """Random-policy data collection (A.3)."""

    task: str = settings.one_of(SPECS, "reach")  # reach, push or door
    episodes: int = settings.count(10_000)  # A.3: 1e4 episodes per task
    seed: int = settings.natural(0)  # dataset seed; episode i uses SeedSequence([seed, i])
    beta: float = settings.unit(0.5)  # A.3: filtering coefficient of the correlated noise
    shard_size: int = settings.count(100)  # episodes per atomically written shard
    split: tuple = (0.9, 0.05, 0.05)  # Table 2: train/val/test fractions, by trajectory

    def __post_init__(self):
        settings.check(self)

    def noise_std(self) -> np.ndarray:
        return np.asarray(SPECS[self.task].noise_std)

    def key(self) -> dict:
        """What the dataset's content depends on (the cache key)."""
        return {"task": self.task, "episodes": self.episodes, "seed": self.seed,
                "beta": self.beta, "shard_size": self.shard_size, "split": list(self.split),
                "spec": SPECS[self.task].scene(), "env_version": ENV_VERSION}


def filtered_noise(rng: np.random.Generator, steps: int, std, beta: float = 0.5,
                   mean=None, shape: tuple = ()) -> np.ndarray:
    """Correlated Gaussian action noise, shape ``shape + (steps, dim)``, unclipped.

    ``std`` is (dim,) or, per step, (steps, dim); ``mean`` (steps, dim) is added to
    the filtered sequence (CEM samples around it).
    """
    std = np.asarray(std, dtype=np.float64)
    dim = std.shape[-1]
    white = rng.normal(size=shape + (steps, dim)) * std
    out = np.empty_like(white)
    u = np.zeros(shape + (dim,))
    for t in range(steps):
        u = beta * white[..., t, :] + (1.0 - beta) * u
        out[..., t, :] = u
    return out if mean is None else out + mean


def episode_seed(seed: int, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([seed, index])


def rollout(env, rng: np.random.Generator, actions: np.ndarray, start_seed: int,
            render: bool = True) -> dict:
    """Run one episode from a random start; return per-frame arrays."""
    obs, info = env.reset(seed=start_seed)
    frames = {k: [info[k]] for k in ("ee_pos", "arm_qpos", "obj_pos", "state")}
    images = [obs]
    for a in actions:
        if render:
            obs, _, _, _, info = env.step(a)
            images.append(obs)
        else:
            info = env.simulate(a)
        for k in frames:
            frames[k].append(info[k])
    out = {k: np.stack(v) for k, v in frames.items()}
    if render:
        out["images"] = np.stack(images)
    return out


def random_episode(env, cfg: CollectConfig, index: int, render: bool = True) -> dict:
    """Episode ``index`` of the dataset: the same data in any process."""
    ss = episode_seed(cfg.seed, index)
    rng = np.random.default_rng(ss)
    start_seed = int(ss.generate_state(1)[0])
    actions = np.clip(filtered_noise(rng, EPISODE_STEPS, cfg.noise_std(), cfg.beta), -1, 1)
    out = rollout(env, rng, actions, start_seed, render)
    out["actions"] = actions.astype(np.float32)
    return out


def _collect_shard(args) -> int:
    cfg, shard, path, workers = args
    env = _worker_env(cfg.task)
    t0 = time.perf_counter()
    lo, hi = shard * cfg.shard_size, min((shard + 1) * cfg.shard_size, cfg.episodes)
    eps = [random_episode(env, cfg, i) for i in range(lo, hi)]
    arrays = {k: np.stack([e[k] for e in eps]) for k in FIELDS}
    # the shard keeps its own time and the workers sharing the machine with it, so that
    # a collection resumed over several invocations still knows how long it took
    cache.atomic_savez(path, **arrays, seconds=np.float64(time.perf_counter() - t0), workers=np.int64(workers))
    return hi - lo


def episode_bytes(task: str) -> int:
    """Bytes of one episode's arrays: exact but for the simulator's state vector, counted
    at ``STATE_BOUND`` numbers (the tasks' are 25 to 37); the images are 98 % of it."""
    frames, k = EPISODE_STEPS + 1, SPECS[task].n_objects
    return frames * (64 * 64 * 3 + 8 * (3 + 7 + 3 * k + STATE_BOUND)) + EPISODE_STEPS * 4 * 4


def disk_needed(cfg: "CollectConfig", root: Path | None = None) -> int:
    """Bytes a collection of ``cfg`` still has to write at its peak, just before the
    shards are deleted: the shards not yet written and the joined arrays."""
    shards = Path(root) / "shards" if root else None
    have = sum(p.stat().st_size for p in shards.glob("[0-9]*.npz")) if shards and shards.exists() else 0
    per = episode_bytes(cfg.task)
    return max(0, cfg.episodes * per - have) + cfg.episodes * per


@functools.lru_cache(maxsize=None)
def _worker_env(task: str):
    """A collection worker's environment of ``task``, made once per process."""
    return make(task)


class Dataset:
    """A collected dataset, memory-mapped. ``ds.images[i, t]`` is frame t of
    trajectory i; ``ds.split('train')`` the trajectory indices of a split.

    Loading checks every field file against the checksum recorded when it was
    written, and that the measurements and actions are finite; a file that fails
    raises ``cache.CorruptArtifact`` naming it."""

    def __init__(self, root: Path, verify: bool = True):
        self.root = Path(root)
        self.meta = json.loads((self.root / "meta.json").read_text())
        for k in FIELDS:
            path = self.root / f"{k}.npy"
            if not path.exists():
                raise cache.CorruptArtifact(f"{path}: missing (the dataset's {k} field)")
            expected = self.meta.get("checksums", {}).get(k)
            if verify and expected and cache.checksum(path) != expected:
                raise cache.CorruptArtifact(f"{path}: does not match the checksum recorded when the dataset was "
                                            f"collected (a damaged or edited file)")
            try:
                setattr(self, k, np.load(path, mmap_mode="r"))
            except (OSError, ValueError) as e:
                raise cache.CorruptArtifact(f"{path}: cannot be read ({e})") from e
            if verify and k != "images" and not np.isfinite(getattr(self, k)).all():
                raise cache.CorruptArtifact(f"{path}: holds values that are not finite")
        self.task = self.meta["config"]["task"]

    @property
    def key(self) -> dict:
        """What its content depends on, the code that collected it included: what the cache
        keys of the models trained on it hold."""
        return self.meta["key"]

    def __len__(self) -> int:
        return len(self.actions)

    def split(self, name: str) -> np.ndarray:
        if name not in self.meta["splits"]:
            raise KeyError(f"unknown split {name!r}; expected train, val or test")
        return np.asarray(self.meta["splits"][name])


class Pending:
    """The dataset of ``cfg``, collected (``collect``, with ``workers``) when its data are
    first read: its ``task`` and ``key`` are known before, so that a run that reads only
    models trained on it (kept in the results) collects nothing."""

    def __init__(self, cfg: CollectConfig, workers: int | None = None):
        self.cfg, self.workers, self.task = cfg, workers, cfg.task
        self._collected: Dataset | None = None

    @property
    def key(self) -> dict:
        return {**self.cfg.key(), "code": cache.code_digest(__name__)}

    def collected(self) -> Dataset:
        if self._collected is None:
            self._collected = collect(self.cfg, workers=self.workers)
        return self._collected

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.collected(), name)

    def __len__(self) -> int:
        return len(self.collected())


def split_indices(n: int, fractions, seed: int) -> dict:
    """Trajectory-level split; every split gets at least one trajectory when n >= 3."""
    order = np.random.default_rng(np.random.SeedSequence([seed, 2**31])).permutation(n)
    n_val = max(1, int(round(fractions[1] * n))) if n >= 3 else 0
    n_test = max(1, int(round(fractions[2] * n))) if n >= 3 else 0
    n_train = n - n_val - n_test
    return {"train": sorted(order[:n_train].tolist()),
            "val": sorted(order[n_train:n_train + n_val].tolist()),
            "test": sorted(order[n_train + n_val:].tolist())}


def dataset_folder(cfg: CollectConfig) -> Path:
    """The cache folder of the dataset of ``cfg`` (not made)."""
    return cache.folder("datasets", cfg.task, cfg.key(), code=__name__)


def collect(cfg: CollectConfig, root: Path | None = None, workers: int | None = None) -> Dataset:
    """Collect (or resume collecting, or load) the dataset of ``cfg`` (checked when made)."""
    root = Path(root) if root else cache.path("datasets", cfg.task, cfg.key(), code=__name__)
    if (root / "meta.json").exists():
        try:
            return Dataset(root)
        except cache.CorruptArtifact as e:
            key = (root / "key.json").read_bytes() if (root / "key.json").exists() else None
            moved = cache.move_aside(root)
            log.warning("%s; the dataset was moved to %s and is collected again", e, moved)
            root.mkdir(parents=True)
            if key is not None:
                (root / "key.json").write_bytes(key)
    shards_dir = root / "shards"
    shards_dir.mkdir(parents=True, exist_ok=True)
    for tmp in [*root.glob(".*.tmp"), *shards_dir.glob(".*.tmp")]:  # left by a write that was cut off
        tmp.unlink(missing_ok=True)
    n_shards = -(-cfg.episodes // cfg.shard_size)
    for s in range(n_shards):  # a shard that cannot be read is collected again
        shard = shards_dir / f"{s:05d}.npz"
        if shard.exists() and not _readable_shard(shard):
            log.warning("%s cannot be read; moved to %s and collected again", shard, cache.move_aside(shard))
    cache.check_space(root, disk_needed(cfg, root), f"the {cfg.task} dataset of {cfg.episodes} episodes")
    # one per core this process is given (the runner's parallel jobs share them out)
    workers = workers or int(os.environ.get("OMP_NUM_THREADS") or os.cpu_count() or 1)
    todo = [(cfg, s, shards_dir / f"{s:05d}.npz", workers) for s in range(n_shards)
            if not (shards_dir / f"{s:05d}.npz").exists()]
    done = cfg.episodes - sum(min(cfg.shard_size, cfg.episodes - s * cfg.shard_size) for _, s, _, _ in todo)
    bar = _progress(cfg.episodes, done, f"collect {cfg.task}")
    try:
        if workers > 1 and len(todo) > 1:
            ctx = mp.get_context("spawn")
            with ctx.Pool(min(workers, len(todo))) as pool:
                for n in pool.imap_unordered(_collect_shard, todo):
                    bar.update(n)
        else:
            for job in todo:
                bar.update(_collect_shard(job))
    except OSError as e:
        if e.errno != errno.ENOSPC:
            raise
        raise cache.DiskFull(errno.ENOSPC, f"{shards_dir}: the disk filled up while collecting ({e}); it needs "
                                           f"{cache.size(disk_needed(cfg, root))} more. The shards written are kept: "
                                           f"free space and run again to go on") from e
    finally:
        bar.close()
    _join(cfg, root, n_shards)
    timing = [_shard_timing(shards_dir / f"{s:05d}.npz") for s in range(n_shards)]
    meta = {"config": asdict(cfg), "key": {**cfg.key(), "code": cache.code_digest(__name__)},
            "checksums": {k: cache.checksum(root / f"{k}.npy") for k in FIELDS},
            "splits": split_indices(cfg.episodes, cfg.split, cfg.seed),
            # the workers' time, each shard's over the workers that shared the machine
            # with it (the pool's start left out), however many invocations it took
            "collect_seconds": sum(seconds / max(1, w) for seconds, w in timing),
            "collected_episodes": cfg.episodes, "workers": max(w for _, w in timing)}
    cache.atomic_write_text(root / "meta.json", json.dumps(meta))
    shutil.rmtree(shards_dir)
    return Dataset(root)


def _shard_timing(path: Path) -> tuple[float, int]:
    """(seconds, workers) a shard took and shared the machine with."""
    with np.load(path) as f:
        return float(f["seconds"]), int(f["workers"])


def _readable_shard(path: Path) -> bool:
    try:
        with np.load(path) as f:
            return (all(k in f.files and len(f[k]) > 0 for k in FIELDS)
                    and {"seconds", "workers"} <= set(f.files))
    except Exception:  # a truncated or damaged zip raises any of several errors
        return False


def _join(cfg: CollectConfig, root: Path, n_shards: int) -> None:
    """Concatenate the shards into one memory-mappable array per field."""
    with np.load(root / "shards" / "00000.npz") as first:
        layout = {k: (first[k].dtype, (cfg.episodes,) + first[k].shape[1:]) for k in FIELDS}
    outs = {}
    try:
        for k, (dtype, shape) in layout.items():
            tmp = root / f".{k}.npy.tmp"
            outs[k] = (np.lib.format.open_memmap(tmp, "w+", dtype, shape), tmp)
            # the file's blocks are reserved now: a full disk is an error here, not a
            # SIGBUS that kills the process when a page of the map is written
            with open(tmp, "r+b") as f:
                os.posix_fallocate(f.fileno(), 0, os.path.getsize(tmp))
        for s in range(n_shards):
            with np.load(root / "shards" / f"{s:05d}.npz") as shard:
                lo = s * cfg.shard_size
                for k, (arr, _) in outs.items():
                    arr[lo:lo + len(shard[k])] = shard[k]
        for k, (arr, tmp) in outs.items():
            arr.flush()
            os.replace(tmp, root / f"{k}.npy")
    except OSError as e:
        if e.errno != errno.ENOSPC:
            raise
        need = sum(np.dtype(dtype).itemsize * int(np.prod(shape)) for dtype, shape in layout.values())
        raise cache.DiskFull(errno.ENOSPC, f"{root}: the disk filled up while joining the shards; the joined arrays "
                                           f"need {cache.size(need)}. The shards are kept: free space and run again "
                                           f"to go on") from e
    finally:
        for _, tmp in outs.values():
            tmp.unlink(missing_ok=True)


def _progress(total: int, initial: int, desc: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="ep", disable=not context.current().progress)
