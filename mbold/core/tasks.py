"""Each task of the study, declared once: what every layer needs to know of it.

A task's declaration (``TaskSpec``) holds its facts from A.3, Table 4, Table 2 and
the reference notes: how the hand moves and where it may go, how the random policy
explores, what success measures and its threshold, how many objects it reports,
and the distance's per-task settings of Table 2 and the release. It is plain data
(no simulator is imported), so the runner, the configs and the report read the
tasks from here. What a task needs as code lives beside the code of its kind: its
scene and its objects' measurements in ``mbold.envs.sawyer``, how its test goals
are drawn in ``mbold.data.testgoals``, its scripted reference controller in
``mbold.policies.scripted``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields


@dataclass(frozen=True)
class TaskSpec:
    """Constants of one task (A.3, Table 4, Table 2, and the reference notes)."""

    name: str
    action_scale: float  # metres of mocap motion per unit action
    hand_low: tuple  # lower corner of the box the hand is kept in (world frame, m)
    hand_high: tuple  # upper corner of that box
    hand_start_z: float  # height of the hand at the start of an episode
    start_spread: float  # the hand starts uniformly within this many metres (x and y) of the table centre
    noise_std: tuple  # Table 4: std of the data-collection Gaussian per action dimension
    threshold: float  # Table 4: success distance threshold (m)
    compared: str  # Table 4: what the success threshold is measured on
    n_objects: int = 0  # objects whose positions are reported per frame
    reduce: str = "mean"  # how several objects' distances combine for success: mean (release) or max
    # --- not the scene's: what the report and the distance read ---------------------
    label: str = ""  # the task's name in prose and figures
    cql_tau: float = 3.0  # Table 2: the CQL slack of the Q-distance on this task
    knn_negatives: bool = True  # the release draws k-NN negative goals on this task

    def scene(self) -> dict:
        """The facts that decide what the simulator computes (the cache keys of the
        datasets and test goals): every field above the report's and the distance's."""
        return {f.name: v for f, v in zip(fields(self), asdict(self).values())
                if f.name not in ("label", "cql_tau", "knn_negatives")}


SPECS = {
    # reaching: the release's 5 cm band of hand heights and start at the table centre;
    # the release has no negative goals for reaching
    "reach": TaskSpec("reach", 0.1, (-0.2, 0.4, 0.06), (0.2, 0.8, 0.11), 0.07, 0.0,
                      (0.6, 0.6, 0.3, 0.3), 0.05, "arm end effector",
                      label="reaching", cql_tau=3.0, knn_negatives=False),
    "push": TaskSpec("push", 0.1, (-0.3, 0.35, 0.06), (0.3, 0.85, 0.11), 0.07, 0.2,
                     (0.6, 0.6, 0.3, 0.3), 0.05, "object", n_objects=3,
                     label="pushing", cql_tau=3.0, knn_negatives=True),
    # door: Table 4's data std; the release collected with [0.6, 0.6, 0.6, 0.3]
    "door": TaskSpec("door", 0.2, (-0.4, 0.4, 0.06), (0.4, 0.8, 0.12), 0.08, 0.2,
                     (0.3, 0.3, 0.3, 0.15), 0.075, "slide", n_objects=1,
                     label="door sliding", cql_tau=10.0, knn_negatives=True),
}
TASKS = tuple(SPECS)  # the study's order of the tasks (tables, figures, runs)
