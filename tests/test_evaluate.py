"""Evaluation: a batch of hands plays the episodes, each hand's first episode counted whole."""

import math

import pytest
import torch

from torchhand import keys, make_env
from torchhand.training.evaluate import evaluate_policy


def test_batched_evaluation_counts_each_hands_first_episode():
    # stabilize drops the object at different times on different hands: episodes of unequal length
    env = make_env("stabilize", "pen", num_envs=4, max_steps=30, seed=5)
    torch.manual_seed(0)  # the random policy samples the action spec with torch's generator
    result = evaluate_policy(env, None, episodes=6, task="stabilize")
    assert result["episodes"] == 6
    # the same two rounds by hand: reset all, 30 steps, each hand's steps up to its first done
    torch.manual_seed(0)
    ref = make_env("stabilize", "pen", num_envs=4, max_steps=30, seed=5)
    lengths = []
    for _ in range(2):
        done = ref.rollout(30, break_when_any_done=False)["next", keys.DONE].squeeze(-1)
        lengths += [int(d.nonzero()[0, 0]) + 1 for d in done]
    lengths = torch.tensor(lengths[:6], dtype=torch.float64)
    assert 1 <= lengths.min() < lengths.max() == 30  # a drop cut one episode short (seed 5)
    assert result["episode_length"]["mean"] == lengths.mean().item()
    assert result["metric"]["mean"] == lengths.mean().item()  # stabilize's metric is the episode length


def test_unbatched_and_batched_evaluation_agree_on_the_format():
    one = evaluate_policy(make_env("lift", "cube", max_steps=8, seed=1), None, episodes=2, task="lift")
    many = evaluate_policy(make_env("lift", "cube", num_envs=3, max_steps=8, seed=1), None, episodes=2, task="lift")
    assert one.keys() == many.keys() and one["episodes"] == many["episodes"] == 2
    assert one["episode_length"]["max"] <= 8 and many["episode_length"]["max"] <= 8


def test_evaluation_is_deterministic_and_the_trained_policy_takes_its_mode():
    """The same env seed gives the same numbers; the trained policy's numbers do not depend on
    torch's generator (it acts on the mode of its distribution, no sampling; a policy that sampled
    would make every evaluation a different number). The random policy draws from its own seeded
    generator: its numbers follow ``random_seed``, not the global generator's state (which a
    training run before it has moved by an amount that depends on the run), and leave that state
    as it was."""
    from torchhand.models import make_actor

    def evaluate(torch_seed, policy, **kwargs):
        env = make_env("lift", "egg", num_envs=4, max_steps=20, seed=3)
        torch.manual_seed(torch_seed)
        return evaluate_policy(env, policy, episodes=4, task="lift", **kwargs)

    torch.manual_seed(0)
    env = make_env("lift", "egg", num_envs=4, max_steps=20, seed=3)
    actor = make_actor(keys.STATE, env.observation_spec[keys.STATE].shape[-1], env.action_spec)
    with torch.no_grad():  # a wide distribution: sampling from it would move the hand far from the mode
        actor.module[0].module[0][-1].bias[7:] = 3.0
    first, again, other_torch_seed = evaluate(0, actor), evaluate(0, actor), evaluate(1, actor)
    assert first == again == other_torch_seed
    assert evaluate(0, None) == evaluate(0, None) == evaluate(1, None) != evaluate(0, None, random_seed=1)
    torch.manual_seed(7)
    state = torch.get_rng_state()
    evaluate_policy(make_env("lift", "egg", num_envs=4, max_steps=20, seed=3), None, episodes=4, task="lift")
    assert torch.equal(torch.get_rng_state(), state)


def test_a_batched_round_stops_when_every_counted_hand_has_ended():
    """Two episodes on a batch of 4 hands (stabilize/pen, random policy, seed 2: the first two hands
    drop the pen at steps 135 and 92): the round takes 135 steps, not the 300-step limit, and the
    episodes are those of a full-length rollout (same starts, same actions)."""
    env = make_env("stabilize", "pen", num_envs=4, max_steps=300, seed=2)
    stepped = []
    original = env.step
    env.step = lambda td: (stepped.append(1), original(td))[1]
    torch.manual_seed(0)
    result = evaluate_policy(env, None, episodes=2, task="stabilize")
    torch.manual_seed(0)
    full = make_env("stabilize", "pen", num_envs=4, max_steps=300, seed=2).rollout(300, break_when_any_done=False)
    done = full["next", keys.DONE].squeeze(-1)[:2]
    lengths = torch.tensor([int(d.nonzero()[0, 0]) + 1 for d in done], dtype=torch.float64)
    assert lengths.max() < 300 and len(stepped) == lengths.max()  # stopped at the last counted first episode
    assert result["episode_length"]["mean"] == lengths.mean().item()


