"""Every config key that configures the env reaches the env ``env_from_cfg`` builds.

Hydra refuses a key that does not exist, and ``schema.py`` a value out of range, but nothing else
notices a key that exists, validates, and is never passed on: ``env.max_delta=0.05`` would train
with 0.1. The keys come from the composed configs themselves (the ``env``, ``task``, ``synergy``,
``object`` and ``fm`` groups of ``conf/config.yaml`` and ``conf/train.yaml``, for every task), and
:data:`REACHES` says for each how to read it back from the built env; a key without a row fails,
so a key added to the configs must be wired and given its row.
"""

from __future__ import annotations

import copy
import functools
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import StepCounter

from torchhand import keys
from torchhand.tasks.base import Task
from torchhand.training.envs import env_from_cfg, obs_norm_of
from torchhand.transforms import (
    DEFAULT_FM,
    DeltaActionClip,
    ForwardModelEncoding,
    StateConcat,
    StateSelect,
    SynergyProjection,
)
from torchhand.transforms.walk import transforms_of

from conftest import ALL_TASKS, ROOT

#: the config groups whose keys configure the env (the rest configure the training)
GROUPS = ("env", "task", "synergy", "object", "fm")
PRIMARY = ("config", "train")  # the experiments' and tuner's config, and recipes.train's
#: cheap builds: two hands unless a row says otherwise
BASE = ("env.num_envs=2",)


def _compose(primary, *overrides) -> DictConfig:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(primary, overrides=["run_dir=unused", *overrides])  # never written: no training runs here


def _leaves(node, prefix):
    """Dotted keys of ``node``'s leaves; a mapping of numbers (the reward weights) is one leaf."""
    for k, v in node.items():
        key = f"{prefix}.{k}"
        if isinstance(v, DictConfig) and not key.endswith(".weights"):
            yield from _leaves(v, key)
        else:
            yield key


def config_keys() -> list[tuple[str, str]]:
    """``(task, key)`` for every key of the env groups: the task group's per task, the others once."""
    found = set()
    for primary in PRIMARY:
        for task in ALL_TASKS:
            cfg = _compose(primary, f"task={task}")
            for group in GROUPS:
                for key in _leaves(cfg[group], group):
                    found.add((task if group == "task" else "lift", key))
    return sorted(found)


@dataclass(frozen=True)
class Reach:
    """How a key's value shows in the built env.

    ``value``: a non-default value to set (or a function of the default build's reading and a
    scratch directory); ``read``: env -> what the key set; ``expect``: what ``read`` gives for
    ``value`` (default: the value itself); ``context``: overrides both builds need (the group the
    key belongs to: ``synergy=human`` for ``num_synergies``); ``group``: the key is a group's name,
    set by choosing that group (``task=rotate``), as users do.
    """

    value: Any
    read: Callable
    expect: Any = None
    context: tuple = ()
    group: bool = False


@dataclass(frozen=True)
class NotEnv:
    """A key of these groups that configures the training, not the env: ``why`` says what reads it."""

    why: str


def _one(env, cls):
    return next((t for t in transforms_of(env) if isinstance(t, cls)), None)


def _task(env):
    return _one(env, Task)


def _reset_option(name):
    return lambda env: getattr(env.base_env.reset_options, name)


