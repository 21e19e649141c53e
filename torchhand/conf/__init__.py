"""torchhand's Hydra configs, shipped in the package so that an installed torchhand (the
``torchhand-*`` commands) finds them as ``pkg://torchhand.conf``; in a clone ``conf/`` at the top
level is a link to this directory, which ``python -m recipes.*`` reads.

Examples:
    >>> (CONF_DIR / "config.yaml").is_file()
    True
"""

from __future__ import annotations

import contextlib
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
    defaults and its default weights under ``options``, its :attr:`~torchhand.tasks.Task.train_only_options`
    under ``train_options``. :func:`register_task_configs` stores it as ``task_defaults/<name>``,
    on which ``conf/task/<name>.yaml`` sets only what differs.

    Examples:
        >>> from torchhand.tasks import LiftTask, RotateTask
        >>> node = task_config(LiftTask)
        >>> node["name"], node["total_frames"], node["options"]["max_steps"], node["options"]["weights"]["drop"]
        ('lift', 700000, 100, -10.0)
        >>> task_config(RotateTask)["train_options"]
        {'goal_timeout': None, 'start_turn_axis': None, 'schedule': None}
    """
    options = dict(cls.env_defaults)
    for klass in reversed(cls.__mro__):
        init = vars(klass).get("__init__")
        if init is None or not klass.__module__.startswith(("torchhand", cls.__module__)):
            continue
        for name, p in inspect.signature(init).parameters.items():
            if p.kind is p.KEYWORD_ONLY and name not in ("seed", "weights") and isinstance(p.default, _SIMPLE):
                options[name] = p.default
    if cls.has_goal:  # how make_env shows the goal to the policy (docs/tasks.md): in the state, as the thesis
        from torchhand.make import make_env

        options.update(goal_in_state=True, goal_obs=inspect.signature(make_env).parameters["goal_obs"].default)
    options["weights"] = dict(cls.default_weights)
    train_options = {name: options.pop(name) for name in cls.train_only_options if name in options}
    # and a schedule (torchhand.training.hooks.TaskSchedule applies it), none by default
    train_options["schedule"] = None
    return {"name": cls.name, "total_frames": int(cls.total_frames), "options": options, "train_options": train_options}


#: the groups a recipe file (``conf/recipe/<task>.yaml``) may set, besides ``task``
RECIPE_GROUPS = tuple(THESIS_RECIPE)


def read_recipe(path: str | Path) -> dict:
    """A task's recipe file, checked: ``algo``, ``synergy`` and ``env`` each an option of its group
    (``algo: ppo_tuned_lift``) or values on top of one (``env: {num_envs: 16}`` on the thesis's
    ``default``; ``{option: <name>, ...}`` on another), and ``task`` values merged into the task.
    Returns ``{group: {"option": name, "values": {...}}}`` and ``{"task": {...}}``.

    Why one file per task, turned into entries of each group: Hydra forbids group overrides inside a
    config chosen by interpolation (``recipe: ${task}`` with ``override /algo: ...``), and values
    merged after the defaults would beat a group picked on the command line (``algo=sac``). As
    ``recipe_<task>`` entries of the algo, synergy and env groups (conf/train.yaml picks them) and
    ``task_recipe/<task>``, every choice on the command line still wins.

    Examples:
        >>> r = read_recipe(CONF_DIR / "recipe" / "explore.yaml")
        >>> r["algo"], r["env"]
        ({'option': 'ppo_tuned_explore', 'values': {}}, {'option': 'default', 'values': {'num_envs': 16, 'obs_norm': True}})
    """
    import yaml

    from torchhand.errors import UserError

    path = Path(path)
    with path.open() as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict):
        raise UserError(f"{path}: a recipe is a mapping of {', '.join(RECIPE_GROUPS)} and task, not {type(data).__name__}")
    unknown = set(data) - {*RECIPE_GROUPS, "task"}
    if unknown:
        raise UserError(f"{path}: unknown recipe key(s) {sorted(unknown)}; a recipe sets {', '.join(RECIPE_GROUPS)} "
                         f"(an option of the group, or values on top of one) and task (values merged into the task)")
    recipe = {}
    for group in RECIPE_GROUPS:
        entry = data.get(group, THESIS_RECIPE[group])
        if isinstance(entry, str):
            entry = {"option": entry}
        if not isinstance(entry, dict):
            raise UserError(f"{path}: {group} is an option of conf/{group} or a mapping of values, not {entry!r}")
        values = dict(entry)
        option = values.pop("option", THESIS_RECIPE[group])
        if not (CONF_DIR / group / f"{option}.yaml").is_file():
            raise UserError(f"{path}: {group}: {option!r} is not an option of conf/{group}")
        recipe[group] = {"option": option, "values": values}
    task = data.get("task", {})
    if not isinstance(task, dict):
        raise UserError(f"{path}: task is a mapping of values merged into the task (task: {{options: ...}}), not {task!r}")
    recipe["task"] = task
    return recipe


def register_task_configs() -> list[str]:
    """Give every registered task (``torchhand.tasks.register_task``) the configs the recipes need,
    where no file provides them: ``task_defaults/<name>`` from the class (:func:`task_config`),
    always, and ``task/<name>`` on it where no ``conf/task/<name>.yaml`` does (a file starts from
    it too: ``defaults: [/task_defaults/<name>@_here_, _self_]``, then what differs); the
    ``recipe_<name>`` entries of the algo, synergy and env groups (conf/train.yaml picks them), from
    the task's recipe file ``conf/recipe/<name>.yaml`` (:func:`read_recipe`) or, without one, the
    thesis's settings; ``task_recipe/<name>`` where the recipe sets task values. So a task of your own
    is one module, with no config file; a file ``conf/task/<name>.yaml`` holds what its config
    changes from the class, and ``conf/recipe/<name>.yaml`` is the one file that tunes its recipe.
    Returns what it added (``group/name``). The recipes call it before Hydra composes.
    """
    from hydra.core.config_store import ConfigStore

    from torchhand.tasks import TASKS

    store, added = ConfigStore.instance(), []
    for name, cls in TASKS.items():
        store.store(group="task_defaults", name=name, node=task_config(cls))
        added.append(f"task_defaults/{name}")
        if not (CONF_DIR / "task" / f"{name}.yaml").is_file():
            store.store(group="task", name=name, node={"defaults": [f"/task_defaults/{name}@_here_", "_self_"]})
            added.append(f"task/{name}")
        path = CONF_DIR / "recipe" / f"{name}.yaml"
        recipe = read_recipe(path) if path.is_file() else None
        for group, thesis in THESIS_RECIPE.items():
            if (CONF_DIR / group / f"recipe_{name}.yaml").is_file():
                continue  # a hand-written entry of the group wins
            entry = recipe[group] if recipe else {"option": thesis, "values": {}}
            store.store(group=group, name=f"recipe_{name}", node={"defaults": [entry["option"], "_self_"], **entry["values"]})
            added.append(f"{group}/recipe_{name}")
        if recipe and recipe["task"] and not (CONF_DIR / "task_recipe" / f"{name}.yaml").is_file():
            store.store(group="task_recipe", name=name, node=recipe["task"], package="task")
            added.append(f"task_recipe/{name}")
    _STORED.update(added)  # what set_aside() hides
    return added


#: ``group/name`` of every entry :func:`register_task_configs` stored
_STORED: set[str] = set()


@contextlib.contextmanager
def set_aside():
    """Hide what :func:`register_task_configs` stored while a command on another config root composes.

    Hydra's ConfigStore is one per process and every config root sees it: a group stored for the
    training config (``synergy``, ``algo``, ``env``, ``task``) would turn another command's plain
    key of that name into a group choice (``recipes.collect synergy=full20``: "Could not override
    'synergy'. No match in the defaults list"). The entries come back afterwards.

    Examples:
        >>> from hydra.core.config_store import ConfigStore
        >>> with set_aside():
        ...     "synergy" in ConfigStore.instance().repo
        False
        >>> "recipe_lift.yaml" in ConfigStore.instance().repo["synergy"]
        True
    """
    from hydra.core.config_store import ConfigStore

    repo, hidden = ConfigStore.instance().repo, {}
    for entry in _STORED:
        group, name = entry.split("/")
        node = repo.get(group, {}).pop(f"{name}.yaml", None)
        if node is not None:
            hidden[(group, name)] = node
    for group in {g for g, _ in hidden if repo.get(g) == {}}:  # an empty group is still a group to Hydra
        del repo[group]
    try:
        yield
    finally:
        for (group, name), node in hidden.items():
            repo.setdefault(group, {})[f"{name}.yaml"] = node


def stored_options(group: str) -> list[str]:
    """The options of ``group`` that :func:`register_task_configs` stored (no file behind them)."""
    from hydra.core.config_store import ConfigStore

    try:
        return sorted(name.removesuffix(".yaml") for name in ConfigStore.instance().list(group))
    except OSError:  # no such group in the store
        return []


register_task_configs()  # the tasks torchhand ships; a task registered later: call it again

__all__ = ["CONF_DIR", "THESIS_RECIPE", "register_task_configs", "set_aside", "stored_options", "task_config"]
