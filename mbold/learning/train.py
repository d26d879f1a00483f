"""The training loop that every learned model of the study shares.

A learner has ``update(batch) -> info`` (a flat dict of named floats),
``checkpoint() -> dict`` and ``restore(dict)``; ``batches(rng)`` draws a batch.
``loop`` runs the updates with a progress bar, keeps a CSV log of every info key
(averaged over ``log_every`` updates), writes a checkpoint every
``checkpoint_every`` updates (atomically, with the random generators' states, so a
resumed run continues exactly where the checkpoint was taken), resumes from the
last checkpoint of an interrupted run, and stops with a clear error as soon as a
loss or diagnostic is not finite (the last checkpoint stays). With a deadline in the
run context (``mbold.core.context``), it starts no stretch of ``log_every`` updates that
would not end before it (the last stretch's time the estimate): it checkpoints and
raises ``context.OutOfTime``; ``train`` keeps that checkpoint in the results, where
any machine goes on from it. An ``evaluate()``
callback, if given, is called every ``evaluate_every`` updates and its named
scalars join that update's log row (validation diagnostics along training).

    run_dir/checkpoint.pt   the last checkpoint
    run_dir/log.csv         one row per log_every updates (rows match the checkpoint)
    run_dir/model.pt        the finished learner's checkpoint
"""
from __future__ import annotations

import io
import json
import logging
import math
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import torch

from mbold.core import cache, context, settings
from mbold.learning import store
from mbold.learning.compute import autocast, device, resolve

log = logging.getLogger(__name__)


@dataclass
class Schedule:
    """How a learner is trained, whatever it learns: the base of every learner's config."""

    log_every: int = settings.count(50)  # updates per CSV row
    checkpoint_every: int = settings.count(1000)  # updates per checkpoint
    precision: str = settings.one_of(settings.PRECISIONS, "auto")  # the losses' forward pass: "float32", "bfloat16" (autocast) or "auto" (mbold.learning.compute.autocast)
    keep_at: tuple = settings.unkeyed(())  # updates after which the learner is kept as the model of that many updates (``at``)

    def at(self, updates: int):
        """This config trained for ``updates`` updates: the model ``keep_at`` keeps along a longer run."""
        return replace(self, iterations=updates, keep_at=())


def cache_key(cfg, dataset, seed: int, device, portable: bool = False) -> dict:
    """The cache key of a model trained with the dataclass ``cfg`` on ``dataset``: its
    config, the dataset's key, the seed, and the precision it computes in on
    ``device``, so that a model trained in bfloat16 is never loaded from the cache
    where ``"auto"`` means float32 (another CPU, or ``MBOLD_FLOAT32_AVX2``), nor the
    other way. ``portable``: the key of the model kept in the results, with the
    precision as configured: whichever machine trained it, it is the run's model."""

    key = {"config": settings.keyed(cfg), "dataset": dataset.key, "seed": seed}
    if hasattr(cfg, "precision"):
        key["precision"] = cfg.precision if portable else resolve(cfg.precision, device)
    return key