def test_the_evaluation_env_keeps_the_training_normalization_frozen():
    """recipes.train's evaluation normalizes observations with the training run's statistics and
    leaves them as they were: evaluation episodes are not training data (a policy evaluated on
    statistics that its own evaluation moved sees other inputs than it was trained on, and two
    evaluations of one checkpoint would differ)."""
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from torchhand.training.envs import env_from_cfg, obs_norm_of
    from torchhand.training.evaluate import eval_env

    from conftest import state_tensors as flat

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["task=lift", "object=egg", "run_dir=/tmp/unused", "env.num_envs=4",
                                           "env.obs_norm=true"])

    train = env_from_cfg(cfg, seed=0)
    train.rollout(20, break_when_any_done=False)  # statistics away from their initial values
    trained = flat(obs_norm_of(train).state_dict())
    assert any(v.is_floating_point() and v.abs().sum() > 0 for v in trained.values())
    ev = eval_env(cfg, train, episodes=4)
    norm = obs_norm_of(ev)
    assert flat(norm.state_dict()).keys() == trained.keys()
    ev.rollout(30, break_when_any_done=False)
    for k, v in flat(norm.state_dict()).items():
        assert torch.equal(v, trained[k]), f"the evaluation moved the normalization's {k}"
    assert all(torch.equal(v, trained[k]) for k, v in flat(obs_norm_of(train).state_dict()).items())


def test_episode_statistics_are_the_mean_and_population_std_of_the_episodes():
    """eval.json's ``mean``/``std``/``min``/``max`` of an evaluation, on hand-made episode values:
    the std over the evaluated episodes themselves (ddof 0), as every results table quotes it."""
    from torchhand.training.evaluate import _stats

    # deviations from the mean 3: -2, -1, 0, 3; squared, 14 over 4 episodes
    assert _stats([1.0, 2.0, 3.0, 6.0]) == pytest.approx({"mean": 3.0, "std": math.sqrt(14 / 4), "max": 6.0, "min": 1.0})


def test_the_random_baseline_is_seeded_per_run(monkeypatch):
    """A run's random policy draws its actions from the run's evaluation seed, so two seeds of a
    sweep get two random baselines (one shared action stream gave 0.00847 off the palm twice)."""
    from omegaconf import OmegaConf

    from torchhand.training import evaluate as loading

    seen = []
    monkeypatch.setattr(loading, "eval_env", lambda cfg, train_env, **kw: None)
    monkeypatch.setattr(loading, "trained_vs_random",
                        lambda env, policy, episodes, task, *, random_seed=0, random_env=None: seen.append(random_seed))
    for seed in (0, 1):
        loading.evaluate_run(OmegaConf.create({"seed": seed, "task": {"name": "lift"}}), None, None, episodes=1)
    assert seen == [loading.EVAL_SEED_OFFSET, loading.EVAL_SEED_OFFSET + 1]


def test_the_random_baseline_does_not_depend_on_the_policy_beside_it():
    """evaluate_run plays the random policy on an env of its own: beside a policy whose episodes
    end early (a hand driven to -1 drops the egg in ~110 steps) or one that holds still for all 200,
    the random column is the same numbers (played after the trained policy on the same env, its
    starts followed the resets that the trained policy's episode lengths had drawn)."""
    from tensordict.nn import TensorDictModule

    from torchhand.training import EnvSettings
    from torchhand.training.evaluate import evaluate_run

    settings = EnvSettings("lift", "egg", num_envs=4, obs_norm=False, options={"max_steps": 200})
    env = settings.make(seed=0)

    def constant(value):
        return TensorDictModule(lambda state: torch.full((*state.shape[:-1], env.action_spec.shape[-1]), value),
                                in_keys=[keys.STATE], out_keys=[keys.ACTION])

    results = [evaluate_run(settings, constant(v), env, episodes=8, seed=2) for v in (-1.0, 0.0)]
    lengths = [r["trained"]["episode_length"]["mean"] for r in results]
    assert lengths[0] != lengths[1]  # the premise: the two policies' episodes end at other times
    assert results[0]["random"] == results[1]["random"]
