"""What the study knows of each notebook, declared with the notebook: what it reads, its
settings, where it runs, what its record holds and offers the tables.

Each notebook of ``notebooks/`` has a cell tagged ``study`` (its last) that sets ``STUDY``
to a ``Notebook``; the study reads that cell alone (``declared``), never running the
notebook, and no run's fingerprint holds it (``mbold.study.provenance.without_study``),
so adding a notebook (its file and its parameter files) changes no other run. The
runner (``mbold.study.presets``, ``mbold.study.runner``), the notebooks' opening
(``mbold.study.session.Session``), the records' schema (``mbold.study.schema``) and the
tables (``mbold.report.tables``) read ``NOTEBOOK`` and nothing else about a notebook.
``NOTEBOOKS`` is their execution order: each after the notebooks it reads, in name
order among those ready together, the study-wide ones last.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

from mbold.core import settings

SHARED = {"dataset": "mbold.data.dataset:CollectConfig", "goals": "mbold.data.testgoals:GoalConfig"}  # study.yaml's configs
MAIN, REFERENCE, ABLATION, DIAGNOSTIC = "main", "reference", "ablation", "diagnostic"  # the tables' groups


@dataclass
class Evaluation:
    """What a notebook measures and shows beside its method's settings (its
    ``evaluation`` mapping): each notebook reads the fields its declaration names
    (``Notebook.evaluation``); the science's functions take the values, not this.
    A notebook that measures more declares its own subclass in its ``settings``
    (``"evaluation": "module:Class"``)."""

    eval_pairs: int = settings.count(2000)  # validation pairs for A.1's Spearman and AUC diagnostics
    n_gifs: int = settings.natural(3)  # episode GIFs
    workers: int = settings.natural(0)  # collection processes where a run collects its dataset (0: one per core)

    def __post_init__(self):
        settings.check(self)


@dataclass
class PlanningEvaluation(Evaluation):
    """The a2 notebook's: the video model's metrics, the replanning ablation, the ladder."""

    video_eval_windows: int = settings.count(128)  # validation windows for the video model's PSNR and SSIM
    replan_ablation: bool = True  # also plan every 13 steps (A.2's ablation)
    replan_goals: int | None = settings.count(None)  # goals the replanning ablation plans on (None: the study's eval_goals)
    ladder_goals: int = settings.natural(20)  # goals also planned with the true simulator (the ladder's rungs (i), (ii), (v))
    ranking_starts: int = settings.natural(8)  # validation start states where the model's ranking of CEM's samples meets the simulator's
    diagnostic_seeds: tuple | None = None  # the seeds that also run the ranking, the replanning ablation and the ladder (None: every seed)
    path_goals: int = settings.natural(10)  # a1_scale: goals the ceiling reaches and the distance misses, read along the ceiling's path

    def __post_init__(self):
        settings.check(self)
        if any(type(s) is not int for s in self.diagnostic_seeds or ()):
            raise ValueError(f"{type(self).__name__}.diagnostic_seeds must be a list of integer seeds, "
                             f"got {self.diagnostic_seeds!r}")

    def diagnoses(self, seed: int) -> bool:
        """Whether the run of ``seed`` also runs the diagnostics (``diagnostic_seeds``)."""
        return self.diagnostic_seeds is None or seed in self.diagnostic_seeds


@dataclass
class CurveEvaluation(Evaluation):
    """The b2 notebook's: Dreamer's learning curve on the test goals and B.2's hand reward."""

    curve_every: int = settings.count(50)  # updates between learning-curve evaluations (a multiple of the log's)
    curve_goals: int = settings.count(20)  # test goals each learning-curve evaluation acts on
    hand_reward: bool = True  # on reaching, also B.2's end-effector distance reward


