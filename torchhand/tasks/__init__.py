"""The thesis tasks as TorchRL transforms, and their registry.

Examples:
    >>> sorted(TASKS)
    ['explore', 'lift', 'rotate', 'stabilize']
"""

from __future__ import annotations

from torchhand.envs.constants import check_choice
from torchhand.envs.model import HandModel
from torchhand.tasks.base import Task
from torchhand.tasks.explore import ExploreTask
from torchhand.tasks.lift import LiftTask
from torchhand.tasks.rotate import RotateTask
from torchhand.tasks.stabilize import StabilizeTask
from torchhand.tasks.terms import RewardTerm

TASKS: dict[str, type[Task]] = {
    cls.name: cls for cls in (ExploreTask, RotateTask, LiftTask, StabilizeTask)
}


def make_task(name: str, hand: HandModel, **options) -> Task:
    """Build the task ``name`` for ``hand``'s object; ``options`` go to its constructor."""
    check_choice("task", name, TASKS)
    return TASKS[name](hand, **options)


__all__ = ["TASKS", "ExploreTask", "LiftTask", "RewardTerm", "RotateTask", "StabilizeTask", "Task", "make_task"]
