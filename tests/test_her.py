"""Hindsight relabelling with batched hands (algo.her): relabelled goals come from later in the same
hand's episode, their rewards are the task's recomputed for the new goal (written out here by hand),
the state carries the new goal, and a full buffer samples after a multi-item write."""

import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict
from torchrl.data import HERReplayBuffer, LazyTensorStorage

from torchhand import keys, make_env
from torchhand.errors import UserError
from torchhand.geometry import quat_angle, quat_conj, quat_mul, twist_angle
from torchhand.training.agents import make_agent
from torchhand.training.envs import env_from_cfg, policy_keys
from torchhand.training.her import GoalRelabel, HandHERReplayBuffer
from torchhand.transforms import state_layout_of

from conftest import ROOT, train_here

WEIGHTS = {"key_orientation": 0.0, "goal": 20.0, "progress": 3.0, "turn_rate": 0.5, "spin": 0.25, "drop": -10.0,
           "off_axis": -2.0}
HANDS, T = 2, 12


def _env(**kwargs):
    return make_env("rotate", "cube", num_envs=HANDS, seed=0, max_steps=1000, weights=WEIGHTS, **kwargs)


def _batch(env, done_at=((0, 4),)):
    """A collector-shaped batch [hands, T] of random actions, with episode ends written at
    ``done_at`` (hand, step) so that each hand's row holds two episodes where asked."""
    td = env.rollout(T, break_when_any_done=False)
    done = torch.zeros(HANDS, T, 1, dtype=torch.bool)
    for hand, step in done_at:
        done[hand, step] = True
    td.set(("next", keys.DONE), done)
    return td


def _buffer(env, strategy="future", size=4096, ratio=1.0):
    relabel = GoalRelabel(env)
    rb = HandHERReplayBuffer(relabel, size=size, batch_size=512, strategy=strategy, her_ratio=ratio)
    return rb, relabel


def _fill(rb, relabel, batch):
    relabel.mark(batch)
    kept = [keys.STATE, ("next", keys.STATE), ("next", keys.REWARD), keys.ACTION, *relabel.stored_keys(),
            *[("next", *keys.reward_term(name)) for name in WEIGHTS]]
    flat = batch.select(*kept).reshape(-1)
    # which hand, step and episode each row is: the test's own bookkeeping, not stored
    hand = torch.arange(HANDS).repeat_interleave(T)
    step = torch.arange(T).repeat(HANDS)
    done = batch.get(("next", keys.DONE)).reshape(-1)
    episode = torch.zeros(HANDS * T, dtype=torch.long)
    for i in range(1, HANDS * T):
        episode[i] = 0 if hand[i] != hand[i - 1] else episode[i - 1] + int(done[i - 1])
    rb.extend(flat)
    return flat, hand, step, episode


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_a_relabelled_goal_is_one_the_same_hand_reached_in_the_same_episode(strategy):
    env = _env()
    rb, relabel = _buffer(env, strategy)
    flat, hand, step, episode = _fill(rb, relabel, _batch(env, done_at=((0, 4), (1, 7))))
    achieved = flat.get(("next", keys.ACHIEVED_GOAL))
    torch.manual_seed(0)
    sample, info = rb.sample(return_info=True)
    rows = info["index"]
    for i, row in enumerate(rows.tolist()):
        source = int((achieved - sample[keys.GOAL_QUAT][i]).abs().sum(-1).argmin())
        assert torch.equal(achieved[source], sample[keys.GOAL_QUAT][i]) and torch.equal(sample["next", keys.GOAL_QUAT][i], achieved[source])
        assert hand[source] == hand[row] and episode[source] == episode[row], (strategy, row, source)
        if strategy == "future":
            assert step[source] >= step[row]
        if strategy == "final":
            last = max(j for j in range(len(hand)) if hand[j] == hand[row] and episode[j] == episode[row])
            assert source == last
    assert len({int(hand[r]) for r in rows}) == HANDS  # both hands were sampled, so the check saw both


