"""TorchRL's transform test contract, for every torchhand transform and task (as torchrl's own
``test/transforms`` does): alone on a single env, appended to the base env and wrapped by TorchRL's
``TransformedEnv(..., Compose(...))``, in a batch of hands, under ``SerialEnv`` and ``ParallelEnv``
(2 workers), ``check_env_specs`` each time, and, for the observation transforms that are a function
of what a replay buffer stores, the same output computed at sample time. A transform listed once in
:data:`CASES` gets every test.
"""

from __future__ import annotations

import functools

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from torchhand import keys
from torchhand.envs import make_base_env
from torchhand.tasks import TASKS
from torchhand.tasks.base import task_of
from torchhand.transforms import (
    DEFAULT_LAYOUT,
    AppliedAction,
    DeltaActionClip,
    ForwardModelEncoding,
    GoalRelative,
    StableVecNorm,
    StateConcat,
    SynergyProjection,
)

OBJECT = "egg"


def _state(hand):
    return StateConcat(DEFAULT_LAYOUT)


#: name -> (what it needs in front of it, the transform), each a function of the env's HandModel
CASES = {
    "AppliedAction": ((), lambda hand: AppliedAction()),
    "StateConcat": ((), _state),
    "GoalRelative": ((lambda hand: TASKS["rotate"](hand),), lambda hand: GoalRelative("z")),
    "StableVecNorm": ((_state,), lambda hand: StableVecNorm(in_keys=[keys.STATE], eps=1e-2)),
    "ForwardModelEncoding": ((_state,), lambda hand: ForwardModelEncoding("default")),
    "SynergyProjection": ((), lambda hand: SynergyProjection("adhoc", hand=hand)),
    "DeltaActionClip": ((lambda hand: SynergyProjection("adhoc", hand=hand),), lambda hand: DeltaActionClip(0.1)),
    **{f"task:{name}": ((lambda hand: AppliedAction(),), functools.partial(lambda cls, hand: cls(hand), cls))
       for name, cls in TASKS.items()},
}
#: observation transforms whose output is a function of the stored step: checked from a replay buffer
FROM_STORAGE = {"StateConcat": keys.STATE, "GoalRelative": keys.GOAL_ERROR}


def _transforms(name, hand):
    needs, make = CASES[name]
    return [need(hand) for need in needs] + [make(hand)]


def appended(name, num_envs=None, seed=0):
    """The base env with the case's transforms appended one by one (a module-level function: ParallelEnv pickles it)."""
    env = make_base_env(OBJECT, num_envs=num_envs, max_steps=20)
    for transform in _transforms(name, env.hand):
        env.append_transform(transform)
    env.set_seed(seed)
    return env


def wrapped(name, num_envs=None):
    base = make_base_env(OBJECT, num_envs=num_envs, max_steps=20)
    return TransformedEnv(base, Compose(*_transforms(name, base.hand)))


@pytest.mark.parametrize("name", CASES)
def test_alone_on_one_env(name):
    env = appended(name)
    check_env_specs(env)
    td = env.rollout(5)
    assert td.batch_size == torch.Size([5])


@pytest.mark.parametrize("name", CASES)
def test_appended_and_wrapped_give_the_same_specs_and_steps(name):
    check_env_specs(wrapped(name))
    a, w = appended(name), wrapped(name)  # fresh: check_env_specs' rollout moves running statistics
    assert set(a.observation_spec.keys(True, True)) == set(w.observation_spec.keys(True, True))
    assert a.full_action_spec == w.full_action_spec
    a.set_seed(1)
    w.set_seed(1)
    torch.manual_seed(0)
    ra = a.rollout(4)
    torch.manual_seed(0)
    rw = w.rollout(4)
    for key in ra["next"].keys(True, True):
        torch.testing.assert_close(ra["next", key], rw["next", key], msg=f"{name}: next/{key}")


@pytest.mark.parametrize("name", CASES)
def test_in_a_batch_of_hands(name):
    env = appended(name, num_envs=3)
    check_env_specs(env)
    assert env.rollout(4).batch_size == torch.Size([3, 4])


@pytest.mark.parametrize("name", CASES)
def test_under_serial_env(name):
    env = SerialEnv(2, functools.partial(appended, name))
    try:
        check_env_specs(env)
        assert env.rollout(4).batch_size == torch.Size([2, 4])
    finally:
        env.close()


#: in the default run, the two with state across steps (rotate's goals, the integrated targets); the
#: rest in -m slow: each ParallelEnv spawns two interpreters (~20 s of CPU)
PARALLEL_DEFAULT = ("task:rotate", "DeltaActionClip")


