"""Each notebook's facts, declared once: what it reads, its settings, where it runs,
and what its record offers the tables.

The runner (``mbold.study.presets``, ``mbold.study.runner``), the notebooks' opening
(``mbold.study.session.Session``) and the tables (``mbold.report.tables``) read ``NOTEBOOK``
and nothing else about a notebook.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from mbold.core import settings

SHARED = {"dataset": "mbold.data.dataset:CollectConfig", "goals": "mbold.data.testgoals:GoalConfig"}  # study.yaml's configs
MAIN, REFERENCE, ABLATION, DIAGNOSTIC = "main", "reference", "ablation", "diagnostic"  # the tables' groups


@dataclass
class Evaluation:
    """What a notebook measures and shows beside its method's settings (its
    ``evaluation`` mapping): each notebook reads the fields its declaration names
    (``Notebook.evaluation``); the science's functions take the values, not this."""

    eval_pairs: int = 2000  # validation pairs for A.1's Spearman and AUC diagnostics
    n_gifs: int = 3  # episode GIFs
    workers: int = 0  # a3: collection processes (0: one per core)
    video_eval_windows: int = 128  # a2: validation windows for the video model's PSNR and SSIM
    replan_ablation: bool = True  # a2: also plan every 13 steps (A.2's ablation)
    replan_goals: int | None = None  # a2: goals the replanning ablation plans on (None: the study's eval_goals)
    ladder_goals: int = 20  # a2: goals also planned with the true simulator (the ladder's rungs (i), (ii), (v))
    ranking_starts: int = 8  # a2: validation start states where the model's ranking of CEM's samples meets the simulator's
    diagnostic_seeds: tuple | None = None  # a2: the seeds that also run the ranking, the replanning ablation and the ladder (None: every seed)
    curve_every: int = 50  # b2: updates between learning-curve evaluations (a multiple of the log's)
    curve_goals: int = 20  # b2: test goals each learning-curve evaluation acts on
    hand_reward: bool = True  # b2: on reaching, also B.2's end-effector distance reward

    def __post_init__(self):
        settings.check(self, at_least_1=("eval_pairs", "video_eval_windows", "curve_every", "curve_goals",
                                         "replan_goals"),
                       at_least_0=("n_gifs", "workers", "ladder_goals", "ranking_starts"))
        if any(type(s) is not int for s in self.diagnostic_seeds or ()):
            raise ValueError(f"Evaluation.diagnostic_seeds must be a list of integer seeds, got {self.diagnostic_seeds!r}")

    def diagnoses(self, seed: int) -> bool:
        """Whether the run of ``seed`` also runs a2's diagnostics (``diagnostic_seeds``)."""
        return self.diagnostic_seeds is None or seed in self.diagnostic_seeds


@dataclass(frozen=True)
class Notebook:
    """What the study knows of a notebook:

    - ``reads``: the notebooks whose records or artifacts it reads (a run waits for
      these alone, and is stale when one of them is);
    - ``settings``: its own settings, each a config dataclass (``"module:Class"``);
    - ``evaluation``: the fields of ``Evaluation`` it reads;
    - ``shared``: the settings of the preset's ``study.yaml`` it reads;
    - ``outcomes``: method (the tables' label) -> (where its outcome lies in the
      record, its group); a path is dot-separated keys of the record
      (``mbold.study.schema``), ``""`` the record itself;
    - ``curves``: model -> where its learning curve (``train.curve``) lies;
    - ``diagnostics``: cost -> where its A.1 diagnostics lie;
    - ``video``: where its video model's prediction metrics lie;
    - ``device``: whether it computes on a device (a GPU where the cluster has them);
    - ``study_wide``: whether it runs once per preset, after every other run, rather
      than per (task, seed)."""

    reads: tuple = ("a3_environments",)  # every notebook reads a3's dataset and test goals
    settings: dict = field(default_factory=dict)
    evaluation: tuple = ("n_gifs",)
    shared: tuple = ("dataset", "goals", "device")
    outcomes: dict = field(default_factory=dict)
    curves: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    video: str | None = None
    device: bool = True
    study_wide: bool = False

    def configs(self) -> dict:
        """Each of the notebook's own settings and the config dataclass it maps onto."""
        return {**self.settings, **({"evaluation": "mbold.study.manifest:Evaluation"} if self.evaluation else {})}

    def groups(self) -> list:
        """The mappings its parameters cell takes: ``study`` (the shared settings it reads)
        and its own settings."""
        return [*(["study"] if self.shared else []), *self.configs()]


