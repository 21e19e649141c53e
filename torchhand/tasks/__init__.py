"""The thesis tasks as TorchRL transforms, and their registry.

Examples:
    >>> sorted(TASKS)
    ['explore', 'lift', 'rotate', 'stabilize']
"""

from __future__ import annotations

from collections.abc import Mapping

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


class TaskAttribute(Mapping):
    """task name -> one class attribute of each registered task (``"metric_name"``, ...), read from
    the registry at each lookup, so that a task registered later is in it; the tasks whose attribute
    is ``None`` (no thesis result, say) are left out.

    Examples:
        >>> TaskAttribute("thesis_cube")["lift"]
        0.64
    """

    def __init__(self, attribute: str):
        self.attribute = attribute

    def _values(self) -> dict:
        return {name: value for name, cls in TASKS.items() if (value := getattr(cls, self.attribute)) is not None}

    def __getitem__(self, task: str):
        return self._values()[task]

    def __iter__(self):
        return iter(self._values())

    def __len__(self) -> int:
        return len(self._values())


def register_task(cls: type[Task]) -> type[Task]:
    """Add a task of your own to the registry (``make_env(cls.name, ...)``, ``task=<name>`` in the
    recipes, its config generated from the class: ``torchhand.conf.register_task_configs``); usable as a class decorator. docs/tasks.md, "Add a task".

    Examples:
        >>> from torchhand import keys
        >>> @register_task
        ... class Hold(LiftTask):
        ...     name = "hold_doc"
        ...     description = "lift's reward, with its own name"
        >>> "hold_doc" in TASKS
        True
        >>> _ = TASKS.pop("hold_doc")
    """
    if not (isinstance(cls, type) and issubclass(cls, Task)):
        raise TypeError(f"register_task({cls!r}): a subclass of torchhand.tasks.Task")
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"{cls.__name__}.name={name!r}: give the task a name (an identifier, e.g. 'spin')")
    if name in TASKS and TASKS[name] is not cls:
        raise ValueError(f"a task named {name!r} is registered already ({TASKS[name].__module__}.{TASKS[name].__name__})")
    for attr in ("metric_key", "default_weights"):
        if not hasattr(cls, attr):
            raise TypeError(f"{cls.__name__} has no {attr}: a task declares its metric key and default weights")
    TASKS[name] = cls
    return cls


def make_task(name: str, hand: HandModel, **options) -> Task:
    """Build the task ``name`` for ``hand``'s object; ``options`` go to its constructor."""
    check_choice("task", name, TASKS)
    return TASKS[name](hand, **options)


__all__ = ["TASKS", "ExploreTask", "LiftTask", "RewardTerm", "RotateTask", "StabilizeTask", "Task", "TaskAttribute", "make_task", "register_task"]
