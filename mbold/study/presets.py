"""Presets: the parameter files of ``params/<preset>/``, checked, and the runs they make.

A preset is a folder: ``study.yaml`` holds what several notebooks share (the runs'
``tasks`` and ``seeds``, the ``dataset``, the test ``goals``, the ``eval_goals``
planned for, the ``device``), and one file per notebook its own settings, one
mapping per config dataclass (``planner: {samples: 200}`` is
``CEMConfig(samples=200)``; ``method`` is the notebook's method, ``evaluation``
what it measures), with ``tasks`` and ``seeds`` where its runs differ from the
study's. A setting left out is the dataclass's default: the appendix's value, or
the authors' release's where the appendix is silent. A notebook that plans may set
its own ``eval_goals`` (an ablation on fewer goals than the main table's). Which settings a notebook
takes is its declaration's (``mbold.study.manifest``).

A preset may derive from another: ``base: paper`` in its ``study.yaml`` makes every
file the base preset's, with this preset's file of the same name (where there is
one) laid over it: a key's mapping of settings is merged field by field, any other
value replaced. ``paper-dry`` is the paper preset with its long counts cut. ``Presets(root).plan(preset)``
loads and checks every file of the preset once (the dataclasses check the values)
and returns its runs in execution order; ``upstream`` says which runs a run reads.
A preset runs every notebook declared ``everywhere`` (``mbold.study.manifest``), or
the ones its own ``study.yaml`` names under ``notebooks``: a derived preset that
runs part of the study, beside its base's records, which its notebooks may read
(``Notebook.base_reads``: ``base_upstream``). A notebook with no file in a preset (nor in
its base) runs at its configs' defaults: the appendix's values, or the release's.
"""
from __future__ import annotations

import functools
import hashlib
import importlib
import json
from dataclasses import dataclass
from pathlib import Path

import yaml

from mbold.core import settings
from mbold.study import provenance
from mbold.study.manifest import NOTEBOOK, NOTEBOOKS, READS, SHARED, STUDY_WIDE  # noqa: F401

TASKS = settings.TASKS
STUDY_FILE = "study.yaml"
STUDY_KEYS = (*SHARED, "eval_goals", "device")  # study.yaml's settings besides the runs' tasks and seeds
BASE_KEY = "base"  # study.yaml: the preset this one derives from
NOTEBOOKS_KEY = "notebooks"  # study.yaml: the notebooks the preset runs (default: every one declared everywhere)
DEFAULT_SEEDS = [0]
RUNNER_KEYS = ("tasks", "seeds")
# Parameters the runner sets itself for every run.
INJECTED = ("task", "seed", "preset", "results_dir", "record_path")


def config_class(ref: str):
    """The dataclass ``"module:Class"`` names."""
    module, name = ref.split(":")
    return getattr(importlib.import_module(module), name)


def _python(source: Path, text: str | None = None) -> list[str]:
    """The ``mbold`` modules the notebook at ``source`` (its ``text``) runs; a
    ``StudyError`` naming the file and the line where a cell is not Python."""
    try:
        return provenance.modules(source.read_text() if text is None else text)
    except SyntaxError as e:
        raise StudyError(f"{source}: {e.msg}") from None