@dataclass(frozen=True)
class Notebook:
    """What the study knows of a notebook:

    - ``reads``: the notebooks whose records or artifacts it reads (a run waits for
      these alone, and is stale when one of them is);
    - ``base_reads``: the notebooks whose records it reads from the preset its own
      derives from (``base`` in its ``study.yaml``; ``Session.read(..., base=True)``), of
      the same task and seed (or every seed, where that notebook runs not this one): it
      runs only in a derived preset, and is stale when one of them is;
    - ``settings``: its own settings, each a config dataclass (``"module:Class"``);
    - ``evaluation``: the fields of its evaluation's config it reads (``Evaluation``, or the
      subclass its ``settings`` name under ``"evaluation"``);
    - ``shared``: the settings of the preset's ``study.yaml`` it reads;
    - ``reads_data``: whether it reads its dataset's data (False: only its key, to find the
      models kept from it in the results), so that a machine without the dataset collects it
      first;
    - ``outcomes``: method (the tables' label) -> (where its outcome lies in the
      record, its group); a path is dot-separated keys of the record
      (``mbold.study.schema``), ``""`` the record itself;
    - ``curves``: model -> where its learning curve (``train.curve``) lies;
    - ``diagnostics``: cost -> where its A.1 diagnostics lie;
    - ``video``: where its video model's prediction metrics lie;
    - ``device``: whether it computes on a device (a GPU where the cluster has them);
    - ``study_wide``: whether it runs once per preset, after every other run, rather
      than per (task, seed);
    - ``everywhere``: whether every preset runs it (its parameter file in each), or only
      a preset that names it in its ``study.yaml``'s ``notebooks``;
    - ``record``: its record's keys and their types (``mbold.study.schema``);
    - ``said``: ``(task, record, upstream) -> sentences`` that judge a run from its record
      and those it read (``mbold.analysis.findings``), or None."""

    reads: tuple = ("a3_environments",)  # every notebook reads a3's dataset and test goals
    base_reads: tuple = ()
    settings: dict = field(default_factory=dict)
    evaluation: tuple = ("n_gifs",)
    shared: tuple = ("dataset", "goals", "device")
    reads_data: bool = True
    outcomes: dict = field(default_factory=dict)
    curves: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    video: str | None = None
    device: bool = True
    study_wide: bool = False
    everywhere: bool = True
    record: dict = field(default_factory=dict)
    said: object = None

    def configs(self) -> dict:
        """Each of the notebook's own settings and the config dataclass it maps onto."""
        default = {"evaluation": "mbold.study.manifest:Evaluation"} if self.evaluation else {}
        return {**self.settings, **{k: v for k, v in default.items() if k not in self.settings}}

    def groups(self) -> list:
        """The mappings its parameters cell takes: ``study`` (the shared settings it reads)
        and its own settings."""
        return [*(["study"] if self.shared else []), *self.configs()]


A2 = ("a3_environments", "a1_distance", "a2_mpc")  # what a notebook that plans with MBOLD's models reads
PLANS = ("dataset", "goals", "eval_goals", "device")  # a notebook that plans on the first eval_goals test goals
FOLDER = Path(__file__).resolve().parents[2] / "notebooks"
MARK = '# %% tags=["study"]'  # the cell that declares a notebook


def declared(folder: Path = FOLDER) -> dict[str, Notebook]:
    """Each notebook of ``folder`` that declares itself (a cell tagged ``study``), in
    execution order; a declaration that sets no ``Notebook`` is an error naming its file."""
    found = {}
    for path in sorted(Path(folder).glob("*.py")):
        text = path.read_text()
        if MARK in text:
            found[path.stem] = _declaration(str(path), text)
    return {name: found[name] for name in _order(found)}


def study_cell(text: str) -> tuple[int, int]:
    """Where a notebook's declaration lies in its ``text``: (start, end) of its cell tagged
    ``study``, from its marker to the next cell's or the end; (-1, -1) without one."""
    start = text.find(MARK)
    if start < 0:
        return -1, -1
    end = text.find("\n# %%", start + len(MARK))
    return start, len(text) if end < 0 else end + 1


@functools.lru_cache(maxsize=64)
def _declaration(path: str, text: str) -> Notebook:
    namespace: dict = {}
    start, end = study_cell(text)
    exec(compile("\n" * text[:start].count("\n") + text[start:end], f"{path}", "exec", dont_inherit=True),
         namespace)
    study = namespace.get("STUDY")
    if not isinstance(study, Notebook):
        raise ValueError(f"{path}: its cell tagged 'study' sets no STUDY = Notebook(...)")
    unknown = [r for r in (*study.reads, *study.base_reads) if not (Path(path).parent / f"{r}.py").exists()]
    if unknown:
        raise ValueError(f"{path}: it reads {unknown[0]!r}, which is no notebook of {Path(path).parent}")
    return study


def _order(found: dict[str, Notebook]) -> list[str]:
    """Execution order: each notebook after the ones it reads, by name among those ready,
    the study-wide ones last."""
    order, left = [], {n: set(nb.reads) for n, nb in found.items() if not nb.study_wide}
    while left:
        ready = sorted(n for n, reads in left.items() if reads <= set(order))
        if not ready:
            raise ValueError(f"notebooks that read each other: {sorted(left)}")
        order.append(ready[0])
        del left[ready[0]]
    return order + sorted(n for n, nb in found.items() if nb.study_wide)


def __getattr__(name: str):
    """``NOTEBOOK`` (the declarations), ``NOTEBOOKS`` (their order), ``READS``, ``STUDY_WIDE``
    and ``CURVE_MODELS`` (the order the figures show the learning curves in), read from the
    notebooks when first asked for."""
    if name not in DERIVED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    notebooks = declared()
    return {"NOTEBOOK": notebooks, "NOTEBOOKS": tuple(notebooks),
            "READS": {n: nb.reads for n, nb in notebooks.items() if not nb.study_wide},
            "STUDY_WIDE": tuple(n for n, nb in notebooks.items() if nb.study_wide),
            "CURVE_MODELS": [model for nb in notebooks.values() for model in nb.curves]}[name]


DERIVED = ("NOTEBOOK", "NOTEBOOKS", "READS", "STUDY_WIDE", "CURVE_MODELS")


def at(record: dict, path: str):
    """What lies at ``path`` (an ``outcomes`` or ``curves`` path) in ``record``, or None."""
    try:
        value = record
        for key in path.split(".") if path else []:
            value = value[key]
    except (KeyError, TypeError, IndexError):
        return None
    return value
