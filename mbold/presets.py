"""Presets: the parameter files of ``params/<preset>/``, checked, and the runs they make.

A preset is a folder with one YAML file per notebook. Two keys of a file are the
runner's: ``tasks`` and ``seeds``, the (task, seed) runs the notebook is executed
for. Every other key overrides a variable of the notebook's ``parameters`` cell and
must exist there with the same type, within its range and, for an enumerated
setting, among its allowed values (``mbold.options``). ``Presets(root).plan(preset)``
loads and checks every file of the preset once and returns its runs in execution
order; ``upstream`` says which runs a run reads.
"""
from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import yaml

from mbold import options, provenance
from mbold.envs import TASKS

@dataclass(frozen=True)
class Notebook:
    """What the runner knows of a notebook: the notebooks whose records or artifacts it
    reads (a run waits for these alone, and is stale when one of them is), whether it
    computes on a device (a GPU where the cluster has them), and whether it runs once
    per preset, after every other run, rather than per (task, seed)."""

    reads: tuple = ("a3_environments",)  # every notebook reads a3's dataset and test goals
    device: bool = True
    study_wide: bool = False


A2 = ("a3_environments", "a1_distance", "a2_mpc")
# In execution order: a notebook may use the artifacts of the ones before it.
NOTEBOOK = {
    "a3_environments": Notebook(reads=(), device=False),
    "a1_distance": Notebook(),
    "a2_mpc": Notebook(reads=A2[:2]),
    "b5_visual_foresight": Notebook(reads=("a3_environments", "a2_mpc")),
    "b3_gcbc": Notebook(reads=("a3_environments", "a2_mpc")),
    "b4_sorb": Notebook(reads=(*A2, "b3_gcbc")),
    "c1_vae_distance": Notebook(reads=A2),
    "c2_temporal_distance": Notebook(reads=A2),
    "c3_q_policy": Notebook(reads=A2),
    "a1_ablations": Notebook(reads=A2),
    "b1_rig": Notebook(reads=("a3_environments", "a2_mpc")),
    "b2_dreamer": Notebook(reads=("a3_environments", "a2_mpc")),
    "tables": Notebook(reads=(), device=False, study_wide=True),  # reads every record
}
NOTEBOOKS = tuple(NOTEBOOK)
READS = {name: nb.reads for name, nb in NOTEBOOK.items() if not nb.study_wide}
STUDY_WIDE = tuple(name for name, nb in NOTEBOOK.items() if nb.study_wide)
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


class Presets:
    """The presets of the checkout at ``root``."""

    def __init__(self, root: Path):
        self.root = Path(root)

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

    def load(self, preset: str) -> dict:
        """Every parameter file of ``preset``, checked: notebook -> (path, params, tasks, seeds)."""
        files = {name: self.load_params(preset, name) for name in NOTEBOOKS}
        self.check_shared(files)
        return files

    def check_shared(self, files: dict) -> None:
        """Every notebook of the loaded ``files`` that has one of the ``SHARED``
        parameters gives it the same value (its file's, else its notebook's default)."""
        seen: dict = {}
        for name, (path, params, _, _) in files.items():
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
        files = self.load(preset)
        runs = []
        for name in sorted(names, key=NOTEBOOKS.index):
            path, params, file_tasks, file_seeds = files[name]
            source = self.root / "notebooks" / f"{name}.py"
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
        not run this seed (the a3 dataset, one seed for all)."""
        if run.task is None:
            return [r for r in runs if r.task is not None]
        out = []
        for name in READS[run.notebook]:
            same = [r for r in runs if r.notebook == name and r.task == run.task]
            mine = [r for r in same if r.seed == run.seed]
            out += mine or same
        return out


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


