"""Composing torchhand in your own TorchRL code: RewardTerm, extra_rewards, the option list."""

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import check_env_specs

from torchhand import keys, make_env
from torchhand.tasks import TASKS, RewardTerm

from conftest import ALL_OBJECTS, ALL_TASKS


def spin(td):
    return td[keys.OBJECT_VEL][..., 3:].norm(dim=-1, keepdim=True)


def test_reward_is_the_task_reward_plus_the_weighted_term():
    env = make_env("lift", "egg", extra_rewards=[RewardTerm("angular_speed", spin, weight=-0.05)], seed=0)
    td = env.rollout(30)
    terms = td["next", keys.REWARD_TERMS]
    task = sum(w * terms[name] for name, w in TASKS["lift"].default_weights.items())
    torch.testing.assert_close(terms["angular_speed"], spin(td["next"]))  # unweighted, as fn computed it
    torch.testing.assert_close(td["next", keys.REWARD], task - 0.05 * terms["angular_speed"])
    assert td[keys.REWARD_TERMS, "angular_speed"][0].item() == 0.0  # zero at reset


@pytest.mark.parametrize("task", ALL_TASKS)
@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_an_extra_term_passes_check_env_specs(task, object):
    env = make_env(task, object, extra_rewards=[RewardTerm("angular_speed", spin, weight=-0.1)], seed=0, max_steps=10)
    check_env_specs(env)


def test_an_extra_term_in_a_collector_on_a_batch_of_hands():
    env = make_env("explore", "cube", num_envs=4, max_steps=8,
                   extra_rewards=[RewardTerm("angular_speed", spin, weight=-0.1), RewardTerm("height", lambda td: td[keys.OBJECT_POSE][..., 2:3])])
    collector = Collector(env, None, frames_per_batch=32, total_frames=64)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2 and {"angular_speed", "height"} <= set(batches[0]["next", keys.REWARD_TERMS].keys())


def test_reward_term_errors():
    with pytest.raises(ValueError, match="give a non-empty name"):
        RewardTerm("", spin)
    with pytest.raises(TypeError, match="fn must be a callable"):
        RewardTerm("angular_speed", 3.0)
    with pytest.raises(ValueError, match="already has a reward term of that name"):
        make_env("lift", "egg", extra_rewards=[RewardTerm("palm", spin)]).rollout(2)
    env = make_env("lift", "egg", extra_rewards=[RewardTerm("flat", lambda td: td[keys.OBJECT_VEL].norm(dim=-1))])
    with pytest.raises(ValueError, match=r"fn returned shape \(\); the reward is \(1,\).*keepdim=True"):
        env.rollout(2)
    with pytest.raises(TypeError, match="is not a transform; build it with torchhand.tasks.RewardTerm"):
        make_env("lift", "egg", extra_rewards=[spin])


def test_unknown_options_list_everything_make_env_accepts():
    with pytest.raises(TypeError) as err:
        make_env("lift", "egg", k=6)
    message = str(err.value)
    for name in ("'k'", "num_synergies", "extra_rewards", "max_steps", "randomize_position", "weights", "drop_threshold", "height_ref"):
        assert name in message, name


def _pieces(hand):
    from torchrl.envs import RewardSum

    from torchhand.tasks import RotateTask
    from torchhand.transforms import DeltaActionClip, StateConcat, SynergyProjection

    return [RotateTask(hand), StateConcat(), SynergyProjection("adhoc"), DeltaActionClip(0.1), RewardSum()]


