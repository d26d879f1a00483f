"""The release's choices in the Q-distance, each turned the other way (``notebooks/a1_choices.py``).

Where A.1 is silent the study builds the distance as the authors' release does
(``mbold.distances.qfunction``); three of those choices bear on what the distance says
of a state the planner reaches and the data never hold:

- ``no_knn_negatives``: no k-NN negative goals (the release draws them on pushing and
  door sliding; reaching's training has none), so every goal of a batch is a future
  frame of its own episode;
- ``density_gap``: CQL(H)'s gap, per critic with the uniform density, in place of the
  release's logsumexp - log N over both critics: with the same slack it holds the random
  actions' Q about 2 below the data actions' where the release's lets them come within
  the slack;
- ``rewards_0_1``: A.1's other reward scheme, 0 per step and 1 at the goal (A.1 reports
  it within a standard deviation of 1 and 10 with the video model);

and, for a reader's own runs, ``no_cql`` (A.1's ablation) and ``no_clip_target`` (the
cpu preset clips the Bellman targets; TD3 does not, and neither A.1 nor the release notes
name a clip).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

from mbold.core import settings
from mbold.distances.qfunction import QConfig

CHOICES = {"no_knn_negatives": {"negative_goals": False}, "density_gap": {"cql_gap": "density"},
           "rewards_0_1": {"r_step": 0.0, "r_goal": 1.0}, "no_cql": {"cql": False},
           "no_clip_target": {"clip_target": False}}


@dataclass
class Choices:
    """Which of ``CHOICES`` to train and plan with, each alone on the base distance's config."""

    variants: tuple = ("no_knn_negatives", "density_gap", "rewards_0_1")

    def __post_init__(self):
        settings.check(self)
        wrong = [v for v in self.variants if v not in CHOICES]
        if wrong or not self.variants or len(set(self.variants)) != len(self.variants):
            raise ValueError(f"Choices.variants must be distinct names among {list(CHOICES)}, got "
                             f"{list(self.variants)}")

    def configs(self, base: dict, task: str) -> dict[str, QConfig]:
        """Each variant's QConfig: ``base`` (a record's ``config``) with the variant's change.
        A variant that trains as ``base`` does on ``task`` is an error naming it (reaching has
        no k-NN negatives to turn off; a base config that already has the change)."""
        made, same = {}, effective(QConfig(**base), task)
        for name in self.variants:
            cfg = QConfig(**{**base, **CHOICES[name]})
            if effective(cfg, task) == same:
                raise ValueError(f"Choices.variants: {name!r} ({CHOICES[name]}) trains as the base distance does on "
                                 f"{task}; leave it out of this task's variants")
            made[name] = cfg
        return made


def effective(cfg: QConfig, task: str) -> dict:
    """What ``cfg`` trains with on ``task``: its fields with the per-task defaults resolved."""
    return {**asdict(cfg), "negative_goals": cfg.negatives(task)}