def _off_axis(q1, g, dropped):
    """How far ``q1`` is off the goal's axis (z): the angle of the rotation still to do once its
    turn about z is taken out (its twist ``(w, 0, 0, z)`` normalized); 0 on a drop."""
    rest = quat_mul(g, quat_conj(q1))
    twist = torch.zeros_like(rest)
    twist[..., 0], twist[..., 3] = rest[..., 0], rest[..., 3]
    twist = twist / twist.norm(dim=-1, keepdim=True)
    swing = quat_mul(rest, quat_conj(twist))
    return torch.where(dropped, 0.0, 2 * torch.acos(swing[..., 0].abs().clamp(max=1.0)))


def _by_hand(relabel, td, off_axis_weight=WEIGHTS["off_axis"]):
    """The rotate reward of each row for the row's goal, from the formulas of docs/tasks.md: the
    stored goal-free terms at their weights, plus the goal terms computed here."""
    q0, q1, g = td[keys.OBJECT_POSE][..., 3:], td["next", keys.OBJECT_POSE][..., 3:], td[keys.GOAL_QUAT]
    dropped = td["next", keys.DROPPED].squeeze(-1)
    to_goal = quat_angle(q1, g)
    goal = ((to_goal < math.pi / 12) & ~dropped).float()
    progress = quat_angle(q0, g) - to_goal
    turn = twist_angle(quat_mul(q1, quat_conj(q0)), "z") / 0.04
    toward = torch.sign(twist_angle(quat_mul(g, quat_conj(q0)), "z"))
    turn_rate = (toward * turn).clamp(-1.0, 1.0)
    rest = sum(WEIGHTS[k] * td.get(("next", *keys.reward_term(k))).squeeze(-1) for k in ("spin", "drop"))
    return rest + 20.0 * goal + 3.0 * progress + 0.5 * turn_rate + off_axis_weight * _off_axis(q1, g, dropped)


def test_relabelled_rewards_are_the_tasks_reward_for_the_new_goal_and_the_rest_keep_theirs():
    env = _env()
    rb, relabel = _buffer(env, ratio=0.5)
    flat, *_ = _fill(rb, relabel, _batch(env))
    # the stored rewards are the env's, and the formulas reproduce them for the goal the env held
    torch.testing.assert_close(_by_hand(relabel, flat), flat["next", keys.REWARD].squeeze(-1), atol=1e-4, rtol=1e-4)
    torch.manual_seed(1)
    sample, info = rb.sample(return_info=True)
    n = 256
    torch.testing.assert_close(sample["next", keys.REWARD][:n].squeeze(-1), _by_hand(relabel, sample[:n]), atol=1e-4, rtol=1e-4)
    stored = flat["next", keys.REWARD][info["index"][n:]]
    torch.testing.assert_close(sample["next", keys.REWARD][n:], stored)
    assert sample.get(("next", *keys.reward_term("goal")))[:n].sum() == 0  # the stored terms stay the env's ...
    assert (_by_hand(relabel, sample[:n]) > 15).any()  # ... while some relabelled goals were reached at once
    assert (_off_axis(sample["next", keys.OBJECT_POSE][:n, 3:], sample[keys.GOAL_QUAT][:n], sample["next", keys.DROPPED][:n, 0])
            > 0.01).any()  # and off_axis counted in them


