"""make_env over every task x object x synergy; order, determinism and options."""

import numpy as np
import pytest
import torch
from torchrl.envs import RewardSum, StepCounter
from torchrl.envs.utils import check_env_specs

from torchhand import keys, make_env
from torchhand.envs.gym_backend import HandObservation
from torchhand.models.forward_model import make_forward_model
from torchhand.synergies import ADHOC_GROUPS
from torchhand.tasks import TASKS
from torchhand.transforms import AppliedAction, DeltaActionClip, ForwardModelEncoding, StateConcat, SynergyProjection

from conftest import ALL_OBJECTS, ALL_SYNERGIES, ALL_TASKS


@pytest.mark.parametrize("synergy", ALL_SYNERGIES)
@pytest.mark.parametrize("object", ALL_OBJECTS)
@pytest.mark.parametrize("task", ALL_TASKS)
def test_every_combination(task, object, synergy):
    env = make_env(task, object, synergy=synergy, seed=0)
    check_env_specs(env)
    td = env.rollout(10, break_when_any_done=False)
    for key in (keys.STATE, keys.REWARD, keys.TOUCH, keys.OBJECT_POSE, keys.CTRL_TARGET):
        assert torch.isfinite(td["next", key].float()).all(), key
    metric = TASKS[task].metric_key
    assert metric in td["next"].keys()
    width = 249 if task == "rotate" else 245
    assert td["next", keys.STATE].shape == (10, width)


def test_transform_order_is_pinned():
    env = make_env("lift", "egg")
    order = [type(t) for t in env.transform]
    assert order == [StepCounter, AppliedAction, TASKS["lift"], StateConcat, SynergyProjection, DeltaActionClip, RewardSum]
    with_fm = make_env("lift", "egg", fm=make_forward_model(245, 20, latent_dim=4))
    assert [type(t) for t in with_fm.transform][3:5] == [StateConcat, ForwardModelEncoding]
    gym = make_env("lift", "egg", backend="gym")
    assert [type(t) for t in gym.transform][:2] == [HandObservation, StepCounter]
    absolute = make_env("lift", "egg", control="absolute")
    assert DeltaActionClip not in [type(t) for t in absolute.transform]


def test_named_observations_stay_beside_state():
    td = make_env("explore", "cube", seed=0).rollout(3)
    for key in (keys.TOUCH, keys.OBJECT_POSE, keys.OBJECT_VEL, keys.JOINT_POS, keys.JOINT_VEL, keys.N_ORIENTATIONS):
        assert key in td["next"].keys()
    assert keys.EPISODE_REWARD in td["next"].keys()


def test_adhoc_couplings_on_the_physics():
    env = make_env("explore", "cube", backend="gym", seed=0)
    hand = env.hand
    mj = env.base_env._env.unwrapped
    td = env.reset()
    ctrl = []
    gen = torch.Generator().manual_seed(1)
    for _ in range(60):
        td["action"] = torch.rand(7, generator=gen) * 2 - 1
        td = env.step(td)["next"]
        ctrl.append(mj.data.ctrl.copy())
    ctrl = np.stack(ctrl)
    names = hand.actuator_names
    for parent, children in ADHOC_GROUPS.items():
        for child, alpha in children:
            np.testing.assert_allclose(ctrl[:, names.index(child)], alpha * ctrl[:, names.index(parent)], atol=1e-5)
    steps = np.abs(np.diff(ctrl, axis=0))
    assert (steps <= 0.1 * hand.ctrl_half_range + 1e-6).all()


def _rollout(task, seed, steps=30, **kw):
    env = make_env(task, "cube", seed=seed, **kw)
    gen = torch.Generator().manual_seed(123)
    actions = torch.rand(steps, *env.action_spec.shape, generator=gen) * 2 - 1
    td = env.reset()
    out = [td.clone()]
    for a in actions:
        td["action"] = a
        td = env.step(td)["next"].clone()
        out.append(td.exclude(keys.REWARD, keys.DONE, keys.TERMINATED, keys.TRUNCATED, keys.REWARD_TERMS, keys.DROPPED))
    out.append(env.reset())
    return out


@pytest.mark.parametrize("task", ALL_TASKS)
def test_same_seed_same_trajectory(task):
    a, b = _rollout(task, 7), _rollout(task, 7)
    for x, y in zip(a, b):
        for key in x.keys(True, True):
            assert torch.equal(x[key], y[key]), (task, key)


def test_seed_drives_the_task_randomness():
    goals = [_rollout("rotate", s, steps=1)[0][keys.GOAL_QUAT] for s in (1, 2)]
    assert not torch.equal(goals[0], goals[1])
    wrists = [_rollout("stabilize", s, steps=1)[0][keys.WRIST_TARGET] for s in (1, 2)]
    assert not torch.equal(wrists[0], wrists[1])


def test_options_reach_the_env_and_the_task():
    env = make_env("rotate", "pen", axis="x", max_steps=5, tolerance=0.1, touch="boolean")
    task = env.transform[2]
    assert task.axis == "x" and task.tolerance == 0.1
    td = env.rollout(20)
    assert td.shape == (5,)
    assert set(td["next", keys.TOUCH].unique().tolist()) <= {0.0, 1.0}
    env = make_env("lift", "cube", synergy="human", num_synergies=3, max_delta=0.05)
    assert env.action_spec.shape == (3,) and env.transform[5].max_delta == 0.05


def test_bad_options():
    with pytest.raises(TypeError, match="make_env\\('lift'\\).*options are"):
        make_env("lift", "cube", axis="z")
    with pytest.raises(ValueError, match="unknown control mode 'velocity'"):
        make_env("lift", control="velocity")
    with pytest.raises(ValueError, match="unknown task 'reach'"):
        make_env("reach")
    with pytest.raises(ValueError, match="unknown object 'ball'"):
        make_env("lift", "ball")