def _save(obj, target: Path) -> None:
    """``obj`` saved to ``target`` atomically, serialised in memory first, so that a full
    disk is ``cache.DiskFull`` naming the folder (torch's own writer reports it as an
    iostream error) and leaves no partial file."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    cache.atomic_write_bytes(target, buffer.getvalue())


def _load(path: Path, map_location):
    """A checkpoint, or None when there is none; one that cannot be read is moved
    aside (``cache.move_aside``, with a warning naming both paths) and None returned,
    so that training starts again rather than failing on every rerun. Checkpoints
    load with ``weights_only=True``: tensors, containers and plain Python values, no
    pickled objects, so that a file placed in a shared cache cannot run code; one that
    holds anything else is refused and moved aside like a damaged one."""
    if not path.exists():
        return None
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
        if not isinstance(ckpt, dict) or "learner" not in ckpt:
            raise ValueError("not a checkpoint of this study")
        return ckpt
    except Exception as e:  # a truncated file raises any of several errors
        moved = cache.move_aside(path)
        log.warning("%s cannot be read (%s); moved to %s, training starts again", path, e, moved)
        return None


COSTS = logging.getLogger(f"{__name__}.cost")  # what each learner cost, for whoever listens (mbold.study.session)
COSTS.setLevel(logging.INFO)  # reported whatever the root's level; shown only where a handler is configured


def measure(name: str, cfg, count: str, rows, parameters: int, trained: bool, column: str = "update") -> dict:
    """What one learner costs, from its training log ``rows`` (``seconds`` of training
    at each logged ``column``, measured when it was trained, also when it is loaded
    from the cache): the updates of its config's ``count`` field, the seconds, the
    seconds per update after the first logged row (the steady rate, without the first
    updates' warm-up; over all of them with one row), its trained ``parameters`` and
    whether this process ``trained`` it. Returned, and reported at info level on
    ``COSTS`` (the dict as the log record's ``cost``)."""
    rows = pd.DataFrame(rows)
    done, seconds = int(rows[column].iloc[-1]), float(rows["seconds"].iloc[-1])
    if len(rows) > 1:
        rate = (seconds - rows["seconds"].iloc[0]) / max(1, done - int(rows[column].iloc[0]))
    else:
        rate = seconds / max(1, done)
    cost = {"learner": name, "config": type(cfg).__name__, "count": count, "updates": done, "seconds": seconds,
            "seconds_per_update": float(rate), "parameters": int(parameters), "trained_here": bool(trained)}
    COSTS.info("%s: %d updates, %.1f s", name, done, seconds, extra={"cost": cost})
    return cost


def trained_parameters(*objects) -> int:
    """The parameters that the optimisers among the attributes of ``objects`` (or in
    a dict attribute) update, each counted once."""
    seen = {}
    for obj in objects:
        values = list(vars(obj).values())
        values += [v for d in values if isinstance(d, dict) for v in d.values()]
        for opt in (v for v in values if isinstance(v, torch.optim.Optimizer)):
            seen.update({id(p): p.numel() for g in opt.param_groups for p in g["params"]})
    return sum(seen.values())


def continue_from(finished, run_dir) -> bool:
    """Start the run in ``run_dir`` from the final state of the finished run in
    ``finished`` (the same learner, settings and seed, with fewer updates): ``loop``
    resumes from there as from a checkpoint, and where the updates depend only on the
    update count (a constant learning rate and schedules of the count), the run it
    finishes is the one a longer run from scratch makes. False, and nothing done,
    where ``run_dir`` has a state already or ``finished`` is not finished."""
    finished, run_dir = Path(finished), Path(run_dir)
    if (run_dir / "model.pt").exists() or (run_dir / "checkpoint.pt").exists():
        return False
    if not ((finished / "model.pt").exists() and (finished / "log.csv").exists()):
        return False
    run_dir.mkdir(parents=True, exist_ok=True)
    cache.atomic_write_bytes(run_dir / "checkpoint.pt", (finished / "model.pt").read_bytes())
    cache.atomic_write_text(run_dir / "log.csv", (finished / "log.csv").read_text())
    return True


def loop(learner, batches: Callable[[np.random.Generator], dict], iterations: int, run_dir,
        seed: int = 0, log_every: int = 50, checkpoint_every: int = 1000,
        desc: str = "train", evaluate: Callable[[], dict] | None = None,
        evaluate_every: int = 0, config=None, keep: Callable[[int, pd.DataFrame], None] | None = None,
        keep_at: tuple = ()) -> pd.DataFrame:
    """Train ``learner`` for ``iterations`` updates in ``run_dir``; returns the log.

    A finished run (``model.pt`` present) is loaded instead of trained again. Either
    way ``measure`` notes its cost under ``config`` (default: ``learner.cfg``), counted
    in the learner's ``count`` field of it (default ``iterations``) and its log's
    ``column`` (default ``update``). ``keep(k, log)`` is called after each update
    ``k`` of ``keep_at`` (a logged one) that a run passes through. The progress bar is
    the run's (``mbold.core.context``)."""
    config = config if config is not None else getattr(learner, "cfg", None)
    _check_counts(iterations, log_every, checkpoint_every, evaluate_every)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    final, ckpt_path, log_path = run_dir / "model.pt", run_dir / "checkpoint.pt", run_dir / "log.csv"
    if _finished(learner, final, log_path):
        return _measured(learner, desc, config, pd.read_csv(log_path), trained=False)

    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    start, rows = _resume(_load(ckpt_path, learner.device), learner, rng)
    if start:
        log.info("%s: resuming at update %d of %d", desc, start, iterations)

    def save(target: Path, iteration: int) -> None:
        _save_state(target, learner, iteration, rows, rng, log_path)

    from tqdm.auto import tqdm

    context.ensure_time(None, f"{desc}: update {start + 1}")  # nothing starts once the deadline has passed
    bar = tqdm(total=iterations, initial=start, desc=desc, unit="upd", disable=not context.current().progress,
               mininterval=5.0)
    sums: dict = {}
    t0 = time.perf_counter() - (rows[-1]["seconds"] if rows else 0.0)
    stamp = time.perf_counter()
    for it in range(start, iterations):
        info = learner.update(batches(rng))
        stop_unless_finite(info, f"{desc}: ", f"at update {it + 1}", ckpt_path, bar)
        sums.update({k: sums.get(k, 0.0) + v for k, v in info.items()})
        bar.update(1)
        done = it + 1
        if done % log_every == 0 or done == iterations:
            due = evaluate is not None and evaluate_every and (done % evaluate_every == 0 or done == iterations)
            t0 = _log_row(rows, sums, done, (done - 1) % log_every + 1, t0, evaluate if due else None)
            sums = {}
            if done in keep_at:  # a logged update before the last (_keep_at), kept before the deadline may stop here
                keep(done, pd.DataFrame(rows))
            stamp, took = time.perf_counter(), time.perf_counter() - stamp  # the last rows' updates, evaluation included
            if done < iterations:
                _in_time(took, f"{desc}: updates {done + 1} to {min(done + log_every, iterations)}",
                         lambda: (bar.close(), save(ckpt_path, done)))
        if done % checkpoint_every == 0 and done < iterations:
            save(ckpt_path, done)
    bar.close()
    save(final, iterations)
    ckpt_path.unlink(missing_ok=True)
    return _measured(learner, desc, config, pd.DataFrame(rows), trained=True)


def _finished(learner, final: Path, log_path: Path) -> bool:
    """Whether ``final`` holds the finished run beside its log: then ``learner`` is restored from it."""
    done = _load(final, learner.device)
    if done is not None and log_path.exists():
        learner.restore(done["learner"])
    return done is not None and log_path.exists()


def _save_state(target: Path, learner, iteration: int, rows: list, rng: np.random.Generator, log_path: Path) -> None:
    """The learner's checkpoint at ``iteration`` with the log so far and every random
    generator's state (``loop`` resumes from it exactly), and the log as CSV."""
    _save({"learner": learner.checkpoint(), "iteration": iteration, "rows": rows,
           "numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
           "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None}, target)
    cache.atomic_write_text(log_path, pd.DataFrame(rows).to_csv(index=False))


def _measured(learner, desc: str, config, log: pd.DataFrame, trained: bool) -> pd.DataFrame:
    """``log``, once ``measure`` has reported what ``learner`` cost, in its own units."""
    measure(desc, config, getattr(learner, "count", "iterations"), log, trained_parameters(learner), trained,
            column=getattr(learner, "column", "update"))
    return log


def _in_time(seconds: float, what: str, stop: Callable[[], object]) -> None:
    """``context.ensure_time``, with ``stop()`` (the bar closed, a checkpoint saved) before
    its ``OutOfTime`` goes on."""
    try:
        context.ensure_time(seconds, what)
    except context.OutOfTime:
        stop()
        raise


def _check_counts(iterations: int, log_every: int, checkpoint_every: int, evaluate_every: int) -> None:
    if iterations < 1 or log_every < 1 or checkpoint_every < 1:
        raise ValueError(f"loop: iterations ({iterations}), log_every ({log_every}) and "
                         f"checkpoint_every ({checkpoint_every}) must be positive")
    if evaluate_every and (evaluate_every < 0 or evaluate_every % log_every):
        raise ValueError(f"loop: evaluate_every ({evaluate_every}) must be a positive multiple of "
                         f"log_every ({log_every})")


def stop_unless_finite(info: dict, what: str, where: str, ckpt_path: Path, bar=None) -> None:
    """A ``FloatingPointError`` naming the losses of ``info`` that are not finite, and
    the checkpoint kept, when there are any."""
    bad = [k for k, v in info.items() if not math.isfinite(v)]
    if bad:
        if bar is not None:
            bar.close()
        raise FloatingPointError(f"{what}{', '.join(f'{k} = {info[k]}' for k in bad)} {where}; stopped. "
                                 f"The last checkpoint ({ckpt_path}) is kept.")


def _resume(ckpt: dict | None, learner, rng: np.random.Generator) -> tuple[int, list]:
    """The update to go on from and the log so far: a checkpoint's, with the learner
    and every generator as they were, or (0, []) without one."""
    if ckpt is None:
        return 0, []
    learner.restore(ckpt["learner"])
    rng.bit_generator.state = ckpt["numpy_rng"]
    torch.set_rng_state(ckpt["torch_rng"])
    if torch.cuda.is_available() and ckpt.get("cuda_rng") is not None:
        torch.cuda.set_rng_state_all(ckpt["cuda_rng"])
    return ckpt["iteration"], ckpt["rows"]


def _log_row(rows: list, sums: dict, done: int, n: int, t0: float, evaluate: Callable[[], dict] | None) -> float:
    """Append the log's row at update ``done``: the training seconds since ``t0`` and
    the mean of each of ``sums``' ``n`` updates, with ``evaluate()``'s values if given.
    Returns ``t0`` moved on by the evaluation's time: the log's seconds count training only."""
    rows.append({"update": done, "seconds": time.perf_counter() - t0, **{k: v / n for k, v in sums.items()}})
    if evaluate is not None:
        t_eval = time.perf_counter()
        rows[-1].update(evaluate())
        t0 += time.perf_counter() - t_eval
    return t0


def curve(log: pd.DataFrame, column: str, points: int = 100) -> dict:
    """A training log's ``column`` against the update, averaged into at most ``points``
    consecutive bins: the learning curve a record keeps for the tables' figure.
    Rows where the column is empty (a diagnostic logged now and then) are left out."""
    if column not in log:
        raise KeyError(f"curve: the training log has no column {column!r}; it has {list(log.columns)}")
    log = log[log[column].notna()]
    bins = np.array_split(np.arange(len(log)), min(points, len(log)))
    return {"metric": column, "update": [int(log["update"].iloc[b[-1]]) for b in bins],
            "value": [float(log[column].iloc[b].mean()) for b in bins]}


class Learner:
    """One network trained with Adam on one loss, in the shape ``loop`` drives:
    subclasses define ``loss(batch) -> (loss, info)`` on a batch of tensors, whose
    forward pass runs under ``autocast(precision)``."""

    def __init__(self, net: torch.nn.Module, lr: float, device=None, precision: str = "float32"):
        self.device = torch.device(device or "cpu")
        self.net = net.to(self.device)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=lr, fused=True)
        self.precision = precision
        self.updates = 0

    def loss(self, b: dict) -> tuple[torch.Tensor, dict]:
        raise NotImplementedError

    def tensors(self, batch: dict) -> dict:
        return {k: torch.as_tensor(np.asarray(v), device=self.device) for k, v in batch.items()}

    def update(self, batch: dict) -> dict:
        self.net.train()
        with autocast(self.precision, self.device):
            loss, info = self.loss(self.tensors(batch))
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.updates += 1
        return info

    def checkpoint(self) -> dict:
        return {"net": self.net.state_dict(), "opt": self.opt.state_dict(), "updates": self.updates}

    def restore(self, ckpt: dict) -> None:
        self.net.load_state_dict(ckpt["net"])
        self.opt.load_state_dict(ckpt["opt"])
        self.updates = ckpt["updates"]

    def eval(self):
        self.net.eval()
        return self

    def weights(self) -> dict:
        """What evaluation reads: the network's parameters and buffers."""
        return self.net.state_dict()

    def load_weights(self, weights: dict) -> None:
        self.net.load_state_dict(weights)


def train(make: Callable[[torch.device], object], batches: Callable[[np.random.Generator], dict], cfg, dataset,
          seed: int, kind: str, name: str, desc: str, key: dict | None = None,
          evaluate: Callable[[object], dict] | None = None, evaluate_every: int = 0, schedule: tuple | None = None,
          code: str | None = None):
    """The one way a model of the study is trained: torch seeded with ``seed``, the
    learner built by ``make(device)`` (the run's device), trained by ``loop`` on
    ``batches`` for ``cfg.iterations`` updates (logged every ``cfg.log_every``,
    checkpointed every ``cfg.checkpoint_every``) in its cache folder, or loaded from
    there when it was trained before; returns (learner in eval mode, log). Where the
    run context names a models folder, a model kept there (``store.path``) is read
    instead, on any machine, and a model trained or loaded here is kept there
    (``mbold.learning.store``).

    The folder is ``kind/name-<task>-<key>``, keyed by ``cfg``, the dataset, ``seed``,
    the precision ``cfg`` computes in here (``cache_key``), ``key``'s further entries
    and the code that importing the learner's module (or ``code``) runs, so that an
    edit to any of it trains a new model. ``evaluate(learner)``, if given, adds its values to the log
    every ``evaluate_every`` updates. ``schedule``: (updates, log every, checkpoint
    every) for a config that counts in other units (``mbold.learning.sb3``)."""
    iterations, log_every, checkpoint_every = schedule or (cfg.iterations, cfg.log_every, cfg.checkpoint_every)
    torch.manual_seed(seed)  # the networks' initialisation
    learner = make(device())
    module, desc = code or type(learner).__module__, f"{desc} {dataset.task} s{seed}"
    kept = store.path(folder(kind, name, cfg, dataset, seed, module, key, make=False, portable=True)) \
        if hasattr(learner, "weights") else None
    if context.current().replay is not None:
        return _replay(make, learner, batches, cfg, dataset, seed, (kind, name, module, key), desc, kept,
                       (iterations, log_every), evaluate, evaluate_every)
    held = store.found(kept)
    if held is not None and not store.remade(held):  # trained before, here or elsewhere: the results' model is the one
        return learner.eval(), _measured(learner, desc, cfg, store.read(learner, held, desc, cfg), trained=False)
    run_dir = folder(kind, name, cfg, dataset, seed, module, key)
    cached = (run_dir / "model.pt").exists()
    carried = kept.with_suffix(".checkpoint.pt") if kept is not None else None
    if carried is not None:
        _take_later(carried, run_dir / "checkpoint.pt", learner.device, finished=cached)
    keep_at = _keep_at(cfg, iterations, log_every, evaluate_every if evaluate else 0) if kept is not None else ()
    try:
        log = loop(learner, batches, iterations, run_dir, seed=seed, log_every=log_every,
                  checkpoint_every=checkpoint_every, desc=desc, config=cfg,
                  evaluate=(lambda: evaluate(learner)) if evaluate else None, evaluate_every=evaluate_every,
                  keep=_snapshot(learner, cfg, dataset, seed, (kind, name, module, key), desc), keep_at=keep_at)
    except context.OutOfTime:
        if carried is not None and (run_dir / "checkpoint.pt").exists():  # goes on from there, on any machine
            cache.atomic_write_bytes(carried, (run_dir / "checkpoint.pt").read_bytes())
        raise
    if kept is not None:
        store.write(learner, kept, log, cfg, desc, trained=not cached)
        carried.unlink(missing_ok=True)
        for k in keep_at:  # the models kept along the way, by this invocation or an earlier one
            store.listed(store.path(folder(kind, name, cfg.at(k), dataset, seed, module, key, make=False,
                                           portable=True)))
    return learner.eval(), log


def _keep_at(cfg, iterations: int, log_every: int, evaluate_every: int) -> tuple:
    """``cfg.keep_at``, checked before anything trains: each a logged update before the last
    (and an evaluated one, where the log evaluates), so that the model kept there is the
    model ``cfg.at(k)`` trains, log and all."""
    keep_at = tuple(getattr(cfg, "keep_at", ()) or ())
    for k in keep_at:
        if type(k) is not int or not 0 < k < iterations or k % log_every or (evaluate_every and k % evaluate_every):
            raise ValueError(f"{type(cfg).__name__}.keep_at: {k!r} is not an update before the last "
                             f"({iterations}) that is a multiple of log_every ({log_every})"
                             + (f" and of the evaluations' {evaluate_every}" if evaluate_every else ""))
    return keep_at


def _snapshot(learner, cfg, dataset, seed: int, named: tuple, desc: str) -> Callable[[int, pd.DataFrame], None]:
    """What ``loop`` calls after an update ``k`` of ``cfg.keep_at``: the learner kept in the
    results as the model of ``cfg.at(k)``, the same file a run of ``k`` updates keeps."""
    kind, name, module, key = named

    def keep(updates: int, log: pd.DataFrame) -> None:
        target = store.path(folder(kind, name, cfg.at(updates), dataset, seed, module, key, make=False,
                                   portable=True))
        if target is not None and store.found(target) is None:
            store.write(learner, target, log, cfg.at(updates), desc)

    return keep


class ReplayEnd(Exception):
    """A replay of a run (``mbold.study.replay``) went as far as it can: a learner that is not kept was
    trained again for its first rows, and the run cannot go on without training it whole."""


def _replay(make, learner, batches, cfg, dataset, seed: int, named: tuple, desc: str, kept: Path | None,
            counts: tuple, evaluate, evaluate_every: int):
    """``train`` in a replay of a run (the run context's ``replay``: ``mbold.study.replay``): the learner
    trained again from its seed for its first rows of log, in a folder of its own that
    nothing reads, when the replay names its model by its SHA-256 (or it keeps none); what was played
    and the kept log's same rows written to the replay's ``out``; then the kept model
    read, found by today's name or by the name the record's code gave it. A learner
    that is not kept ends the replay there (``ReplayEnd``)."""

    replay = context.current().replay
    then = _kept_then(named, cfg, dataset, seed, replay["code"]) if kept is not None else None
    found = (store.found(kept) or then) if kept is not None else None
    if kept is not None and found is None:
        raise FileNotFoundError(f"{desc}: no kept model at {kept}, nor where the record's code kept it; "
                                f"the record lists its models (`models`)")
    sha = cache.checksum(found) if found is not None else None
    entry = {"learner": desc, "sha256": sha, "today": _in_results(kept)}
    listed = sha in replay["learners"]
    iterations, log_every = counts
    if sha is None or listed:  # its evaluations along training on every goal, as when it was trained
        with tempfile.TemporaryDirectory() as tmp, context.using(replay=None):
            log = loop(learner, batches, min(iterations, replay["rows"] * log_every), tmp, seed=seed,
                      log_every=log_every, checkpoint_every=iterations, desc=f"{desc} (replayed)", config=cfg,
                      evaluate=(lambda: evaluate(learner)) if evaluate else None, evaluate_every=evaluate_every)
        entry["played"] = json.loads(log.drop(columns="seconds").to_json(orient="records"))
        if sha is not None:
            side = json.loads(store.sidecar(found).read_text())["log"]
            rows = pd.DataFrame(dict(zip(side["columns"], side["values"]))).head(len(log))
            entry["kept"] = json.loads(rows.drop(columns="seconds").to_json(orient="records"))
    with open(replay["out"], "a") as f:
        f.write(json.dumps(entry) + "\n")
    if sha is None:
        raise ReplayEnd(f"{desc}: its first {len(entry['played'])} rows replayed; it is not kept, so the run "
                        f"goes no further")
    torch.manual_seed(seed)
    learner = make(device())
    return learner.eval(), _measured(learner, desc, cfg, store.read(learner, found, desc, cfg), trained=False)


def _in_results(path: Path | None) -> str | None:
    """A kept model's path as a record lists it: ``models/<kind>/<file>``."""
    return None if path is None else str(path.relative_to(path.parents[2]))


def _kept_then(named: tuple, cfg, dataset, seed: int, code_then: dict) -> Path | None:
    """Where the code whose module digests are ``code_then`` (a record's ``code``) kept
    the model that ``train`` names ``named`` (kind, name, module, key), when that file
    is there; None otherwise (the record's code does not name every module, or no such file)."""
    from mbold.core import code as code_

    kind, name, module, key = named
    learner_code, data_code = code_.digest_from(code_then, module), code_.digest_from(code_then, "mbold.data.dataset")
    if learner_code is None or data_code is None:
        return None
    then = {**cache_key(cfg, dataset, seed, device(), portable=True), **(key or {}), "code": learner_code}
    then["dataset"] = {**then["dataset"], "code": data_code}
    return store.found(store.path(cache.folder(kind, f"{name}-{dataset.task}", then)))


def _take_later(carried: Path, local: Path, map_location, finished: bool) -> None:
    """The checkpoint a run stopped by its deadline left in the results (``carried``)
    copied over this machine's cache checkpoint (``local``) when it is further on
    (or there is none here), so that training goes on where it stopped, wherever that
    was; nothing when the cache holds the finished model."""
    if finished or not carried.exists():
        return
    theirs = _load(carried, map_location)
    ours = _load(local, map_location) if local.exists() else None
    if theirs is not None and (ours is None or theirs["iteration"] > ours["iteration"]):
        log.info("%s: going on from the checkpoint kept in the results at update %d", local.parent.name,
                 theirs["iteration"])
        cache.atomic_write_bytes(local, carried.read_bytes())


def folder(kind: str, name: str, cfg, dataset, seed: int, module: str, key: dict | None = None,
           make: bool = True, portable: bool = False) -> Path:
    """The cache folder ``train`` trains in for these arguments, ``module`` the
    learner's (with ``make=False`` only its path, nothing created; ``portable``: the
    name its model is kept under in the results, ``cache_key``)."""
    full = {**cache_key(cfg, dataset, seed, device(), portable), **(key or {})}
    return (cache.path if make else cache.folder)(kind, f"{name}-{dataset.task}", full, code=module)
