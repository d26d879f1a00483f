"""The study's runner: presets of parameter files, executed notebooks, records.

A preset is a folder ``params/<preset>/`` with one YAML file per notebook. Two
keys of a file are the runner's: ``tasks`` and ``seeds``, the (task, seed) runs
the notebook is executed for. Every other key overrides a variable of the
notebook's ``parameters`` cell and must exist there with the same type.

For each run the runner executes ``notebooks/<name>.py`` (a jupytext percent
notebook) with papermill and writes

    results/<preset>/notebooks/<name>-<task>-s<seed>.ipynb   the executed notebook
    results/<preset>/records/<name>-<task>-s<seed>.json      its result record

A run is up to date when its record holds the same parameters and notebook
source and the fingerprints of the records it depends on (the runs of its task
and seed of the notebooks in ``READS``; for ``tables``, every run), and those are up
to date in turn: changing the a1 notebook's parameters makes a2 and everything
that reads either stale. ``python -m mbold plan`` lists each run with the reason it is
stale. A run's record is replaced only when the run finishes (the notebook writes
a partial record that the runner renames into place), and one runner at a time
works on a results folder and on a cache (a file lock on each; a second runner
waits, saying which lock it waits for). Large artifacts live in the cache
(``mbold.cache``), so a rerun reuses what earlier runs computed.

    python -m mbold run --preset cpu [--notebook NAME ...] [--tasks T ...] [--seeds S ...] [--force]
                        [--jobs N | --scheduler ADDRESS]

The runs execute on Dask (``mbold.scheduler``).
"""
from __future__ import annotations

import argparse
import functools
import hashlib
import json
import logging
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from mbold import cache, options, provenance
from mbold.envs import TASKS

ROOT = Path(__file__).resolve().parents[1]
# Execution order: a notebook may use the artifacts of the ones before it.
NOTEBOOKS = ("a3_environments", "a1_distance", "a2_mpc", "b5_visual_foresight", "b3_gcbc", "b4_sorb",
             "c1_vae_distance", "c2_temporal_distance", "c3_q_policy", "a1_ablations", "b1_rig", "b2_dreamer", "tables")
# The notebooks whose records or artifacts each notebook reads (every one reads a3's
# dataset and test goals); a run waits for these alone, and is stale when one of them is.
READS = {
    "a3_environments": (),
    "a1_distance": ("a3_environments",),
    "a2_mpc": ("a3_environments", "a1_distance"),
    "b5_visual_foresight": ("a3_environments", "a2_mpc"),
    "b3_gcbc": ("a3_environments", "a2_mpc"),
    "b4_sorb": ("a3_environments", "a1_distance", "a2_mpc", "b3_gcbc"),
    "c1_vae_distance": ("a3_environments", "a1_distance", "a2_mpc"),
    "c2_temporal_distance": ("a3_environments", "a1_distance", "a2_mpc"),
    "c3_q_policy": ("a3_environments", "a1_distance", "a2_mpc"),
    "a1_ablations": ("a3_environments", "a1_distance", "a2_mpc"),
    "b1_rig": ("a3_environments", "a2_mpc"),
    "b2_dreamer": ("a3_environments", "a2_mpc"),
}
# Run once per preset, not per (task, seed), after the others (it reads every record).
STUDY_WIDE = ("tables",)
# Parameters that count something: at least 1 (0 allowed for the second set).
POSITIVE = {"episodes", "n_goals", "eval_goals", "iterations", "batch_size", "knn_frames", "cql_actions",
            "log_every", "checkpoint_every", "eval_pairs", "diagnostics_pairs", "video_width", "video_iterations",
            "video_batch_size", "video_eval_windows", "samples", "cem_iterations", "elites", "horizon", "execute",
            "latent", "maxdist", "shooting_actions", "bins", "graph_size", "vae_iterations", "vae_batch_size",
            "vae_checkpoint_every", "env_steps", "layers", "curve_every", "curve_goals", "batch_length"}
NON_NEGATIVE = {"workers", "n_gifs", "ladder_goals", "diagnostics_every", "cdna_kernels", "learning_starts", "imagine_starts"}
POSITIVE_REAL = {"lr", "alpha_lr", "video_lr", "sampling_k", "kl_weight"}
UNIT_INTERVAL = {"p", "gamma", "polyak"}  # in (0, 1]
# Parameters several notebooks must agree on (the dataset, the test goals, the goals planned for).
SHARED = ("episodes", "n_goals", "goal_seed", "eval_goals")
RUNNER_KEYS = ("tasks", "seeds")
# Parameters the runner sets itself for every run.
INJECTED = ("task", "seed", "preset", "results_dir", "record_path")
STATUS_EVERY = 600  # seconds between the parallel runner's lines on what is running


