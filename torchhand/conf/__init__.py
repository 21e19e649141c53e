"""torchhand's Hydra configs, shipped in the package so that an installed torchhand (the
``torchhand-*`` commands) finds them as ``pkg://torchhand.conf``; in a clone ``conf/`` at the top
level is a link to this directory, which ``python -m recipes.*`` reads.

Examples:
    >>> (CONF_DIR / "config.yaml").is_file()
    True
"""

from __future__ import annotations

import inspect
from pathlib import Path

#: the directory of the primary config (``config.yaml``) and its groups
CONF_DIR = Path(__file__).resolve().parent
#: what recipes.train's ``recipe_<task>`` entries of these groups default to: the thesis's settings
THESIS_RECIPE = {"algo": "ppo", "synergy": "adhoc", "env": "default"}
_SIMPLE = (bool, int, float, str, type(None))


def task_config(cls) -> dict:
    """The ``task`` group's node for a task class, from what the class declares: its name, frame
    budget, reset distribution and episode length (``env_defaults``), its constructor's keyword
    defaults and its default weights (what ``conf/task/<name>.yaml`` spells out for the thesis's tasks).

    Examples:
        >>> from torchhand.tasks import LiftTask
        >>> node = task_config(LiftTask)
        >>> node["name"], node["total_frames"], node["options"]["max_steps"], node["options"]["weights"]["drop"]
        ('lift', 700000, 100, -10.0)
    """
    options = dict(cls.env_defaults)
    for klass in reversed(cls.__mro__):
        init = vars(klass).get("__init__")
        if init is None or not klass.__module__.startswith(("torchhand", cls.__module__)):
            continue
        for name, p in inspect.signature(init).parameters.items():
            if p.kind is p.KEYWORD_ONLY and name not in ("seed", "weights") and isinstance(p.default, _SIMPLE):
                options[name] = p.default
    options["weights"] = dict(cls.default_weights)
    # the training-only settings: a schedule (torchhand.training.hooks.TaskSchedule), none
    return {"name": cls.name, "total_frames": int(cls.total_frames), "options": options, "train_options": {"schedule": None}}


def register_task_configs() -> list[str]:
    """Give every registered task (``torchhand.tasks.register_task``) the configs the recipes need,
    where no file provides them: ``task/<name>`` from the class (:func:`task_config`) and the
    ``recipe_<name>`` entries of the algo, synergy and env groups (conf/train.yaml picks them), set
    to the thesis's settings. So a task of your own is one module, with no config file; a file
    ``conf/task/<name>.yaml`` (or a tuned ``recipe_<name>``) takes the place of the generated one.
    Returns what it added (``group/name``). The recipes call it before Hydra composes.
    """
    from hydra.core.config_store import ConfigStore

    from torchhand.tasks import TASKS

    store, added = ConfigStore.instance(), []
    for name, cls in TASKS.items():
        if not (CONF_DIR / "task" / f"{name}.yaml").is_file():
            store.store(group="task", name=name, node=task_config(cls))
            added.append(f"task/{name}")
        for group, thesis in THESIS_RECIPE.items():
            if not (CONF_DIR / group / f"recipe_{name}.yaml").is_file():
                store.store(group=group, name=f"recipe_{name}", node={"defaults": [thesis, "_self_"]})
                added.append(f"{group}/recipe_{name}")
    return added


def stored_options(group: str) -> list[str]:
    """The options of ``group`` that :func:`register_task_configs` stored (no file behind them)."""
    from hydra.core.config_store import ConfigStore

    try:
        return sorted(name.removesuffix(".yaml") for name in ConfigStore.instance().list(group))
    except OSError:  # no such group in the store
        return []


register_task_configs()  # the tasks torchhand ships; a task registered later: call it again

__all__ = ["CONF_DIR", "THESIS_RECIPE", "register_task_configs", "stored_options", "task_config"]
