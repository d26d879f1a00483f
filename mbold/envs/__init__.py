"""A.3: the three Sawyer tasks, their success checks and their fixed test goals."""
from mbold.envs.sawyer import SPECS, SawyerTask, TaskSpec, goal_distance, is_success

TASKS = tuple(SPECS)


def make(task: str, **kwargs) -> SawyerTask:
    """A fresh environment of one task (``reach``, ``push`` or ``door``)."""
    return SawyerTask(task, **kwargs)


__all__ = ["SPECS", "TASKS", "SawyerTask", "TaskSpec", "goal_distance", "is_success", "make"]
