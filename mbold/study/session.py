"""What every notebook opens and closes with: its settings, dataset, test goals,
figures and record.

A notebook's parameters cell names the run (``task``, ``seed``, ``preset``) and one
mapping per config (``planner``, ``evaluation``, ... and ``study``, the preset's
shared settings). The runner injects them from the preset's files; run by hand, a
mapping left ``None`` is the preset's (``params/<preset>/``) and a given one
overrides the preset's settings it names::

    nb = Session("c1_vae_distance", task, seed, preset, results_dir, record_path,
                 study=study, vae=vae, evaluation=evaluation)
    cfg = nb.config("vae")            # a VAEConfig
    nb.dataset, nb.goals, nb.figs     # the a3 dataset, the test goals, the figure saver
    nb.close(**metrics)               # the record, where the runner asked for one
"""
from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import resource
import sys
import weakref
from pathlib import Path

from mbold.analysis import compare
from mbold.core import cache, context, settings
from mbold.data.dataset import Pending
from mbold.data.testgoals import load_or_make
from mbold.distances import diagnostics
from mbold.evaluate import summarise
from mbold.learning import store, train
from mbold.planning import video
from mbold.planning.cem import CEMConfig, run_on_goals
from mbold.study import machine, presets, records
from mbold.study.manifest import NOTEBOOK, SHARED

ROOT = Path(__file__).resolve().parents[2]


