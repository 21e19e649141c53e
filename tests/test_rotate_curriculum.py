"""Rotate's curriculum pieces on hand-computed values: the goal range (``max_turn``), the pose
penalty, and the training schedule that ramps a weight or the goal range over the frames
(``task.train_options.schedule``), end to end through ``train``."""

import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from torchrl.envs.utils import step_mdp

from torchhand import keys, make_env
from torchhand.errors import UserError
from torchhand.geometry import quat_conj, quat_mul, twist_angle
from torchhand.training import train
from torchhand.training.hooks import Ramp, Step, TaskSchedule, parse_schedule
from torchhand.training.hooks.schedule import task_of

from conftest import ROOT


def _goal_turns(env, td):
    """The signed turn about z from the object's orientation to its goal, per hand."""
    quat = td[keys.OBJECT_POSE][..., 3:]
    return twist_angle(quat_mul(td[keys.GOAL_QUAT], quat_conj(quat)), "z")


def test_goals_turn_between_min_turn_and_max_turn_both_ways():
    env = make_env("rotate", "cube", num_envs=64, seed=0, max_turn=1.0)
    turns = _goal_turns(env, env.reset())
    assert turns.abs().min() >= math.pi / 6 - 1e-4 and turns.abs().max() <= 1.0 + 1e-4, turns
    assert (turns > 0).any() and (turns < 0).any()
    wide = _goal_turns(make_env("rotate", "cube", num_envs=64, seed=0), make_env("rotate", "cube", num_envs=64, seed=0).reset())
    assert wide.abs().max() > 2.0  # the thesis's range reaches past 1 rad (pi at most)


@pytest.mark.parametrize("bad", [0.3, 3.5])
def test_max_turn_outside_min_turn_to_pi_is_refused(bad):
    with pytest.raises(ValueError, match="max_turn"):
        make_env("rotate", "cube", max_turn=bad)


def test_pose_is_the_squared_joint_distance_from_the_episode_start_per_hand():
    env = make_env("rotate", "cube", num_envs=2, seed=0)
    td = env.reset()
    start = td[keys.JOINT_POS].clone()
    for _ in range(3):
        td = env.rand_step(td)
        nxt = td["next"]
        expect = (nxt[keys.JOINT_POS] - start).pow(2).sum(-1, keepdim=True)
        torch.testing.assert_close(nxt[keys.reward_term("pose")], expect)
        td = step_mdp(td)
    assert float(nxt[keys.reward_term("pose")].min()) > 0  # random actions move the joints
    # a partial reset restarts the reset hand's reference only
    td["_reset"] = torch.tensor([[True], [False]])
    td = env.reset(td)
    restarted = td[keys.JOINT_POS][0].clone()
    td = env.rand_step(td)
    nxt = td["next"]
    assert float(nxt[keys.reward_term("pose")][0]) == pytest.approx(float((nxt[keys.JOINT_POS][0] - restarted).pow(2).sum()), rel=1e-5)
    assert float(nxt[keys.reward_term("pose")][1]) == pytest.approx(float((nxt[keys.JOINT_POS][1] - start[1]).pow(2).sum()), rel=1e-5)


def test_a_weight_set_by_the_schedule_weights_the_next_steps_reward():
    env = make_env("rotate", "cube", num_envs=2, seed=0)
    td = env.rand_step(env.reset())
    TaskSchedule(env, {"weights.pose": Ramp(0.0, -2.0, frames=10)}, frames=10)
    nxt = env.rand_step(step_mdp(td))["next"]
    weights = task_of(env).weights
    expect = sum(w * nxt[keys.reward_term(name)] for name, w in weights.items())
    assert weights["pose"] == -2.0
    torch.testing.assert_close(nxt[keys.REWARD], expect)


