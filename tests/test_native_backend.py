"""The native batched backend: parity with gymnasium-robotics, batches, partial resets, seeding."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchhand import keys, make_base_env, make_env
from torchhand.tasks import TASKS

from conftest import ALL_OBJECTS, ALL_TASKS, ALL_TOUCH

OBS = [keys.TOUCH, keys.OBJECT_POSE, keys.OBJECT_VEL, keys.JOINT_POS, keys.JOINT_VEL, keys.ACTUATOR_POS, keys.REST_CTRL]
#: the backends are bit-identical; any difference at all is a bug
TOL = 0.0


def actions(n, k, seed=0):
    return torch.rand(n, k, generator=torch.Generator().manual_seed(seed)) * 2 - 1


def step_all(env, acts, td):
    out = []
    for a in acts:
        td = td.clone().set("action", a.expand(env.action_spec.shape))
        td = env.step(td)["next"]
        out.append(td)
    return torch.stack(out)


@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_observation_parity_from_the_same_state(object):
    gym = make_base_env(object, backend="gym", seed=3, randomize_orientation=True, randomize_position=True)
    native = make_base_env(object, backend="native", num_envs=1, seed=0)  # a batch of one
    td_gym = gym.reset()
    td_native = native.reset()
    mj = gym.base_env._env.unwrapped
    native.base_env.load_mjdata(0, mj.data, rest_ctrl=mj.hand.to_angles(td_gym[keys.REST_CTRL].numpy()))
    for key in OBS:
        td_native[key] = td_gym[key].unsqueeze(0)
    acts = actions(100, 20)
    a, b = step_all(gym, acts, td_gym), step_all(native, acts, td_native)
    for key in OBS:
        diff = (a[key] - b[key][:, 0]).abs().max().item()
        assert diff <= TOL, (key, diff)
    assert (a[keys.TOUCH] > 0).any()  # contacts happened: the comparison means something


@pytest.mark.parametrize("task", ALL_TASKS)
@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_reward_parity_for_every_task(object, task):
    # A fixed start, so that both backends' own resets give the same state.
    options = dict(randomize_orientation=False, randomize_position=False, max_steps=100)
    if task == "stabilize":
        options["initial_wrist"] = (-0.2, 0.1)
    envs = [make_env(task, object, backend="gym", seed=5, **options), make_env(task, object, backend="native", num_envs=1, seed=5, **options)]
    starts = [e.reset() for e in envs]
    for key in OBS:
        assert (starts[0][key] - starts[1][key][0]).abs().max() <= TOL, key
    k = envs[0].action_spec.shape[-1]
    acts = actions(100, k, seed=1)
    a, b = (step_all(e, acts, td) for e, td in zip(envs, starts))
    assert torch.equal(b[keys.REWARD][:, 0], a[keys.REWARD])
    assert torch.equal(b[keys.DONE][:, 0], a[keys.DONE])
    metric = TASKS[task].metric_key
    assert torch.equal(b[metric][:, 0], a[metric])
    for term in TASKS[task].default_weights:
        assert torch.equal(b[keys.reward_term(term)][:, 0], a[keys.reward_term(term)])


@pytest.mark.parametrize("touch", ALL_TOUCH)
@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_batched_specs(object, touch):
    env = make_base_env(object, num_envs=3, touch=touch, seed=0)
    check_env_specs(env)
    assert env.batch_size == (3,) and env.action_spec.shape == (3, 20)


def test_batch_starts_differ_and_seed_fixes_them():
    env = make_base_env("cube", num_envs=4, seed=1, randomize_orientation=True)
    a = env.reset()[keys.OBJECT_POSE]
    assert len({tuple(q.tolist()) for q in a}) == 4
    b = make_base_env("cube", num_envs=4, seed=1, randomize_orientation=True).reset()[keys.OBJECT_POSE]
    assert torch.equal(a, b)


def test_partial_reset_keeps_the_other_envs():
    env = make_base_env("egg", num_envs=3, seed=0, randomize_orientation=True)
    td = env.reset()
    for a in actions(5, 20):
        td["action"] = a.expand(3, 20)
        td = env.step(td)["next"]
    before = td[keys.OBJECT_POSE].clone()
    td.set("_reset", torch.tensor([[False], [True], [False]]))
    after = env.reset(td)
    assert torch.equal(after[keys.OBJECT_POSE][[0, 2]], before[[0, 2]])
    assert not torch.equal(after[keys.OBJECT_POSE][1], before[1])
    assert after[keys.STEP_COUNT][1].item() == 0 and after[keys.STEP_COUNT][0].item() == 5


def test_threads_do_not_change_the_result():
    outs = []
    for threads in (1, 2):
        env = make_base_env("pen", num_envs=4, num_threads=threads, seed=2, randomize_orientation=True)
        outs.append(step_all(env, actions(20, 20), env.reset())[keys.JOINT_POS])
    assert torch.equal(outs[0], outs[1])


@pytest.mark.parametrize("task", ALL_TASKS)
def test_make_env_batched_every_task(task):
    env = make_env(task, "egg", num_envs=4, seed=0, max_steps=30)
    check_env_specs(env)
    td = env.rollout(70, break_when_any_done=False)  # crosses episode ends: auto partial resets
    assert td.shape == (4, 70)
    assert torch.isfinite(td["next", keys.REWARD]).all() and torch.isfinite(td["next", keys.STATE]).all()
    assert td["next", keys.DONE].sum() >= 4 * 2  # every env ended (truncated or dropped) twice at least


def test_unbatched_native_env_looks_like_the_gym_one():
    native, gym = make_base_env("egg", seed=0), make_base_env("egg", backend="gym", seed=0)
    assert native.batch_size == gym.batch_size == torch.Size([])
    assert native.observation_spec == gym.observation_spec
    assert native.action_spec == gym.action_spec
    a, b = native.reset(), gym.reset()
    for key in OBS:
        assert torch.equal(a[key], b[key]), key


def test_gym_backend_is_one_hand():
    with pytest.raises(ValueError, match="num_envs=4: the gym backend steps one hand"):
        make_base_env("cube", backend="gym", num_envs=4)
    with pytest.raises(ValueError, match="num_envs=0"):
        make_base_env("cube", num_envs=0)