def test_a_weight_changed_by_a_schedule_after_storing_relabels_at_the_weight_the_step_was_paid_at():
    """The stored reward holds ``off_axis`` at the weight of its time: a schedule that moves the
    weight before the row is sampled must not make the relabelled reward mix the two."""
    env = _env()
    rb, relabel = _buffer(env, ratio=1.0)
    _fill(rb, relabel, _batch(env))
    relabel.task.weights["off_axis"] = -7.0  # as TaskSchedule's ramp would set it, after the batch was stored
    torch.manual_seed(2)
    sample = rb.sample()
    torch.testing.assert_close(sample["next", keys.REWARD].squeeze(-1), _by_hand(relabel, sample), atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("goal_obs", ["absolute", "relative", "both"])
def test_the_state_carries_the_relabelled_goal_at_t_and_t_plus_1(goal_obs):
    env = _env(goal_obs=goal_obs)
    rb, relabel = _buffer(env)
    flat, *_ = _fill(rb, relabel, _batch(env))
    sample, info = rb.sample(return_info=True)
    offset, slices = 0, {}
    for name, width in state_layout_of(env):
        slices[name] = slice(offset, offset + width)
        offset += width
    for prefix in ((), ("next",)):
        entries = relabel.goal_entries(sample[(*prefix, keys.OBJECT_POSE)][..., 3:], sample[(*prefix, keys.GOAL_QUAT)])
        state = sample[(*prefix, keys.STATE)]
        stored = flat[(*prefix, keys.STATE)][info["index"]]
        for name, where in slices.items():
            if name in entries:
                torch.testing.assert_close(state[..., where], entries[name])
                assert not torch.equal(state[..., where], stored[..., where])
            else:
                torch.testing.assert_close(state[..., where], stored[..., where])


def test_a_full_buffer_samples_after_a_multi_item_write():
    env = _env()
    rb, relabel = _buffer(env, size=2 * HANDS * T)
    for _ in range(3):  # the third write wraps: torchrl's own buffer raises at the next sample
        _fill(rb, relabel, _batch(env))
        rb.sample()
    plain = HERReplayBuffer(lambda td: td["next", "reward"], storage=LazyTensorStorage(4), batch_size=2,
                            goal_key="g", achieved_goal_key="a")
    row = TensorDict({"g": torch.zeros(2), "a": torch.zeros(2), ("next", "done"): torch.zeros(1, dtype=torch.bool),
                      ("next", "reward"): torch.zeros(1)}, [])
    for _ in range(2):
        plain.extend(torch.stack([row, row]))
    plain.sample()  # full now
    plain.extend(torch.stack([row, row]))
    try:
        plain.sample()
    except RuntimeError:
        return
    pytest.fail("torchrl's HERReplayBuffer samples a full buffer now: HandHERReplayBuffer's cache key can go (docs/algorithms.md)")


@pytest.mark.parametrize(("overrides", "match"), [
    (["algo=ppo", "+algo.her=future"], "needs a replay buffer"),
    (["algo=sac", "algo.her=future", "task=lift"], r"'lift' task has no goal to relabel.*\(task=rotate\)"),
    (["algo=sac", "algo.her=future", "task=rotate"], "key_orientation=0"),
    (["algo=sac", "algo.her=future", "task=rotate", "task.options.weights.key_orientation=0", "fm=on"], "fm=on"),
])
def test_her_where_it_cannot_work_says_why(overrides, match):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["run_dir=/tmp/unused", "env.num_envs=2", "algo.compile=false", *overrides])
    actor, critic = policy_keys(cfg)
    with pytest.raises(UserError, match=match):
        make_agent(cfg, env_from_cfg(cfg, seed=0), actor, critic)


def test_a_bad_strategy_is_refused():
    with pytest.raises(UserError, match="algo.her='later'"):
        HandHERReplayBuffer(GoalRelabel(_env()), size=64, batch_size=8, strategy="later")


def test_recipes_train_relabels_rotate_goals_and_resumes(tmp_path):
    """As a user runs it: SAC with HER on rotate, the goal-free terms of the relabelled reward kept."""
    run = ["task=rotate", "algo=sac", "algo.her=future", "task.options.weights.key_orientation=0", "debug=smoke",
           "algo.utd_ratio=0.02", "algo.batch_size=64", "algo.init_random_frames=1024", "algo.buffer_size=4096",
           "total_frames=2048", "eval_episodes=2", "logger=none", "task.options.max_steps=50"]
    train_here(tmp_path, *run)
    out = train_here(tmp_path, *run, "total_frames=3072", "resume=true")
    assert "empty replay buffer" not in out.stderr
    assert (tmp_path / "eval.json").is_file()