def test_wrapping_in_torchrls_transformed_env_works_like_append_transform():
    from torchrl.envs import Compose, TransformedEnv

    from torchhand.envs import make_base_env, set_seed

    base = make_base_env("pen")
    wrapped = TransformedEnv(base, Compose(*_pieces(base.hand)))
    wrapped.rollout(3)  # without a policy: TorchRL samples the outer (synergy, delta) action spec
    check_env_specs(wrapped)
    appended = make_base_env("pen")
    for t in _pieces(appended.hand):
        appended.append_transform(t)
    set_seed(wrapped, 3)
    appended.set_seed(3)
    torch.manual_seed(0)
    a = wrapped.rollout(30)
    torch.manual_seed(0)
    b = appended.rollout(30)
    for key in (keys.STATE, keys.GOAL_QUAT, keys.REWARD):
        assert torch.equal(a["next", key], b["next", key]), key  # the same trajectory, goals included
    collector = Collector(wrapped, None, frames_per_batch=8, total_frames=16)
    assert len(list(collector)) == 2
    collector.shutdown()


@pytest.mark.parametrize("task", ["rotate", "stabilize"])
def test_torchrls_own_set_seed_reaches_the_outer_transforms(task):
    """``wrapped.set_seed`` is TorchRL's (it seeds the base env only, as collectors call it): the outer
    Compose's goal sampler / wrist walk must still get the seeds ``append_transform``'s env gives them,
    whatever they drew before, and a second seed must give a different trajectory."""
    from torchrl.envs import Compose, TransformedEnv

    from torchhand.envs import make_base_env
    from torchhand.tasks import RotateTask, StabilizeTask

    def pieces(hand):
        first = RotateTask(hand) if task == "rotate" else StabilizeTask(hand)
        return [first, *_pieces(hand)[1:]]

    base = make_base_env("pen")
    wrapped = TransformedEnv(base, Compose(*pieces(base.hand)))
    appended = make_base_env("pen")
    for t in pieces(appended.hand):
        appended.append_transform(t)
    key = keys.GOAL_QUAT if task == "rotate" else keys.STATE
    runs = {}
    for seed in (3, 4, 3):
        wrapped.rollout(7)  # the generators are dirty before each seeding
        wrapped.set_seed(seed)
        appended.set_seed(seed)
        torch.manual_seed(0)
        a = wrapped.rollout(20)
        torch.manual_seed(0)
        b = appended.rollout(20)
        assert torch.equal(a["next", key], b["next", key]), seed
        runs.setdefault(seed, []).append(a["next", key])
    assert torch.equal(*runs[3])
    assert not torch.equal(runs[3][0], runs[4][0])


def test_lazy_seeds_count_the_random_transforms_of_every_inner_layer():
    """Random transforms in two layers (a goal sampler inside, a wrist walk outside): TorchRL's
    ``set_seed`` must give each the seed ``torchhand.envs.set_seed`` gives it (its place counted from
    the base env over every layer), not the first seed again."""
    from torchrl.envs import Compose, TransformedEnv

    from torchhand.envs import make_base_env, set_seed
    from torchhand.tasks import RotateTask, StabilizeTask

    def build():
        base = make_base_env("pen")
        base.append_transform(RotateTask(base.hand))
        return TransformedEnv(base, Compose(StabilizeTask(base.hand)))

    lazy, explicit = build(), build()
    lazy.set_seed(5)
    set_seed(explicit, 5)
    outer_lazy, outer_explicit = lazy.transform[0], explicit.transform[0]
    lazy.reset(), explicit.reset()
    assert torch.equal(outer_lazy.generator.get_state(), outer_explicit.generator.get_state())
    inner = lazy.base_env.transform[-1]
    assert not torch.equal(outer_lazy.generator.get_state(), inner.generator.get_state())


def test_action_transforms_in_the_wrong_order_warn():
    from torchhand.envs import make_base_env
    from torchhand.transforms import DeltaActionClip, SynergyProjection

    env = make_base_env("pen")
    env.append_transform(DeltaActionClip(0.1))
    with pytest.warns(UserWarning, match="DeltaActionClip sits below SynergyProjection.*Append SynergyProjection first"):
        env.append_transform(SynergyProjection("adhoc"))
        env.action_spec
    import warnings

    right = make_base_env("pen")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # the right order: no warning
        right.append_transform(SynergyProjection("adhoc"))
        right.append_transform(DeltaActionClip(0.1))
        right.rollout(2)