class StudyError(ValueError):
    """A problem with a preset, a notebook or a parameter file, found before running."""


@dataclass
class Run:
    notebook: str
    task: str | None  # None for a study-wide notebook
    seed: int | None
    params: dict
    source: Path
    params_file: Path
    preset: str

    @property
    def stem(self) -> str:
        return self.notebook if self.task is None else f"{self.notebook}-{self.task}-s{self.seed}"

    def inputs(self, source_text: str | None = None) -> str:
        """Hash of the parameters and of the notebook source (as executed, when given)."""
        text = self.source.read_text() if source_text is None else source_text
        blob = json.dumps({"params": self.params, "source": text}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def code(self, source_text: str | None = None) -> dict[str, str]:
        """The digest of each ``mbold`` module the notebook runs (``provenance.modules``)."""
        text = self.source.read_text() if source_text is None else source_text
        return provenance.code(provenance.modules(text))

    def fingerprint(self, source_text: str | None = None) -> str:
        """Hash of the inputs (parameters, notebook source) and of the code they run."""
        blob = json.dumps({"inputs": self.inputs(source_text), "code": self.code(source_text)}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class Study:
    root: Path = ROOT
    results: Path | None = None

    def __post_init__(self):
        self.root = Path(self.root)
        # absolute once: the kernels run in the checkout, the runner wherever it was started
        self.results = Path(self.results).expanduser().resolve() if self.results else self.root / "results"

    # --- presets and parameter files ---------------------------------------------
    def presets(self) -> list[str]:
        return sorted(p.name for p in (self.root / "params").iterdir() if p.is_dir())

    def notebook_defaults(self, name: str) -> dict:
        """Names and default values of a notebook's parameters cell."""
        return dict(_parameters_cell(self._source(name))[0])

    def notebook_types(self, name: str) -> dict:
        """The declared types (annotations) of a notebook's parameters, for those whose
        default is None: ``eval_goals: int | None = None``."""
        return dict(_parameters_cell(self._source(name))[1])

    def _source(self, name: str) -> Path:
        source = self.root / "notebooks" / f"{name}.py"
        if not source.exists():
            raise StudyError(f"notebook {name!r} not found: {source}")
        return source

    def load_params(self, preset: str, name: str) -> tuple[Path, dict, list, list]:
        if preset not in self.presets():
            raise StudyError(f"unknown preset {preset!r}: expected one of {self.presets()} "
                             f"(the folders of {self.root / 'params'})")
        path = self.root / "params" / preset / f"{name}.yaml"
        if not path.exists():
            raise StudyError(f"preset {preset!r} has no parameter file for notebook {name!r}: {path}")
        try:
            raw = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as e:
            raise StudyError(f"{path}: not valid YAML: {e}") from e
        if not isinstance(raw, dict):
            raise StudyError(f"{path}: expected a mapping of keys to values")
        defaults, types = self.notebook_defaults(name), self.notebook_types(name)
        tasks = raw.pop("tasks", list(TASKS))
        seeds = raw.pop("seeds", [0])
        if not isinstance(tasks, list) or not tasks or any(t not in TASKS for t in tasks):
            raise StudyError(f"{path}: key 'tasks' must be a non-empty list of {list(TASKS)}, got {tasks!r}")
        if not isinstance(seeds, list) or not seeds or any(type(s) is not int for s in seeds):
            raise StudyError(f"{path}: key 'seeds' must be a non-empty list of integers, got {seeds!r}")
        for key, value in raw.items():
            if key in INJECTED:
                raise StudyError(f"{path}: key {key!r} is set by the runner, not by a parameter file")
            if key not in defaults:
                known = sorted(k for k in defaults if k not in INJECTED)
                raise StudyError(f"{path}: unknown key {key!r}; notebook {name!r} takes {known} "
                                 f"(and the runner's {list(RUNNER_KEYS)})")
            _check_type(path, key, value, defaults[key], types.get(key))
            _check_range(path, key, value)
            why = options.check(key, value)
            if why:
                raise StudyError(f"{path}: key {key!r} {why}")
        return path, raw, tasks, seeds

    def check_shared(self, preset: str) -> None:
        """Every notebook of ``preset`` that has one of the ``SHARED`` parameters gives
        it the same value (its file's, else its notebook's default)."""
        seen: dict = {}
        for name in NOTEBOOKS:
            path, params, _, _ = self.load_params(preset, name)
            defaults = self.notebook_defaults(name)
            for key in SHARED:
                if key not in defaults:
                    continue
                value = params.get(key, defaults[key])
                if key in seen and seen[key][1] != value:
                    raise StudyError(f"{path}: {key} = {value!r}, but {seen[key][0]} has {key} = {seen[key][1]!r}; "
                                     f"the notebooks of a preset share it (the same dataset and test goals)")
                seen.setdefault(key, (path, value))

    def plan(self, preset: str, notebooks=None, tasks=None, seeds=None) -> list[Run]:
        """Every run of the selection, checked, in execution order."""
        names = list(notebooks or NOTEBOOKS)
        for n in names:
            if n not in NOTEBOOKS:
                raise StudyError(f"unknown notebook {n!r}: expected one of {list(NOTEBOOKS)}")
        for t in tasks or []:
            if t not in TASKS:
                raise StudyError(f"unknown task {t!r}: expected one of {list(TASKS)}")
        self.check_shared(preset)
        runs = []
        for name in sorted(names, key=NOTEBOOKS.index):
            path, params, file_tasks, file_seeds = self.load_params(preset, name)
            if name in STUDY_WIDE:  # with a task or seed selection, only when named
                if notebooks or not (tasks or seeds is not None):
                    runs.append(Run(name, None, None, dict(params), self.root / "notebooks" / f"{name}.py", path,
                                    preset))
                continue
            for task in file_tasks:
                if tasks and task not in tasks:
                    continue
                for seed in file_seeds:
                    if seeds is not None and seed not in seeds:
                        continue
                    runs.append(Run(name, task, seed, dict(params), self.root / "notebooks" / f"{name}.py",
                                    path, preset))
        if (tasks or seeds is not None) and not any(r.task is not None for r in runs):
            offered = {(n, t, sd) for n in names if n not in STUDY_WIDE
                       for _, _, ts, ss in [self.load_params(preset, n)] for t in ts for sd in ss}
            raise StudyError(f"preset {preset!r} has no run of {names if notebooks else 'any notebook'} for "
                             f"tasks {tasks or 'any'} and seeds {seeds if seeds is not None else 'any'}; its runs "
                             f"have tasks {sorted({t for _, t, _ in offered})} and seeds "
                             f"{sorted({sd for _, _, sd in offered})}")
        return runs

    # --- what is up to date ---------------------------------------------------------
    def paths(self, run: Run) -> tuple[Path, Path]:
        base = self.results / run.preset
        return base / "notebooks" / f"{run.stem}.ipynb", base / "records" / f"{run.stem}.json"

    def upstream(self, run: Run, runs: list[Run]) -> list[Run]:
        """The runs of ``runs`` whose records and artifacts ``run`` reads: every other
        run for a study-wide notebook; else the run of each notebook in ``READS`` of the
        same task and seed, or of the same task and every seed where that notebook does
        not run this seed (the a3 dataset, one seed for all)."""
        if run.task is None:
            return [r for r in runs if r.task is not None]
        out = []
        for name in READS[run.notebook]:
            same = [r for r in runs if r.notebook == name and r.task == run.task]
            mine = [r for r in same if r.seed == run.seed]
            out += mine or same
        return out

    def _record(self, run: Run) -> dict | None:
        try:
            return json.loads(self.paths(run)[1].read_text())
        except (OSError, ValueError):
            return None

    def status(self, runs: list[Run]) -> dict[str, str]:
        """For every run of ``runs`` (a whole preset's plan, so that dependencies are
        known): "" when up to date, else why it is not."""
        out: dict[str, str] = {}
        for run in runs:  # in execution order: a run's dependencies come first
            rec = self._record(run)
            if rec is None or not self.paths(run)[0].exists():
                out[run.stem] = "no record"
            elif provenance.sealed(rec) is None:
                out[run.stem] = "the record has no seal: written before records were sealed"
            elif not provenance.sealed(rec):
                out[run.stem] = "the record was changed after its run wrote it"
            elif rec.get("fingerprint") != run.fingerprint():
                modules = provenance.changed(run.code(), rec.get("code"))
                out[run.stem] = ("parameters or notebook changed" if rec.get("inputs") != run.inputs() else
                                 f"code changed: {', '.join(modules)}" if modules else "code changed")
            else:
                ups, seen = self.upstream(run, runs), rec.get("upstream") or {}
                stale = [u.stem for u in ups if out.get(u.stem)]
                changed = [u.stem for u in ups if not out.get(u.stem)
                           and seen.get(u.stem) != (self._record(u) or {}).get("fingerprint")]
                # the same fingerprint, run again after this run began: its content may differ
                # (its own upstream changed), and this run read the earlier one
                began = rec.get("started") or rec.get("finished") or ""
                again = [u.stem for u in ups if not out.get(u.stem) and u.stem not in changed
                         and (self._record(u) or {}).get("finished", "") > began]
                out[run.stem] = (f"depends on {', '.join(stale)}, not up to date" if stale else
                                 f"{', '.join(changed)} changed since it ran" if changed else
                                 f"{', '.join(again)} ran again since it ran" if again else "")
        return out

    # --- execution ------------------------------------------------------------------

    def execute(self, run: Run, progress: bool = True, upstream: list[Run] = ()) -> dict:
        """Run one notebook; its record lands only if it finishes (the previous one
        stays until then). ``upstream``: the runs it depends on, whose fingerprints
        the record keeps."""
        import jupytext
        import papermill as pm
        from traitlets.config import Config

        from mbold.system import machine

        nb_path, final_path = self.paths(run)
        rec_path = final_path.with_name(f".{final_path.stem}.partial.json")  # what the notebook writes
        nb_path.parent.mkdir(parents=True, exist_ok=True)
        rec_path.parent.mkdir(parents=True, exist_ok=True)
        params = {**run.params, "preset": run.preset, "results_dir": _shown(self.results / run.preset, self.root),
                  "record_path": _shown(rec_path, self.root)}
        if run.task is not None:
            params.update(task=run.task, seed=run.seed)
        rec_path.unlink(missing_ok=True)
        seen = {u.stem: (self._record(u) or {}).get("fingerprint") for u in upstream}
        source_text = run.source.read_text()  # the record's fingerprint is of what ran
        code, commit = run.code(source_text), provenance.commit(self.root)
        start = time.time()
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / f"{run.notebook}.ipynb"
            nb = jupytext.reads(source_text, fmt="py:percent")
            nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
            jupytext.write(nb, src, fmt="ipynb")
            out = Path(tmp) / "out.ipynb"
            # the kernel talks over Unix sockets in this run's own folder: TCP ports picked free
            # can be taken by another run's kernel or a Dask worker before the kernel binds them
            ipc = Config({"KernelManager": {"transport": "ipc", "ip": str(Path(tmp) / "kernel")}})
            try:
                pm.execute_notebook(str(src), str(out), parameters=params, kernel_name="python3",
                                    progress_bar=False, log_output=progress, cwd=str(self.root), config=ipc)
            finally:
                record = _read_json(rec_path)
                bad = not_finite(record) if record is not None else []
                if out.exists():  # keep the executed notebook, failed or not, for inspection
                    target = nb_path if record is not None and not bad else nb_path.with_suffix(".failed.ipynb")
                    cache.atomic_write_bytes(target, out.read_bytes())
        if record is None:
            raise RuntimeError(f"{run.stem}: the notebook ran but wrote no record to {rec_path}")
        if bad:
            kept = rec_path.with_name(f".{final_path.stem}.nan.json")
            rec_path.replace(kept)
            raise StudyError(f"{run.stem}: the record has NaN at {', '.join(bad[:5])}"
                             + (f" and {len(bad) - 5} more places" if len(bad) > 5 else "")
                             + f"; not recorded (kept as {kept}, the executed notebook as "
                               f"{nb_path.with_suffix('.failed.ipynb')}), the previous record stays")
        nb_path.with_suffix(".failed.ipynb").unlink(missing_ok=True)
        record.update(notebook=run.notebook, task=run.task, seed=run.seed, preset=run.preset, machine=machine(),
                      params=run.params, params_file=str(run.params_file.relative_to(self.root)),
                      inputs=run.inputs(source_text), code=code, commit=commit,
                      fingerprint=run.fingerprint(source_text), upstream=seen, wall_seconds=time.time() - start,
                      started=time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(start)),
                      finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
        record["seal"] = provenance.seal(record)
        cache.atomic_write_json(final_path, record)
        rec_path.unlink(missing_ok=True)
        return record

    def run(self, preset: str, notebooks=None, tasks=None, seeds=None, force: bool = False,
            progress: bool = True, jobs: int = 1, scheduler: str | None = None, yes: bool = False) -> list[dict]:
        """Execute the selection's runs that are not up to date on Dask
        (``mbold.scheduler``): a local cluster of ``jobs`` workers, or the cluster of
        ``scheduler``. A run starts once the runs it reads (``READS``) of its task and
        seed have finished (a study-wide run, once all others have); among the runs
        ready, the one on the longest remaining path of work goes first. Each
        of ``jobs`` local workers computes with ``cores // jobs`` threads. A failed
        run's dependants do not run; the others do, then the first error is raised.
        Before any run starts, what the runs to do need is estimated (``mbold.budget``):
        more disk or memory than there is is refused, more than ``budget.MAX_HOURS``
        needs ``yes``.
        """
        if type(jobs) is not int or jobs < 1:
            raise StudyError(f"jobs must be a positive integer, got {jobs!r}")
        runs = self.plan(preset, notebooks, tasks, seeds)
        self.check_folders(preset)
        with self.locks(preset):
            return self._run(preset, runs, force, progress, jobs, scheduler, yes)

    def _run(self, preset: str, runs: list, force: bool, progress: bool, jobs: int,
             scheduler: str | None, yes: bool = False) -> list[dict]:
        from mbold import budget
        from mbold import scheduler as dask_runs

        full = self.plan(preset)
        state = self.status(full)
        todo = [r for r in runs if force or state[r.stem]]
        print(f"preset {preset}: {len(runs)} runs, {len(runs) - len(todo)} up to date, {len(todo)} to run"
              + (f", {jobs} at a time" if jobs > 1 and len(todo) > 1 else ""), flush=True)
        RunnerLog.load(self.results / preset / "runner.json")  # an unreadable log is named even with nothing to do
        if not todo:
            return []
        budget.check(self, todo, jobs, confirmed=yes)
        expected = {r.stem: self.previous_wall_seconds(r) for r in todo}
        log = RunnerLog(self.results / preset / "runner.json", jobs)
        try:
            return dask_runs.run_graph(self, todo, full, jobs, progress, expected, log, scheduler, STATUS_EVERY)
        finally:
            log.beat()

    def check_folders(self, preset: str) -> None:
        """The results folder and the cache are folders this process can write to."""
        for folder, what in ((self.results / preset, "the results folder (--results)"),
                             (cache.root(), "the cache (MBOLD_CACHE)")):
            above = next((p for p in [folder, *folder.parents] if p.exists()), None)
            if above is not None and not above.is_dir():
                raise StudyError(f"{what} {folder}: {above} is a file, not a folder")
            try:
                folder.mkdir(parents=True, exist_ok=True)
                with tempfile.TemporaryFile(dir=folder):
                    pass
            except OSError as e:
                raise StudyError(f"{what} {folder}: cannot be written to ({e.strerror or e})") from e

    def locks(self, preset: str):
        """The results folder's and the cache's locks, held for a whole invocation; a
        second runner says which one it waits for, and waits."""
        import contextlib

        from filelock import FileLock, Timeout

        stack = contextlib.ExitStack()
        for folder in (self.results / preset, cache.root()):
            folder.mkdir(parents=True, exist_ok=True)
            lock = FileLock(str(folder / ".runner.lock"))
            try:
                lock.acquire(timeout=0)
            except Timeout:
                print(f"another runner holds {folder / '.runner.lock'}; waiting for it to finish", flush=True)
                lock.acquire()
            stack.callback(lock.release)
        return stack

    def previous_wall_seconds(self, run: Run) -> float | None:
        """How long the run took when it last ran: its record, even if out of date,
        else, with results elsewhere (``--results``), the checkout's own record of it
        (the committed results), so that a study in a new results folder still knows
        which runs are long."""
        own = self.paths(run)[1]
        for path in (own, self.root / "results" / own.relative_to(self.results)):
            seconds = (_read_json(path) or {}).get("wall_seconds")
            if isinstance(seconds, (int, float)):
                return float(seconds)
        return None


def _read_json(path: Path):
    """The JSON in ``path``, or None when there is none or it cannot be read."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def not_finite(value, path: str = "") -> list[str]:
    """Where a record (nested dicts and lists) holds NaN, as ``key.key[i]`` paths."""
    if isinstance(value, float) and math.isnan(value):
        return [path or "(the record)"]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in not_finite(v, f"{path}.{k}" if path else str(k))]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in not_finite(v, f"{path}[{i}]")]
    return []


class RunnerLog:
    """``results/<preset>/runner.json``: each invocation of the runner, its number of
    parallel jobs, when it started, how long it has been running (updated every
    minute and after each run, so an interrupted invocation keeps its time) and the
    runs it finished. A study resumed over several invocations took the sum. The
    invocation is on file from the start, so that a notebook it runs (the tables)
    counts it."""

    def __init__(self, path: Path, jobs: int):
        self.path = path
        self.data = self.load(path)
        self.t0 = time.time()
        self.entry = {"started": time.strftime("%Y-%m-%dT%H:%M:%S"), "jobs": jobs, "cores": os.cpu_count(),
                      "seconds": 0.0, "runs": {}}
        self.data["invocations"].append(self.entry)
        self.beat()

    @staticmethod
    def load(path: Path) -> dict:
        """The log at ``path`` (none yet: no invocations); one that cannot be read is
        moved aside (``cache.move_aside``) with a warning, never silently replaced."""
        if not path.exists():
            return {"invocations": []}
        try:
            data = json.loads(path.read_text())
            if not isinstance(data, dict) or not isinstance(data.get("invocations"), list):
                raise ValueError("no list of invocations")
            return data
        except (OSError, ValueError) as e:
            moved = cache.move_aside(path)
            print(f"warning: {path} cannot be read ({e}); moved to {moved}, and the study's time on record "
                  f"starts again from this invocation", file=sys.stderr, flush=True)
            return {"invocations": []}

    def beat(self) -> None:
        self.entry["seconds"] = time.time() - self.t0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        cache.atomic_write_json(self.path, self.data)

    def done(self, stem: str, seconds: float) -> None:
        self.entry["runs"][stem] = round(seconds, 1)
        self.beat()


def estimate(run: Run, expected: dict, done: dict) -> float:
    """Seconds ``run`` should take: its previous wall time (``expected``, by stem)
    where its record has one, else the mean of its notebook's runs finished so far
    (``done``: wall seconds per notebook), else the mean of every run finished so far
    (0 before any)."""
    if expected.get(run.stem):
        return expected[run.stem]
    same = done.get(run.notebook) or [s for seconds in done.values() for s in seconds]
    return sum(same) / len(same) if same else 0.0


def remaining(todo: list, expected: dict, done: dict) -> float:
    """Seconds the runs ``todo`` should take, each as ``estimate`` says."""
    return sum(estimate(r, expected, done) for r in todo)


def _shown(path: Path, root: Path) -> str:
    """``path`` relative to the checkout when inside it (notebooks run from there)."""
    try:
        return str(path.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path)


class _CheckedParameters(logging.Filter):
    """Drops papermill's "Passed unknown parameter" warning: the study has checked every
    parameter against the notebook's parameters cell before the run (``Study.load_params``),
    and papermill's own check does not read annotations such as ``int | None``, so it
    warns of parameters the notebook has."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Passed unknown parameter")


logging.getLogger("papermill").addFilter(_CheckedParameters())


def _parameters_cell(source: Path) -> tuple[dict, dict]:
    """(defaults, annotations) of the notebook's cell tagged ``parameters``, read once
    per version of the file."""
    return _parse_parameters(str(source), source.stat().st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _parse_parameters(source: str, mtime_ns: int) -> tuple[dict, dict]:
    import jupytext

    nb = jupytext.read(source)
    cells = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    if len(cells) != 1:
        raise StudyError(f"{source}: expected one cell tagged 'parameters', found {len(cells)}")
    values: dict = {}
    exec(compile(cells[0].source, f"{source}:parameters", "exec", dont_inherit=True), {}, values)
    annotations = dict(values.pop("__annotations__", {}))
    return {k: v for k, v in values.items() if not k.startswith("_")}, annotations


def _check_range(path: Path, key: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    bad = ((key in POSITIVE and value < 1) or (key in NON_NEGATIVE and value < 0)
           or (key in POSITIVE_REAL and value <= 0) or (key in UNIT_INTERVAL and not 0 < value <= 1))
    if bad:
        need = ("at least 1" if key in POSITIVE else "at least 0" if key in NON_NEGATIVE
                else "positive" if key in POSITIVE_REAL else "in (0, 1]")
        raise StudyError(f"{path}: key {key!r} must be {need}, got {value!r}")


def _check_type(path: Path, key: str, value, default, declared=None) -> None:
    expected = type(default)
    if default is None:
        if declared is None or value is None:
            return
        allowed = tuple(t for t in getattr(declared, "__args__", (declared,)) if t is not type(None))
        ok = isinstance(value, allowed) and not (isinstance(value, bool) and bool not in allowed)
        if float in allowed and isinstance(value, int) and not isinstance(value, bool):
            ok = True
        if not ok:
            raise StudyError(f"{path}: key {key!r} must be {declared} (as the notebook declares), "
                             f"got {type(value).__name__} {value!r}")
        return
    ok = isinstance(value, expected) and not (expected is int and isinstance(value, bool))
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        ok = True
    if expected is list and isinstance(value, list) and default and value:
        ok = all(isinstance(v, type(default[0])) for v in value)
    if expected is dict and ok and default and set(default) <= set(TASKS):  # a value per task
        kinds = {type(v) for v in default.values()}
        wrong = [k for k in value if k not in TASKS]
        if wrong:
            raise StudyError(f"{path}: key {key!r} holds a value per task: {wrong[0]!r} is not one of {list(TASKS)}")
        bad = [k for k, v in value.items() if type(v) not in kinds and not (float in kinds and type(v) is int)]
        if bad:
            raise StudyError(f"{path}: key {key!r}: the value of {bad[0]!r} must be of type "
                             f"{' or '.join(sorted(t.__name__ for t in kinds))} (like the notebook's default "
                             f"{default!r}), got {value[bad[0]]!r}")
    if not ok:
        raise StudyError(f"{path}: key {key!r} must be of type {expected.__name__} "
                         f"(like the notebook's default {default!r}), got {type(value).__name__} {value!r}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mbold", description="Run the MBOLD study's notebooks.")
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="execute the notebooks of a preset")
    r.add_argument("--preset", default="cpu", help="folder of params/ (smoke, cpu, paper)")
    r.add_argument("--notebook", nargs="+", help=f"only these notebooks, of {list(NOTEBOOKS)}")
    r.add_argument("--tasks", nargs="+", help=f"only these tasks, of {list(TASKS)}")
    r.add_argument("--seeds", nargs="+", type=int, help="only these seeds")
    r.add_argument("--force", action="store_true", help="rerun runs that are up to date")
    r.add_argument("--results", help="results folder (default: results/ of the checkout)")
    r.add_argument("--jobs", type=int, default=1,
                   help="Dask workers of the local cluster, each running one run at a time with cores/jobs threads "
                        "(default 1; the cpu preset is timed with 2; with GPUs: one worker per GPU)")
    r.add_argument("--scheduler", help="address of a running Dask scheduler to use instead of a local cluster "
                                       "(every worker must see this checkout, --results and MBOLD_CACHE)")
    r.add_argument("--yes", action="store_true",
                   help="go on when the runs to do should take longer than the runner's limit (mbold.budget)")
    p = sub.add_parser("plan", help="list the runs of a preset, whether they are up to date, and why not")
    p.add_argument("--preset", default="cpu")
    p.add_argument("--results", help="results folder (default: results/ of the checkout)")
    args = ap.parse_args(argv)
    import logging

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for noisy in ("traitlets", "asyncio", "distributed", "tornado", "bokeh"):
        logging.getLogger(noisy).setLevel(logging.ERROR)
    try:
        if args.command == "plan":
            from mbold import budget

            study = Study(results=args.results)
            runs = study.plan(args.preset)
            state = study.status(runs)
            for stem, why in state.items():
                print(f"done  {stem}" if not why else f"todo  {stem}  ({why})")
            todo = [r for r in runs if state[r.stem]]
            if todo:
                print(budget.estimate(study, todo, jobs=1).line() + " (one run at a time)")
            return 0
        Study(results=args.results).run(args.preset, args.notebook, args.tasks, args.seeds, args.force,
                                        jobs=args.jobs, scheduler=args.scheduler, yes=args.yes)
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0
