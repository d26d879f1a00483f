"""A.3: the three Sawyer tasks, their success checks and their fixed test goals."""
from mbold.core.tasks import SPECS, TASKS, TaskSpec
from mbold.envs.sawyer import SawyerTask, goal_distance, is_success


def make(task: str, **kwargs) -> SawyerTask:
    """A fresh environment of one task (``reach``, ``push`` or ``door``)."""
    return SawyerTask(task, **kwargs)


__all__ = ["SPECS", "TASKS", "SawyerTask", "TaskSpec", "goal_distance", "is_success", "make"]