def stem(notebook: str, task: str | None, seed: int | None) -> str:
    """The name of a run's record, notebook and progress: ``a2_mpc-reach-s0``."""
    return notebook if task is None else f"{notebook}-{task}-s{seed}"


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
        return stem(self.notebook, self.task, self.seed)

    def inputs(self, source_text: str | None = None) -> str:
        """Hash of which run this is (notebook, task, seed), its parameters and the
        notebook source (as executed, when given), its declaration aside
        (``provenance.without_study``)."""
        text = provenance.without_study(self.source.read_text() if source_text is None else source_text)
        blob = json.dumps({"run": [self.notebook, self.task, self.seed], "params": self.params, "source": text},
                          sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def code(self, source_text: str | None = None) -> dict[str, str]:
        """The digest of each ``mbold`` module the notebook runs (``provenance.modules``),
        less those that judge outcomes rather than compute them (``provenance.computing``)
        for every run but the study-wide ones (the tables), which judge."""
        text = self.source.read_text() if source_text is None else source_text
        names = _python(self.source, text)
        return provenance.code(names if NOTEBOOK[self.notebook].study_wide else provenance.computing(names))

    def fingerprint(self, source_text: str | None = None) -> str:
        """Hash of the inputs (parameters, notebook source) and of the code they run."""
        blob = json.dumps({"inputs": self.inputs(source_text), "code": self.code(source_text)}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


class Presets:
    """The presets of the checkout at ``root``."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._plans: dict = {}  # preset -> its whole plan, for base_upstream

    def presets(self) -> list[str]:
        return sorted(p.name for p in (self.root / "params").iterdir() if p.is_dir())

    def notebook_defaults(self, name: str) -> dict:
        """Names and default values of a notebook's parameters cell."""
        return dict(_parameters_cell(self._source(name)))

    def _source(self, name: str) -> Path:
        source = self.root / "notebooks" / f"{name}.py"
        if not source.exists():
            raise StudyError(f"notebook {name!r} not found: {source}")
        return source

    def base(self, preset: str) -> str | None:
        """The preset ``preset`` derives from (``base`` in its study.yaml), or None."""
        path = self._folder(preset) / STUDY_FILE
        base = _yaml(path).get(BASE_KEY) if path.exists() else None
        if base is None:
            return None
        if base not in self.presets() or base == preset:
            raise StudyError(f"{path}: key {BASE_KEY!r}: {base!r} is not another preset of {self.presets()}")
        if self.base(base) is not None:
            raise StudyError(f"{path}: key {BASE_KEY!r}: preset {base!r} derives from another itself")
        return base

    def _folder(self, preset: str) -> Path:
        if preset not in self.presets():
            raise StudyError(f"unknown preset {preset!r}: expected one of {self.presets()} "
                             f"(the folders of {self.root / 'params'})")
        return self.root / "params" / preset

    def _read(self, preset: str, filename: str) -> tuple[Path, dict]:
        """A file of ``preset`` over its base's (where it derives from one): (the path that
        names it, its keys). A notebook's file that neither has is no settings: its
        configs' defaults."""
        path, base = self._folder(preset) / filename, self.base(preset)
        if base is None and not path.exists() and filename == STUDY_FILE:
            raise StudyError(f"preset {preset!r} has no file {filename}: {path}")
        raw = {k: v for k, v in _yaml(path).items() if k not in (BASE_KEY, NOTEBOOKS_KEY)} if path.exists() else {}
        if base is None:
            return path, raw
        base_path, under = self._read(base, filename)
        merged = {**under, **{k: {**under[k], **v} if isinstance(v, dict) and isinstance(under.get(k), dict) else v
                              for k, v in raw.items()}}
        return (path if path.exists() else base_path), merged

    def notebooks(self, preset: str) -> tuple:
        """The notebooks ``preset`` runs, in execution order: those its own ``study.yaml``
        names under ``notebooks``, else every notebook declared ``everywhere``."""
        path = self._folder(preset) / STUDY_FILE
        named = _yaml(path).get(NOTEBOOKS_KEY) if path.exists() else None
        if named is None:
            return tuple(n for n in NOTEBOOKS if NOTEBOOK[n].everywhere)
        if not isinstance(named, list) or not named or any(n not in NOTEBOOKS for n in named):
            raise StudyError(f"{path}: key {NOTEBOOKS_KEY!r} must be a non-empty list of notebooks of "
                             f"{list(NOTEBOOKS)}, got {named!r}")
        return tuple(n for n in NOTEBOOKS if n in named)

    def study(self, preset: str) -> tuple[Path, dict, list, list]:
        """``study.yaml`` of ``preset``, checked: (path, shared settings, tasks, seeds)."""
        path, raw = self._read(preset, STUDY_FILE)
        tasks, seeds = _runs(path, raw, list(TASKS), DEFAULT_SEEDS)
        for key, value in raw.items():
            if key not in STUDY_KEYS:
                raise StudyError(f"{path}: unknown key {key!r}; {STUDY_FILE} takes {list(STUDY_KEYS)} and "
                                 f"{list(RUNNER_KEYS)}")
            if key in SHARED:
                if "task" in _mapping(path, key, value):
                    raise StudyError(f"{path}: key {key!r}: 'task' is each run's own, not a setting")
                for task in tasks:
                    _build(path, key, config_class(SHARED[key]), {**_mapping(path, key, value), "task": task}, task)
        raw["eval_goals"] = _eval_goals(path, raw.get("eval_goals"))
        why = settings.check_device(raw.setdefault("device", "auto"))
        if why:
            raise StudyError(f"{path}: key 'device' {why}")
        return path, {k: raw.get(k, {}) for k in STUDY_KEYS}, tasks, seeds

    def load_params(self, preset: str, name: str, study=None) -> tuple[Path, dict, list, list]:
        """Notebook ``name``'s file of ``preset``, checked: (path, the run's parameters
        (``study``: the shared settings it reads; one mapping per config), tasks, seeds)."""
        nb = NOTEBOOK.get(name)
        if nb is None:
            raise StudyError(f"unknown notebook {name!r}: expected one of {list(NOTEBOOKS)}")
        _, shared, study_tasks, study_seeds = study or self.study(preset)
        path, raw = self._read(preset, f"{name}.yaml")
        tasks, seeds = _runs(path, raw, study_tasks, study_seeds)
        groups = nb.configs()
        params = {"study": {k: shared[k] for k in nb.shared}} if nb.shared else {}
        for key, value in raw.items():
            if key in INJECTED:
                raise StudyError(f"{path}: key {key!r} is set by the runner, not by a parameter file")
            if key == "eval_goals" and key in nb.shared:  # a planning notebook may plan on fewer goals
                continue
            if key in STUDY_KEYS:
                raise StudyError(f"{path}: key {key!r} is shared by the preset's notebooks: set it in {STUDY_FILE}")
            if key not in groups:
                raise StudyError(f"{path}: unknown key {key!r}; notebook {name!r} takes {list(groups)} "
                                 f"(and the runner's {list(RUNNER_KEYS)})")
            value = _mapping(path, key, value)
            if key == "evaluation":
                wrong = [k for k in value if k not in nb.evaluation]
                if wrong:
                    raise StudyError(f"{path}: key 'evaluation': notebook {name!r} reads {list(nb.evaluation)} "
                                     f"of it, not {wrong[0]!r}")
            cls = config_class(groups[key])
            for task in tasks:
                _build(path, key, cls, value, task)
        if "eval_goals" in raw:
            params["study"]["eval_goals"] = _eval_goals(path, raw["eval_goals"])
        params.update({key: dict(raw.get(key) or {}) for key in groups})
        runner = INJECTED[2:] if nb.study_wide else INJECTED
        missing = [k for k in [*params, *runner] if k not in self.notebook_defaults(name)]
        if missing:
            raise StudyError(f"{self._source(name)}: the parameters cell has no {missing[0]!r}, which the runner sets")
        return path, params, tasks, seeds

    def load(self, preset: str) -> dict:
        """Every parameter file of ``preset``, checked: notebook -> (path, params, tasks, seeds)."""
        study = self.study(preset)
        return {name: self.load_params(preset, name, study) for name in self.notebooks(preset)}

    def plan(self, preset: str, notebooks=None, tasks=None, seeds=None) -> list[Run]:
        """Every run of the selection, checked, in execution order."""
        runs_here = self.notebooks(preset)
        names = list(notebooks or runs_here)
        for n in names:
            if n not in runs_here:
                raise StudyError(f"unknown notebook {n!r}: preset {preset!r} runs {list(runs_here)}")
        for t in tasks or []:
            if t not in TASKS:
                raise StudyError(f"unknown task {t!r}: expected one of {list(TASKS)}")
        files = self.load(preset)
        runs = []
        for name in sorted(names, key=NOTEBOOKS.index):
            path, params, file_tasks, file_seeds = files[name]
            source = self.root / "notebooks" / f"{name}.py"
            _python(source)
            if NOTEBOOK[name].base_reads and self.base(preset) is None:
                raise StudyError(f"{self._folder(preset) / STUDY_FILE}: notebook {name!r} reads the records of the "
                                 f"preset this one derives from ({list(NOTEBOOK[name].base_reads)}), and preset "
                                 f"{preset!r} derives from none (key {BASE_KEY!r})")
            if name in STUDY_WIDE:  # with a task or seed selection, only when named
                if notebooks or not (tasks or seeds is not None):
                    runs.append(Run(name, None, None, dict(params), source, path, preset))
                continue
            runs += [Run(name, task, seed, dict(params), source, path, preset) for task in file_tasks
                     if not tasks or task in tasks for seed in file_seeds if seeds is None or seed in seeds]
        if (tasks or seeds is not None) and not any(r.task is not None for r in runs):
            offered = [(files[n][2], files[n][3]) for n in names if n not in STUDY_WIDE]
            raise StudyError(f"preset {preset!r} has no run of {names if notebooks else 'any notebook'} for "
                             f"tasks {tasks or 'any'} and seeds {seeds if seeds is not None else 'any'}; its runs "
                             f"have tasks {sorted({t for ts, _ in offered for t in ts})} and seeds "
                             f"{sorted({sd for _, ss in offered for sd in ss})}")
        return runs

    @staticmethod
    def upstream(run: Run, runs: list[Run]) -> list[Run]:
        """The runs of ``runs`` whose records and artifacts ``run`` reads: every other
        run for a study-wide notebook; else the run of each notebook in ``READS`` of the
        same task and seed, or of the same task and every seed where that notebook does
        not run this seed (the a3 dataset, one seed for all); and, for a notebook that
        trains a model shared by the seeds (a2's video model, ``Notebook.video``), its
        own run of the task's lowest seed, which trains it once for all."""
        if run.task is None:
            return [r for r in runs if r.task is not None]
        out = []
        if NOTEBOOK[run.notebook].video:
            first = min((r for r in runs if r.notebook == run.notebook and r.task == run.task), key=lambda r: r.seed)
            out += [first] if first.seed != run.seed else []
        for name in READS[run.notebook]:
            same = [r for r in runs if r.notebook == name and r.task == run.task]
            mine = [r for r in same if r.seed == run.seed]
            out += mine or same
        return out

    def base_upstream(self, run: Run) -> list[Run]:
        """The runs of the base preset whose records ``run`` reads (``Notebook.base_reads``):
        of each such notebook, the base's run of the same task and seed, or of the same task
        and every seed where it does not run this seed; [] for a preset with no base."""
        base, reads = self.base(run.preset), NOTEBOOK[run.notebook].base_reads
        if base is None or not reads or run.task is None:
            return []
        out = []
        for name in reads:
            same = [r for r in self.whole_plan(base) if r.notebook == name and r.task == run.task]
            out += [r for r in same if r.seed == run.seed] or same
        return out

    def whole_plan(self, preset: str) -> list[Run]:
        """Every run of ``preset`` (``plan``), made once per ``Presets``."""
        if preset not in self._plans:
            self._plans[preset] = self.plan(preset)
        return self._plans[preset]


def ref(run: Run, preset: str) -> str:
    """How a record of a run of ``preset`` names ``run`` among those it read (``upstream``):
    its stem, or ``<its preset>/<its stem>`` for a run of the base preset."""
    return run.stem if run.preset == preset else f"{run.preset}/{run.stem}"


class _Strict(yaml.SafeLoader):
    """YAML as a params file may say it: a key once per mapping, no anchors and aliases
    (an alias repeats what a file of settings should say where it is meant, and nested
    aliases expand a short file into gigabytes)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise yaml.MarkedYAMLError(None, None, "an alias (*name): params files take no anchors or aliases; "
                                                   "write the value where it is meant", mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise yaml.MarkedYAMLError("in a mapping", node.start_mark,
                                           f"the key {key!r} a second time (first at line {seen[key] + 1})",
                                           key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


def _yaml(path: Path) -> dict:
    try:
        raw = yaml.load(path.read_text(), Loader=_Strict) or {}
    except yaml.YAMLError as e:
        raise StudyError(f"{path}: not valid YAML: {str(e)[:600]}") from e
    if not isinstance(raw, dict):
        raise StudyError(f"{path}: expected a mapping of keys to values")
    return raw


def _parameters_cell(source: Path) -> dict:
    """Names and default values of the notebook's cell tagged ``parameters``, read
    once per version of the file."""
    return _parse_parameters(str(source), source.stat().st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _parse_parameters(source: str, mtime_ns: int) -> dict:
    import jupytext

    nb = jupytext.read(source)
    cells = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    if len(cells) != 1:
        raise StudyError(f"{source}: expected one cell tagged 'parameters', found {len(cells)}")
    values: dict = {}
    exec(compile(cells[0].source, f"{source}:parameters", "exec", dont_inherit=True), {}, values)
    return {k: v for k, v in values.items() if not k.startswith("_")}


def _runs(path: Path, raw: dict, tasks: list, seeds: list) -> tuple[list, list]:
    """The ``tasks`` and ``seeds`` of a file (popped from ``raw``), else the given ones."""
    tasks, seeds = raw.pop("tasks", tasks), raw.pop("seeds", seeds)
    if not isinstance(tasks, list) or not tasks or any(t not in TASKS for t in tasks):
        raise StudyError(f"{path}: key 'tasks' must be a non-empty list of {list(TASKS)}, got {tasks!r}")
    if not isinstance(seeds, list) or not seeds or any(type(s) is not int for s in seeds):
        raise StudyError(f"{path}: key 'seeds' must be a non-empty list of integers, got {seeds!r}")
    return tasks, seeds


def _eval_goals(path: Path, value):
    if value is not None and (type(value) is not int or value < 1):
        raise StudyError(f"{path}: key 'eval_goals' must be a positive integer or null (every test goal), "
                         f"got {value!r}")
    return value


def _mapping(path: Path, key: str, value) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise StudyError(f"{path}: key {key!r} must be a mapping of settings, got {value!r}")
    return value


def _build(path: Path, key: str, cls, values: dict, task: str):
    try:
        return settings.build(cls, values, task)
    except (TypeError, ValueError) as e:
        raise StudyError(f"{path}: key {key!r}: {e}") from None