REACHES: dict[str, Reach | NotEnv] = {
    "env.control": Reach("absolute", lambda env: "delta" if _one(env, DeltaActionClip) else "absolute"),
    "env.max_delta": Reach(0.05, lambda env: _one(env, DeltaActionClip).max_delta),
    "env.touch": Reach("log", lambda env: env.base_env.touch_mode),
    "env.backend": Reach("gym", lambda env: "native" if hasattr(env.base_env, "num_envs") else "gym"),
    "env.num_envs": Reach(3, lambda env: env.batch_size.numel()),
    "env.num_threads": Reach(lambda default, _: default + 1, lambda env: env.base_env.num_threads),
    "env.prev_action": Reach(True, lambda env: keys.APPLIED_ACTION in _one(env, StateConcat).in_keys),
    "env.touch_threshold": Reach(0.01, lambda env: env.base_env.touch_threshold, context=("env.touch=boolean",)),
    "env.actor_obs": Reach(["touch", "joint_pos"], lambda env: getattr(_one(env, StateSelect), "entries", None)),
    "env.joint_history": Reach(3, lambda env: env.observation_spec[keys.JOINT_POS_HISTORY].shape[-1] // 24
                               if keys.JOINT_POS_HISTORY in _one(env, StateConcat).in_keys else 1),
    "env.obs_norm": Reach(lambda default, _: not default, lambda env: obs_norm_of(env) is not None),
    "env.obs_norm_decay": Reach(1.0, lambda env: obs_norm_of(env).decay),
    "task.name": Reach(lambda default, _: "rotate" if default != "rotate" else "lift", lambda env: _task(env).name, group=True),
    "task.total_frames": NotEnv("the training's frame budget (train.py, fit_budget)"),
    "task.options.randomize_position": Reach(lambda default, _: not default, _reset_option("randomize_position")),
    "task.options.randomize_orientation": Reach(lambda default, _: not default, _reset_option("randomize_orientation")),
    "task.options.initial_wrist": Reach([0.1, -0.2], _reset_option("initial_wrist")),
    "task.options.max_steps": Reach(37, lambda env: _one(env, StepCounter).max_steps),
    "task.options.drop_threshold": Reach(0.02, lambda env: _task(env).drop_threshold),
    "task.options.weights": Reach(lambda default, _: {k: 2 * v + 1 for k, v in default.items()}, lambda env: dict(_task(env).weights)),
    "task.options.key_tolerance": Reach(0.25, lambda env: _task(env).key_tolerance),
    "task.options.height_ref": Reach(0.3, lambda env: _task(env).height_ref),
    "task.options.goal_in_state": Reach(lambda default, _: not default, lambda env: keys.GOAL_QUAT in _one(env, StateConcat).in_keys),
    "task.options.axis": Reach("x", lambda env: _task(env).axis),
    "task.options.goal_obs": Reach("relative", lambda env: keys.GOAL_ERROR in _one(env, StateConcat).in_keys, expect=True),
    "task.options.max_rate": Reach(0.7, lambda env: _task(env).max_rate),
    "task.options.spin_direction": Reach(-1, lambda env: _task(env).spin_direction),
    "task.options.tolerance": Reach(0.2, lambda env: _task(env).tolerance),
    "task.options.min_turn": Reach(0.7, lambda env: _task(env).min_turn),
    "task.options.max_turn": Reach(1.5, lambda env: _task(env).max_turn),
    "task.options.key_spacing": Reach(0.4, lambda env: _task(env).key_spacing),
    "task.options.shake_std": Reach(0.2, lambda env: _task(env).shake_std),
    # the training env's only (env_from_cfg(training=True)); test_rotate_terms checks evaluation never sees it
    "task.train_options.goal_timeout": Reach(150, lambda env: _task(env).goal_timeout),
    "task.train_options.start_turn_axis": Reach("z", lambda env: env.reset_options.start_turn_axis),
    "task.train_options.schedule": NotEnv("the training loop's TaskSchedule hook ramps the training env's task "
                                          "(test_rotate_curriculum trains with one)"),
    "synergy.name": Reach("full18", lambda env: _one(env, SynergyProjection).synergy.name, group=True),
    "synergy.num_synergies": Reach(3, lambda env: _one(env, SynergyProjection).num_synergies, context=("synergy=human",)),
    "object.name": Reach("egg", lambda env: env.hand.object, group=True),
    "fm.enabled": Reach(True, lambda env: _one(env, ForwardModelEncoding) is not None),
    # a copy of the shipped model elsewhere: the env must load the file named, not the default
    "fm.checkpoint": Reach(lambda _, scratch: str(shutil.copy(DEFAULT_FM, scratch / "fm.pt")),
                           lambda env: _one(env, ForwardModelEncoding).meta["path"], context=("fm=on",)),
    # a trainable encoder is the policy's first module: the env then has no frozen encoding
    "fm.mode": Reach("finetune", lambda env: _one(env, ForwardModelEncoding) is not None, expect=False, context=("fm=on",)),
    "fm.inputs": Reach("latent+state", lambda env: keys.LATENT_STATE in env.observation_spec.keys(), expect=True,
                       context=("fm=on",)),
    "fm.critic": NotEnv("which observation the critic reads (policy_keys, agents)"),
    "fm.aux_coeff": NotEnv("the representation loss's weight (training/representation.py)"),
    "fm.target_tau": NotEnv("the self-predictive target encoder's rate (objectives/representation.py)"),
    "fm.encoder_lr": NotEnv("the trainable encoder's learning rate (its optimizer group: training/agents.py)"),
    "fm.encoder_warmup": NotEnv("the encoder's learning-rate warm-up (training/agents.py)"),
}

KEYS = config_keys()


def test_every_env_config_key_has_a_row():
    """A key of the env groups that this table does not know fails here: wire it into
    ``env_from_cfg`` (or say why it is not the env's) and give it its row; a row whose key left the
    configs goes too."""
    in_configs = {key for _, key in KEYS}
    assert sorted(in_configs - set(REACHES)) == [], "config keys without a row in REACHES"
    assert sorted(set(REACHES) - in_configs) == [], "REACHES rows for keys no config has"


@functools.cache
def _default(task, context):
    return _compose("config", f"task={task}", *BASE, *context)


def _build(task, context, key=None, value=None, group=False):
    cfg = copy.deepcopy(_default(task, context))
    if key is not None:
        if group:  # choose the group, as `task=rotate` / `object=egg` do
            cfg = _compose("config", f"task={task}", *BASE, *context, f"{key.split('.')[0]}={value}")
        else:
            OmegaConf.update(cfg, key, value, merge=False)
    # train_options shape the training env only: read them from the env the policy trains on
    return env_from_cfg(cfg, seed=0, training=key is not None and key.startswith("task.train_options"))


@pytest.mark.parametrize(("task", "key"), [k for k in KEYS if isinstance(REACHES.get(k[1]), Reach)],
                         ids=[f"{t}:{k}" for t, k in KEYS if isinstance(REACHES.get(k), Reach)])
def test_the_key_reaches_the_built_env(task, key, tmp_path):
    """Set the key to a value other than the default build's, build with ``env_from_cfg``, read the
    value back from the env (the transform, the task or the base env that uses it)."""
    row = REACHES[key]
    default = row.read(_build(task, row.context))
    value = row.value(default, tmp_path) if callable(row.value) else row.value
    expect = value if row.expect is None else row.expect
    assert default != expect, f"{key}: the default build already reads {default!r}; pick another value for the row"
    got = row.read(_build(task, row.context, key, value, row.group))
    assert got == expect, f"{key}={value!r} did not reach the env built by env_from_cfg (it reads {got!r})"
