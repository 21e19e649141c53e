"""EnvSettings: the env a run trains and evaluates on, read from its config once or written by hand."""

import dataclasses

import pytest
import torch
from hydra import compose, initialize_config_dir

from torchhand import keys
from torchhand.tasks import RotateTask
from torchhand.training import EnvSettings, env_settings
from torchhand.training.envs import env_from_cfg

from conftest import ROOT, TASKS


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["run_dir=/tmp/unused", *overrides])


@pytest.mark.parametrize("task", sorted(TASKS))
def test_the_typed_defaults_are_the_env_groups_defaults(task):
    """A hand-written EnvSettings with only the task, object and task options is the composed
    config's, field by field: the dataclass's defaults are conf/env/default.yaml's and the synergy's."""
    cfg = _compose(f"task={task}", "object=egg", "synergy=adhoc", "env=default", "fm=off")
    read = env_settings(cfg)
    by_hand = EnvSettings(task, "egg", options=read.options, train_options=read.train_options)
    assert read == by_hand, {f.name for f in dataclasses.fields(read) if getattr(read, f.name) != getattr(by_hand, f.name)}


def test_overrides_reach_the_settings_and_the_env():
    cfg = _compose("task=rotate", "object=pen", "env.num_envs=3", "env.touch=boolean", "env.prev_action=true",
                   "synergy=full20", "task.options.axis=x", "task.train_options.goal_timeout=50",
                   "task.train_options.schedule={weights.tilt: {start: 0, end: -0.1, frames: 100}}")
    s = env_settings(cfg)
    assert (s.object, s.num_envs, s.touch, s.prev_action, s.synergy, s.options["axis"]) == ("pen", 3, "boolean", True, "full20", "x")
    assert s.train_options == {"goal_timeout": 50, "start_turn_axis": None}  # the schedule is the loop's, not the env's
    train, evaluation = s.make(seed=0, training=True), s.make(seed=0)
    task = lambda env: next(t for t in env.transform if isinstance(t, RotateTask))  # noqa: E731
    assert task(train).goal_timeout == 50 and task(evaluation).goal_timeout is None
    assert train.batch_size == (3,) and train.action_spec.shape == (3, 20)
    assert keys.APPLIED_ACTION in train.observation_spec.keys()


def test_env_from_cfg_and_the_settings_build_the_same_env():
    cfg = _compose("task=lift", "object=cube", "env.num_envs=2")
    a, b = env_from_cfg(cfg, seed=3), env_from_cfg(env_settings(cfg), seed=3)
    assert a.observation_spec == b.observation_spec and a.action_spec == b.action_spec
    ra, rb = a.reset(), b.reset()
    assert torch.equal(ra[keys.STATE], rb[keys.STATE])
    one = env_settings(cfg).replace(num_envs=1, object="egg").make(seed=0)
    assert one.batch_size == () and one.hand.object == "egg"



def test_obs_norm_decay_one_weighs_every_step_the_same():
    """decay=1.0 keeps the plain mean of every state seen (a fine-tuning stage keeps its start's
    scale); 0.9999 leans to the recent ones. 300 steps of 1.0, then 300 of 3.0."""
    from tensordict import TensorDict

    from torchhand.transforms import StableVecNorm

    means = {}
    for decay in (1.0, 0.99):
        norm = StableVecNorm(in_keys=["state"], decay=decay, eps=1e-2, reduce_batch_dims=True)
        for value in [1.0] * 300 + [3.0] * 300:
            td = TensorDict({"state": torch.full((2, 1), value)}, [2])
            norm._step(td.clone(), td.clone())
        means[decay] = norm.state_dict()["_extra_state"]["loc.-|-.state"].item()
    assert means[1.0] == pytest.approx(2.0, abs=1e-3)
    assert means[0.99] > 2.9


def test_obs_norm_decay_counts_frames_not_steps():
    """The documented memory of the default decay (docs/configs.md): 0.9999 per frame, and a step of
    32 hands is 32 frames, so after the state's mean jumps from 1 to 3 the running mean has moved
    1 - 1/e of the way in ~313 steps (10,000 frames), not in 10,000 steps."""
    import math

    from tensordict import TensorDict

    from torchhand.transforms import StableVecNorm

    norm = StableVecNorm(in_keys=["state"], decay=0.9999, eps=1e-2, reduce_batch_dims=True)
    for value in [1.0] * 5000 + [3.0] * 313:
        td = TensorDict({"state": torch.full((32, 1), value)}, [32])
        norm._step(td.clone(), td.clone())
    stats = norm.state_dict()["_extra_state"]
    loc, count = stats["loc.-|-.state"].item(), stats["count.-|-.state"].item()
    assert count == 32 * 5313
    # the bias-corrected mean VecNormV2 normalizes with (1 - decay**count ~ 1 after 170k frames)
    assert loc / (1 - 0.9999 ** count) == pytest.approx(1 + 2 * (1 - math.exp(-32 * 313 * 1e-4)), abs=0.01)