class Session:
    def __init__(self, name: str, task: str | None = None, seed: int | None = None, preset: str = "smoke",
                 results_dir: str = "", record_path: str = "", **given):
        self.name, self.task, self.seed, self.preset = name, task, seed, preset
        self.declared = NOTEBOOK[name]
        self.results_dir = results_dir or f"results/{preset}"
        self.record_path = record_path
        self.stem = name if task is None else f"{name}-{task}-s{seed}"
        self.params = _with_preset(name, preset, given)
        study = self.params.get("study", {})
        self.device = study.get("device", "auto")  # what the science computes on, while the session is open
        # a run of the runner keeps its trained models in the results, where any machine reads them
        self.models_dir = f"{self.results_dir}/models" if record_path else None
        base = presets.Presets(ROOT).base(preset)  # a derived preset's runs read its base's records (base_reads)
        self.base_results_dir = str(Path(self.results_dir).parent / base) if base else None
        self._context = context.enter(device=self.device, models=self.models_dir, deadline=deadline(),
                                      machine=machine.label(machine.machine()) if record_path else None,
                                      replay=replaying(), remake=remaking())
        self.eval_goals = study.get("eval_goals")
        self.figs = records.Figures(self.results_dir, self.stem)
        self.upstream: dict[str, dict] = {}  # the records read, by notebook
        # built now, so that a wrong setting stops the first cell
        shared = {g: (ref, {**study[g], "task": task}) for g, ref in SHARED.items() if g in study}
        own = {g: (ref, self.params[g]) for g, ref in self.declared.configs().items()}
        self.configs = {g: settings.build(presets.config_class(ref), values, task)
                        for g, (ref, values) in {**shared, **own}.items()}
        self.costs = LearnerCosts().__enter__()  # left in close(), or when the session is collected
        self.kept = ModelsKept().__enter__()
        weakref.finalize(self, self.costs.__exit__, None, None, None)
        weakref.finalize(self, self.kept.__exit__, None, None, None)

    def config(self, group: str):
        """The config dataclass of one of the notebook's settings (``dataset`` and
        ``goals``: the study's), for the run's task."""
        return self.configs[group]

    @property
    def evaluation(self):
        return self.config("evaluation")

    @functools.cached_property
    def dataset(self):
        workers = self.evaluation.workers if "workers" in self.declared.evaluation else 0
        return Pending(self.config("dataset"), workers=workers or None)

    @functools.cached_property
    def goals(self):
        return load_or_make(self.config("goals"))

    def gif_dir(self, suffix: str = "") -> str:
        return f"{self.results_dir}/gifs/{self.stem}{suffix}"

    def progress(self, name: str) -> Path | None:
        """The file that keeps the finished goals of this run's evaluation ``name``
        (``mbold.evaluate.evaluate``'s ``resume``), so that a stopped run goes on where
        it stopped, on any machine; None when no runner runs the notebook (no record is
        asked for). Its name holds the digest of the models the run has kept or read
        so far: goals played with other models (one trained again) are not resumed."""
        if not self.record_path:
            return None
        folder = records.progress_dir(self.results_dir, self.stem)
        target = folder / f"{name}.{cache.digest(sorted(m['sha256'] for m in self.kept.models))}.json"
        for other in folder.glob(f"{name}.*.json"):
            if other != target:
                logging.getLogger("mbold").info("%s: played with other models; starting %s from the first goal",
                                                other, name)
                other.unlink()
        return target

    def read(self, notebook: str, seed: int | None = None, base: bool = False) -> dict:
        """The record of another notebook's run of this task and seed (or ``seed``; of the
        base preset's run with ``base``, one of the notebook's ``base_reads``), once every
        model it lists is in the results as it was kept (``records.check_models``)."""
        if base and notebook not in self.declared.base_reads:
            raise ValueError(f"notebook {self.name!r} reads no record of {notebook!r} from a base preset: its "
                             f"declaration's base_reads are {list(self.declared.base_reads)}")
        if base and self.base_results_dir is None:
            raise ValueError(f"preset {self.preset!r} derives from no other (key 'base' of its study.yaml): "
                             f"{self.name!r} reads its base preset's {notebook!r}")
        folder = self.base_results_dir if base else self.results_dir
        record = records.read_record(folder, notebook, self.task, self.seed if seed is None else seed)
        if self.models_dir:
            records.check_models(folder, record)
        self.upstream[f"base/{notebook}" if base else notebook] = record
        return record

    @contextlib.contextmanager
    def base_models(self):
        """Within: the models a record of the base preset lists (``read(..., base=True)``,
        which checks that they are there) read from the base preset's results, as its runs
        kept them; a model trained within is an error naming it, as that preset's runs alone
        make its models (and ``--force`` of this run makes none of them again)."""
        if self.base_results_dir is None:
            raise ValueError(f"preset {self.preset!r} derives from no other (key 'base' of its study.yaml)")
        before = len(self.kept.models)
        models = f"{self.base_results_dir}/models" if self.models_dir else None
        with context.using(models=models, remake=None):
            yield
        made = [m["path"] for m in self.kept.models[before:] if m.get("trained_here")]
        if made:
            raise RuntimeError(f"{made[0]}: trained in the base preset's models, which hold only what its own runs "
                               f"kept; run the base preset's run that keeps it first (python -m mbold plan --preset "
                               f"{Path(self.base_results_dir).name})")

    def dataset_of(self, record: dict) -> Pending:
        """The dataset the run of ``record`` read (its ``params``' study settings), collected
        only when its data are first read: a model kept in the results is found by its key alone."""
        shared = (record.get("params") or {}).get("study") or {}
        if "dataset" not in shared:
            raise ValueError(f"the record of {records.of(record)} names no dataset (params.study.dataset)")
        return Pending(settings.build(presets.config_class(SHARED["dataset"]), {**shared["dataset"], "task": self.task},
                                      self.task))

    def said(self, record: dict) -> str:
        """The sentences that judge this run, from its ``record`` and the records it read
        (its declaration's ``said``: the website renders the same from the results)."""
        say = self.declared.said
        return "\n".join(say(self.task, record, self.upstream) if say else [])

    def diagnostics(self, distance, label: str):
        """A.1's diagnostics of ``distance`` on the a1 notebook's validation pairs, and a
        table of them beside the Q-distance's: (diagnostics, table)."""
        import pandas as pd

        a1 = self.read("a1_distance")
        diag = diagnostics.summary(distance, self.dataset, "val", n=self.evaluation.eval_pairs, p=a1["config"]["p"],
                                   seed=self.seed)
        return diag, pd.DataFrame({label: diag, "mbold Q-distance (a1)": {k: a1["diagnostics"][k] for k in diag}}).T

    def beside_references(self, runs: dict):
        """The notebook's policies beside the references on the test goals: each of
        ``runs`` (name -> per-goal rows of ``mbold.evaluate``) on all goals and on the
        goals MBOLD planned for, the a3 notebook's reference controllers, and MBOLD (the
        a2 record)."""
        import pandas as pd

        a3 = self.read("a3_environments", seed=self.config("dataset").seed)  # a3 runs once per dataset
        mbold = compare.mbold_run(self.read("a2_mpc"))["per_goal"]
        table = pd.DataFrame({name: summarise(rows) for name, rows in runs.items()}).T
        for ctrl, o in a3["controllers"].items():
            table.loc[f"{ctrl} (a3)"] = pd.Series(summarise(o["per_goal"]))
        for name, rows in runs.items():
            table.loc[f"{name} (MBOLD's goals)"] = pd.Series(summarise(rows[:len(mbold)]))
        table.loc["mbold (a2)"] = pd.Series(summarise(mbold))
        return table

    @functools.cached_property
    def mbold(self) -> tuple:
        """What MBOLD planned with, from the a2 record: (record, video model, CEMConfig)."""
        a2 = self.read("a2_mpc")
        return a2, video.from_record(self.dataset, a2), CEMConfig(**a2["planner"])

    def plan(self, cost, name: str, gif_suffix: str = "", gifs: int | None = None, **kw) -> dict:
        """CEM with MBOLD's video model and planner and ``cost`` on the goals the study
        plans for (``cem.run_on_goals``)."""
        _, vid, cem_cfg = self.mbold
        return run_on_goals(self.task, vid.imagine, cost, self.goals, cem_cfg, seed=self.seed, name=name,
                            limit=self.eval_goals, gifs=self.evaluation.n_gifs if gifs is None else gifs,
                            gif_dir=self.gif_dir(gif_suffix), resume=self.progress(name), **kw)

    def beside_mbold(self, cost, name: str, label: str):
        """``plan`` with ``cost``, then its success beside MBOLD's on the same goals:
        (outcome, table). The sentences that judge it are ``said``'s."""
        import pandas as pd

        out = self.plan(cost, name)
        mbold = compare.mbold_run(self.mbold[0])["per_goal"][:out["n_goals"]]
        ours, mbold = summarise(out["per_goal"]), summarise(mbold)
        return out, pd.DataFrame({label: ours, "mbold (a2, same goals)": mbold}).T

    def close(self, **metrics) -> dict:
        """Write the run's record (with its figures and ``resources``: what each
        learner of the run cost, ``mbold.learning.train.measure``, and the process's peak host
        and device memory) where the runner asked for it."""
        self.costs.__exit__(None, None, None)
        self.kept.__exit__(None, None, None)
        if self._context is not None:
            context.leave(self._context)
            self._context = None
        models: dict = {}  # each model once, as it was first kept or read
        for m in self.kept.models:
            models.setdefault(_relative(m["path"], self.results_dir), m)
        models = [{**m, "path": path} for path, m in models.items()]
        record = {**metrics, "figures": self.figs.saved, "resources": resources(self.costs.learners), "models": models}
        if self.record_path:
            records.write_record(self.record_path, **record)
        return record