@pytest.mark.parametrize("name", [n if n in PARALLEL_DEFAULT else pytest.param(n, marks=pytest.mark.slow) for n in CASES])
def test_under_parallel_env(name):
    env = ParallelEnv(2, functools.partial(appended, name), mp_start_method="spawn")
    try:
        check_env_specs(env)
        td = env.rollout(4)
        assert td.batch_size == torch.Size([2, 4])
        for key in td["next"].keys(True, True):
            value = td["next", key]
            if value.is_floating_point():
                assert torch.isfinite(value).all(), f"{name}: next/{key} not finite"
        if name.startswith("task:") and (keys.TASK_STATE, "count") in env.full_state_spec.keys(True, True):
            # the workers go on from the state the parent's tensordict carries, set by hand here
            td = env.reset()
            td[keys.TASK_STATE, "count"] = torch.full_like(td[keys.TASK_STATE, "count"], 5)
            out = env.step(td.set(keys.ACTION, env.action_spec.rand()))
            metric = TASKS[name.removeprefix("task:")].metric_key
            assert (out["next", metric] >= 5).all() and (out["next", keys.TASK_STATE, "count"] >= 5).all()
    finally:
        env.close()


def _garbage(value: torch.Tensor) -> torch.Tensor:
    if value.dtype == torch.bool:
        return ~value
    return value + (7 if not value.is_floating_point() else 1.0)


@pytest.mark.parametrize("name", TASKS)
def test_a_task_goes_on_from_the_state_its_tensordict_carries(name):
    """A task's episode state is ``("task_state", ...)`` in the tensordict and in the env's state
    and observation specs, and each step goes on from what its input carries: a task whose
    attributes are overwritten with garbage before every step and reset gives the same steps."""
    runs = []
    for scramble in (False, True):
        env = appended(f"task:{name}", num_envs=2, seed=3)
        task = task_of(env)
        generator = torch.Generator().manual_seed(0)
        td, steps = env.reset(), []
        for t in range(8):
            if scramble:
                task.state.tensors = {k: _garbage(v) for k, v in task.state.tensors.items()}
            if t == 5:  # a partial reset, as a collector does it: the other hand keeps its state
                td = env.reset(td.set("_reset", torch.tensor([[True], [False]])))
                steps.append(td.exclude("_reset").clone())
                if scramble:
                    task.state.tensors = {k: _garbage(v) for k, v in task.state.tensors.items()}
            action = torch.rand(env.action_spec.shape, generator=generator) * 2 - 1
            stepped = env.step(td.set(keys.ACTION, action))
            steps.append(stepped["next"].clone())
            td = step_mdp(stepped)
        runs.append(steps)
    state_keys = set(task.episode_state_spec(torch.Size([2]), "cpu"))
    if not state_keys:
        assert keys.TASK_STATE not in env.full_state_spec.keys() and keys.TASK_STATE not in steps[0].keys()
        return
    assert set(env.full_state_spec[keys.TASK_STATE].keys()) == state_keys
    assert set(env.observation_spec[keys.TASK_STATE].keys()) == state_keys
    for t, (kept, scrambled) in enumerate(zip(*runs)):
        assert set(kept[keys.TASK_STATE].keys()) == state_keys
        for key in kept.keys(True, True):
            assert torch.equal(kept[key], scrambled[key]), f"{name}: step {t}: next/{key}"


@pytest.mark.parametrize("name", sorted(FROM_STORAGE))
def test_as_a_replay_buffer_transform(name):
    """Stored raw (without the transform), sampled through it: the same output as the env's."""
    env = appended(name)
    td = env.rollout(6)
    out_key = FROM_STORAGE[name]
    raw = td.exclude(out_key).reshape(-1)
    transform = CASES[name][1](env.hand)
    rb = ReplayBuffer(storage=LazyTensorStorage(16), transform=transform, batch_size=6)
    rb.extend(raw)
    sample = rb.sample()
    index = sample["index"] if "index" in sample.keys() else None
    assert out_key in sample.keys()
    if index is None:  # the sampler draws with replacement: match rows by their stored step count
        by_step = {int(s): v for s, v in zip(td[keys.STEP_COUNT].reshape(-1), td[out_key].reshape(6, -1))}
        for s, v in zip(sample[keys.STEP_COUNT].reshape(-1), sample[out_key].reshape(6, -1)):
            torch.testing.assert_close(v, by_step[int(s)])
    assert isinstance(sample, TensorDict)