A2 = ("a3_environments", "a1_distance", "a2_mpc")
PLANS = ("dataset", "goals", "eval_goals", "device")  # a notebook that plans on the first eval_goals test goals
# In execution order: a notebook may use the artifacts of the ones before it.
NOTEBOOK = {
    "a3_environments": Notebook(
        reads=(), evaluation=("workers", "n_gifs"), shared=("dataset", "goals"), device=False,
        outcomes={"no-op": ("controllers.noop", REFERENCE), "scripted (true state)": ("controllers.scripted", REFERENCE)}),
    "a1_distance": Notebook(
        settings={"method": "mbold.distances.qfunction:QConfig"}, evaluation=("eval_pairs",), shared=("dataset", "device"),
        curves={"MBOLD Q-distance": "learning_curve", "MBOLD Q-distance, validation": "diagnostics_curve.spearman"},
        diagnostics={"MBOLD Q-distance": "diagnostics"}),
    "a2_mpc": Notebook(
        reads=A2[:2], settings={"video_model": "mbold.planning.video:VideoConfig", "planner": "mbold.planning.cem:CEMConfig"},
        evaluation=("video_eval_windows", "ranking_starts", "replan_ablation", "replan_goals", "ladder_goals",
                    "diagnostic_seeds", "n_gifs"), shared=PLANS,
        outcomes={"MBOLD": ("runs.mbold", MAIN), "MBOLD, replan every 13": ("runs.replan_13", ABLATION),
                  "true simulator, true-state cost (the planner's ceiling)": ("ladder.simulator_true_cost", DIAGNOSTIC),
                  "MBOLD, true simulator as model": ("ladder.simulator_learned_distance", DIAGNOSTIC),
                  "Visual Foresight, true simulator as model": ("ladder.simulator_pixel_cost", DIAGNOSTIC)},
        curves={"video model": "video.learning_curve", "video model, closed-loop validation": "video.validation_curve"},
        video="video"),
    "b5_visual_foresight": Notebook(reads=A2, shared=PLANS, evaluation=("eval_pairs", "n_gifs"),
                                    outcomes={"Visual Foresight": ("", MAIN)},
                                    diagnostics={"pixel cost (Visual Foresight)": "diagnostics"}),
    "b3_gcbc": Notebook(reads=("a3_environments", "a2_mpc"), settings={"method": "mbold.policies.gcbc:GCBCConfig"},
                        evaluation=("eval_pairs", "n_gifs"), outcomes={"GCBC": ("", MAIN)},
                        curves={"GCBC": "learning_curve"}),
    "b4_sorb": Notebook(reads=(*A2, "b3_gcbc"), settings={"method": "mbold.policies.sorb:SoRBConfig"},
                        evaluation=("eval_pairs", "n_gifs"), shared=PLANS, outcomes={"SoRB": ("", MAIN)},
                        curves={"SoRB distributional Q": "learning_curve"},
                        diagnostics={"SoRB distributional Q": "diagnostics"}),
    "c1_vae_distance": Notebook(reads=A2, settings={"method": "mbold.distances.vae:VAEConfig"},
                                evaluation=("eval_pairs", "n_gifs"), shared=PLANS,
                                outcomes={"VAE distance": ("", ABLATION)}, curves={"VAE distance": "learning_curve"},
                                diagnostics={"VAE distance": "diagnostics"}),
    "c2_temporal_distance": Notebook(reads=A2, settings={"method": "mbold.distances.temporal:TemporalConfig"},
                                     evaluation=("eval_pairs", "n_gifs"), shared=PLANS,
                                     outcomes={"temporal distance regression": ("", ABLATION)},
                                     curves={"temporal distance regression": "learning_curve"},
                                     diagnostics={"temporal distance regression": "diagnostics"}),
    "c3_q_policy": Notebook(reads=A2, settings={"method": "mbold.policies.qpolicy:QShootingConfig"},
                            evaluation=("eval_pairs", "n_gifs"),
                            outcomes={"Q-function policy": ("runs.q_policy", ABLATION),
                                      "MBOLD's actor as policy": ("runs.mbold_actor", ABLATION)},
                            curves={"random-shooting Q": "learning_curve"},
                            diagnostics={"random-shooting Q": "diagnostics"}),
    "a1_ablations": Notebook(reads=A2, settings={"ablations": "mbold.distances.qfunction:Ablations"},
                             evaluation=("eval_pairs", "n_gifs"), shared=PLANS,
                             outcomes={"MBOLD without CQL": ("runs.no_cql", ABLATION),
                                       "MBOLD, rewards (0, 1)": ("runs.rewards_0_1", ABLATION)},
                             curves={"Q-distance, no_cql": "runs.no_cql.learning_curve",
                                     "Q-distance, rewards_0_1": "runs.rewards_0_1.learning_curve"},
                             diagnostics={"Q-distance, no_cql": "runs.no_cql.diagnostics",
                                          "Q-distance, rewards_0_1": "runs.rewards_0_1.diagnostics"}),
    "b1_rig": Notebook(reads=("a3_environments", "a2_mpc"),
                       settings={"vae_model": "mbold.policies.rig:VAEConfig", "method": "mbold.policies.rig:RIGConfig"},
                       outcomes={"RIG": ("", MAIN)}, curves={"RIG soft Q (critic loss)": "learning_curve"}),
    "b2_dreamer": Notebook(reads=("a3_environments", "a2_mpc"),
                           settings={"method": "mbold.policies.dreamer:DreamerConfig"},
                           evaluation=("curve_every", "curve_goals", "hand_reward", "n_gifs"),
                           outcomes={"Dreamer": ("runs.pixel_mse", MAIN),
                                     "Dreamer, end-effector reward": ("runs.ee_distance", MAIN)},
                           curves={"Dreamer world model": "learning_curve"}),
    "tables": Notebook(reads=(), evaluation=(), shared=(), device=False, study_wide=True),  # reads every record
}
NOTEBOOKS = tuple(NOTEBOOK)
READS = {name: nb.reads for name, nb in NOTEBOOK.items() if not nb.study_wide}
STUDY_WIDE = tuple(name for name, nb in NOTEBOOK.items() if nb.study_wide)
CURVE_MODELS = [model for nb in NOTEBOOK.values() for model in nb.curves]  # the order the figures show them in


def at(record: dict, path: str):
    """What lies at ``path`` (an ``outcomes`` or ``curves`` path) in ``record``, or None."""
    try:
        value = record
        for key in path.split(".") if path else []:
            value = value[key]
    except (KeyError, TypeError, IndexError):
        return None
    return value