class Reports(logging.Handler):
    """While open, what the science reported on ``logger`` as the log records' ``field``,
    in order, in ``seen``."""

    def __init__(self, logger: logging.Logger, field: str):
        super().__init__(logging.INFO)
        self.logger, self.field, self.seen = logger, field, []

    def __enter__(self):
        self.logger.addHandler(self)
        return self

    def __exit__(self, *exc) -> None:
        self.logger.removeHandler(self)

    def emit(self, record: logging.LogRecord) -> None:
        value = getattr(record, self.field, None)
        if value is not None:
            self.seen.append(dict(value))


class LearnerCosts(Reports):
    """While open, what each learner trained or loaded cost (``train.measure``'s reports
    on ``train.COSTS``), in order, in ``learners``::

        with LearnerCosts() as costs:
            qfunction.fit(...)
        costs.learners  # [{"learner": ..., "updates": ..., "seconds_per_update": ...}]
    """

    def __init__(self):
        super().__init__(train.COSTS, "cost")
        self.learners = self.seen


class ModelsKept(Reports):
    """While open, each model kept in or read from the run's models folder
    (``mbold.learning.store``), in ``models``."""

    def __init__(self):
        super().__init__(store.MODELS, "model")
        self.models = self.seen


def _relative(path: str, results_dir: str) -> str:
    """A kept model's path from the results folder of the preset (``../<base>/models/...``
    for a model of the base preset's); a model outside the results (a run by hand keeps
    its models in the cache) as it is."""
    where, here = Path(path).resolve(), Path(results_dir).resolve()
    return os.path.relpath(where, here) if where.is_relative_to(here.parent) else path


def deadline() -> float | None:
    """When the run's time is spent, as the runner says in ``MBOLD_DEADLINE``
    (``time.time()`` seconds), or None."""
    value = os.environ.get("MBOLD_DEADLINE")
    try:
        return float(value) if value else None
    except ValueError:
        raise ValueError(f"MBOLD_DEADLINE must be a time in seconds since the epoch, got {value!r}") from None


def replaying() -> dict | None:
    """The requalification's replay the runner asks for in ``MBOLD_REPLAY`` (JSON, the run
    context's ``replay``: ``mbold.study.requalify``), or None."""

    value = os.environ.get("MBOLD_REPLAY")
    return json.loads(value) if value else None


def remaking() -> tuple | None:
    """The models a forced run reads as kept, as the runner says in ``MBOLD_REMAKE`` (JSON,
    their SHA-256: the run context's ``remake``), or None."""

    value = os.environ.get("MBOLD_REMAKE")
    return tuple(json.loads(value)) if value else None


def resources(learners: list[dict]) -> dict:
    """The ``learners``' costs, the process's peak resident memory (MB) and, with CUDA,
    its peak allocated device memory (MB)."""

    import torch

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB on Linux, bytes on macOS
    peak_bytes = peak if sys.platform == "darwin" else peak * 1024
    return {"learners": learners, "peak_host_mb": peak_bytes / 2 ** 20,
            "peak_device_mb": torch.cuda.max_memory_allocated() / 2 ** 20 if torch.cuda.is_available() else None}


def _with_preset(name: str, preset: str, given: dict) -> dict:
    """The run's settings: each given mapping over the preset's; a None one, the preset's."""
    groups = NOTEBOOK[name].groups()
    unknown = sorted(set(given) - set(groups))
    if unknown:
        raise ValueError(f"notebook {name!r} has no settings {unknown[0]!r}; it takes {groups}")
    if all(given.get(g) is not None for g in groups):
        return {g: given[g] for g in groups}
    _, from_file, _, _ = presets.Presets(ROOT).load_params(preset, name)
    return {g: _over(from_file.get(g, {}), given.get(g)) for g in groups}


def _over(base: dict, given: dict | None) -> dict:
    if given is None:
        return base
    out = dict(base)
    for key, value in given.items():
        out[key] = _over(base[key], value) if isinstance(value, dict) and isinstance(base.get(key), dict) else value
    return out