def test_the_schedule_follows_the_frames_and_logs_its_values():
    env = make_env("rotate", "cube", seed=0)
    hook = TaskSchedule(env, parse_schedule({"max_turn": {"start": 1.0, "end": 3.0, "frames": 1000},
                                             "tolerance": {"start": 0.4, "end": 0.2, "frames": 2000, "begin": 1000}}))
    task = task_of(env)
    assert (task.max_turn, task.tolerance) == (1.0, 0.4)
    for frames, expect in [(500, (2.0, 0.4)), (1500, (3.0, 0.3)), (9000, (3.0, 0.2))]:
        step = Step(index=0, frames=frames, total=9000, batch=None, losses={}, collect_s=0.0, update_s=0.0)
        hook.after_update(step)
        assert (task.max_turn, task.tolerance) == pytest.approx(expect)
        assert (step.stats["schedule/max_turn"], step.stats["schedule/tolerance"]) == pytest.approx(expect)
    # resumed at 500 frames: where the schedule was, with nothing saved
    resumed = TaskSchedule(make_env("rotate", "cube", seed=0), {"max_turn": Ramp(1.0, 3.0, frames=1000)}, frames=500)
    assert resumed.task.max_turn == pytest.approx(2.0)


@pytest.mark.parametrize(("schedule", "match"), [
    ({"weights.speed": {"start": 0, "end": 1, "frames": 10}}, "weights.speed.*cannot be scheduled.*weights.tilt"),
    ({"max_turn": {"start": 0.2, "end": 3.0, "frames": 10}}, "max_turn.*min_turn"),  # the start is out of range
    ({"max_turn": {"start": 1.0, "end": 4.0, "frames": 10}}, "max_turn.*pi"),  # and the end
    ({"max_turn": {"start": 1.0, "end": 3.0}}, "give start, end and frames"),
    ({"max_turn": 1.0}, "give start, end and frames"),
    ({"max_turn": {"start": 1.0, "end": 3.0, "frames": 10, "begin": 20}}, "begin < frames"),
    ({"max_turn": {"start": "wide", "end": 3.0, "frames": 10}}, "could not convert"),
])
def test_a_bad_schedule_is_refused_before_training_with_what_to_write(schedule, match):
    with pytest.raises(UserError, match=match):
        TaskSchedule(make_env("rotate", "cube"), parse_schedule(schedule))


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("train", overrides=list(overrides))


def test_train_ramps_the_schedule_over_its_frames_and_evaluates_the_thesis_task(tmp_path):
    """As a user runs it: the schedule in the config, recipes.train's training; the training env's
    values are logged as they ramp, and the evaluation's env is the thesis's (max_turn pi)."""
    cfg = _compose("task=rotate", "debug=smoke", "total_frames=2048", "eval_episodes=1", f"run_dir={tmp_path}",
                   "task.options.max_steps=50", "env.num_envs=4",
                   "task.train_options.schedule={max_turn: {start: 0.8, end: 2.8, frames: 2048}, weights.tilt: {start: 0, end: -0.5, frames: 4096}}")
    train(cfg)
    acc = EventAccumulator(str(tmp_path))
    acc.Reload()
    turns = [(e.step, e.value) for e in acc.Scalars("schedule/max_turn")]
    tilt = [(e.step, e.value) for e in acc.Scalars("schedule/weights.tilt")]
    assert turns[-1] == (2048, pytest.approx(2.8)) and all(a[1] < b[1] for a, b in zip(turns, turns[1:])), turns
    assert len(turns) >= 2 and [s for s, _ in tilt] == [s for s, _ in turns]
    for (step, value), (_, weight) in zip(turns, tilt):
        assert value == pytest.approx(0.8 + 2.0 * step / 2048, abs=1e-4)
        assert weight == pytest.approx(-0.5 * step / 4096, abs=1e-4)


def test_a_schedule_with_worker_processes_is_refused(tmp_path):
    cfg = _compose("task=rotate", "debug=smoke", "total_frames=1024", f"run_dir={tmp_path}", "collector.num_workers=2",
                   "env.obs_norm=false", "task.train_options.schedule={max_turn: {start: 0.8, end: 2.8, frames: 1024}}")
    with pytest.raises(UserError, match="collector.num_workers=1"):
        train(cfg)
