"""Rotate's rate terms for rotation learning, on hand-computed values: finite differences of the
object's orientation over one 40 ms control step, clipped."""

import math

import pytest
import torch

from torchhand import keys, make_env
from torchhand.envs import hand_model
from torchhand.geometry import quat_from_axis_angle, quat_mul, twist_angle
from torchhand.tasks import RotateTask

DT = 0.04  # 20 substeps of the model's 2 ms


def _rates(task, before, after, goal, moved=False):
    out = task._rates(before, after, goal, torch.tensor([moved]))
    return {k: float(v) for k, v in out.items()}


def _z(angle):
    return quat_from_axis_angle("z", torch.tensor(angle))


@pytest.fixture(scope="module")
def task():
    return RotateTask(hand_model("cube"), axis="z", max_rate=1.0)


def test_the_control_step_is_20_substeps_of_the_model(task):
    assert task.dt == pytest.approx(DT)


def test_a_turn_toward_the_goal_pays_its_rate_and_away_costs_it(task):
    start = _z(0.3)
    turned = quat_mul(_z(0.02), start)  # 0.02 rad counter-clockwise in one step: 0.5 rad/s
    toward = _rates(task, start, turned, _z(1.3))
    away = _rates(task, start, turned, _z(-0.7))
    assert toward["turn_rate"] == pytest.approx(0.5, abs=1e-4) and away["turn_rate"] == pytest.approx(-0.5, abs=1e-4)
    assert toward["spin"] == pytest.approx(0.5, abs=1e-4) == away["spin"]  # the spin has no goal
    assert toward["tilt"] == pytest.approx(0.0, abs=2e-3)


def test_the_goal_side_is_the_short_way_round(task):
    """From 170 degrees, a goal at -170 lies 20 degrees counter-clockwise (through 180)."""
    start = _z(math.radians(170))
    turned = quat_mul(_z(0.02), start)
    assert _rates(task, start, turned, _z(math.radians(-170)))["turn_rate"] == pytest.approx(0.5, abs=1e-4)


def test_rates_are_clipped_and_zero_across_a_drop(task):
    start = _z(0.0)
    flung = quat_mul(_z(0.2), start)  # 5 rad/s
    assert _rates(task, start, flung, _z(1.0))["turn_rate"] == pytest.approx(1.0)
    assert _rates(task, start, quat_mul(_z(-0.2), start), _z(1.0))["spin"] == pytest.approx(-1.0)
    assert set(_rates(task, start, flung, _z(1.0), moved=True).values()) == {0.0}


def test_a_tilt_is_the_rotation_off_the_axis(task):
    start = _z(0.5)
    tilted = quat_mul(quat_from_axis_angle("x", torch.tensor(0.02)), start)
    rates = _rates(task, start, tilted, _z(1.5))
    assert rates["tilt"] == pytest.approx(0.5, abs=1e-3) and rates["turn_rate"] == pytest.approx(0.0, abs=1e-4)


def _off_axis(task, after, goal, moved=False):
    terms = task.goal_terms(after, after, goal, dropped=torch.tensor([False]), moved=torch.tensor([moved]))
    return float(terms["off_axis"])


def test_off_axis_is_the_tilt_between_the_object_and_its_goal_not_the_turn_about_the_axis(task):
    """A goal only turned about z from the object is 0 off the axis however far the turn; a goal
    tilted 10 degrees about x (or y) from it is 10 degrees off, with or without a turn about z on
    top; 0 where the object was moved (a drop, a physics restart)."""
    obj = quat_mul(quat_from_axis_angle("x", torch.tensor(0.3)), _z(0.4))  # any orientation
    assert _off_axis(task, obj, quat_mul(_z(2.5), obj)) == pytest.approx(0.0, abs=1e-3)
    tilt = math.radians(10)
    for axis in ("x", "y"):
        tilted = quat_mul(quat_from_axis_angle(axis, torch.tensor(tilt)), obj)
        assert _off_axis(task, obj, tilted) == pytest.approx(tilt, abs=1e-4)
        assert _off_axis(task, obj, quat_mul(_z(-1.2), tilted)) == pytest.approx(tilt, abs=1e-4)
    assert _off_axis(task, obj, quat_mul(quat_from_axis_angle("x", torch.tensor(tilt)), obj), moved=True) == 0.0
    # about x the roles swap: a turn about x is on the axis, a tilt about z is off it
    task_x = RotateTask(hand_model("cube"), axis="x")
    assert _off_axis(task_x, obj, quat_mul(quat_from_axis_angle("x", torch.tensor(2.0)), obj)) == pytest.approx(0.0, abs=1e-3)
    assert _off_axis(task_x, obj, quat_mul(_z(tilt), obj)) == pytest.approx(tilt, abs=1e-4)


def test_the_spin_direction_flips_the_spin():
    task = RotateTask(hand_model("cube"), axis="z", spin_direction=-1)
    start = _z(0.0)
    assert _rates(task, start, quat_mul(_z(0.02), start), _z(1.0))["spin"] == pytest.approx(-0.5, abs=1e-4)
    with pytest.raises(ValueError, match="spin_direction=2"):
        RotateTask(hand_model("cube"), spin_direction=2)
    with pytest.raises(ValueError, match="max_rate=0"):
        RotateTask(hand_model("cube"), max_rate=0)


def test_in_an_env_the_terms_follow_the_object_and_the_applied_targets():
    """On a batched env: ``turn_rate`` is the progress term over dt where neither is clipped (both
    measure the same turn; progress is the geodesic angle, the rate its twist about z, equal for a
    turn about z and close for small tilts), ``action_rate`` the squared change of the 20 targets
    the physics received, and the weights reach the reward."""
    weights = {"turn_rate": 1.0, "spin": 0.5, "tilt": -0.1, "off_axis": -0.2, "action_rate": -0.01}
    env = make_env("rotate", "cube", num_envs=4, seed=0, weights=weights)
    torch.manual_seed(0)  # the random actions come from torch's global generator: the same ones in any test order
    td = env.rollout(12)
    terms = td["next", keys.REWARD_TERMS]
    step_change = (td["next", keys.APPLIED_ACTION] - td[keys.APPLIED_ACTION]).pow(2).sum(-1, keepdim=True)
    assert torch.allclose(terms["action_rate"][:, 1:], step_change[:, 1:], atol=1e-6)
    reward = sum(w * terms[k] for k, w in {**env.transform[2].weights}.items())
    assert torch.allclose(td["next", keys.REWARD], reward, atol=1e-5)
    small = terms["turn_rate"].abs() < 0.9
    assert small.any()
    assert torch.allclose(terms["turn_rate"][small], (terms["progress"] / DT)[small], atol=0.1)


def _rotate_task(env):
    return next(t for t in env.transform if isinstance(t, RotateTask))


def _hold(env, steps):
    """``steps`` steps of the zero delta (the hand holds its pose), stepped by hand so that a done
    hand is not reset under the test."""
    td = env.reset()
    out = []
    for _ in range(steps):
        td = env.step(td.set(keys.ACTION, torch.zeros(env.action_spec.shape)))
        out.append(td["next"].select(keys.TRUNCATED, keys.TERMINATED, keys.DONE, keys.N_GOALS).clone())
        td = td["next"]
    return out


def test_the_goal_timeout_truncates_an_episode_without_a_goal():
    """Holding the cube still reaches no goal: the episode ends as truncated (the value bootstraps)
    at step ``goal_timeout``, never terminated, and not before."""
    env = make_env("rotate", "cube", seed=0, goal_timeout=6)
    steps = _hold(env, 6)
    assert [bool(s[keys.TRUNCATED]) for s in steps] == [False] * 5 + [True]
    assert not any(bool(s[keys.TERMINATED]) for s in steps) and bool(steps[-1][keys.DONE])


def test_a_reached_goal_restarts_the_timeout_clock():
    env = make_env("rotate", "cube", seed=0, goal_timeout=6)
    td = env.reset()
    # the goal is where the cube is: reached at once (the task's state travels in the tensordict)
    td[keys.TASK_STATE, "goal"] = td[keys.OBJECT_POSE][3:].clone()
    truncated, goals = [], []
    for _ in range(7):
        td = env.step(td.set(keys.ACTION, torch.zeros(env.action_spec.shape)))
        truncated.append(bool(td["next", keys.TRUNCATED]))
        goals.append(int(td["next", keys.N_GOALS]))
        td = td["next"]
    assert goals[0] == 1 and truncated == [False] * 6 + [True]  # 6 steps after the goal at step 1


def test_the_goal_timeout_clock_is_per_hand_and_restarts_only_for_the_reset_hands():
    env = make_env("rotate", "cube", seed=0, num_envs=2, goal_timeout=4)
    td = env.reset()
    zero = torch.zeros(env.action_spec.shape)
    for _ in range(3):
        td = env.step(td.set(keys.ACTION, zero))["next"]
    # reset hand 0 only, then two steps: hand 1 reaches 4 steps (truncated), hand 0 only 2
    td.set("_reset", torch.tensor([[True], [False]]))
    td = env.reset(td)
    for _ in range(1):
        td = env.step(td.set(keys.ACTION, zero))["next"]
    assert td[keys.TRUNCATED].squeeze(-1).tolist() == [False, True]


def test_the_goal_timeout_is_a_positive_step_count():
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="goal_timeout"):
            RotateTask(hand_model("cube"), goal_timeout=bad)
    assert RotateTask(hand_model("cube")).goal_timeout is None  # the thesis: no timeout


def test_train_options_reach_the_training_env_only():
    """``task.train_options`` (rotate's goal timeout) shape the MDP the policy trains on; every
    evaluation builds the thesis's task without them."""
    from hydra import compose, initialize_config_module

    from torchhand.training.envs import env_from_cfg

    with initialize_config_module("conf", version_base=None):
        cfg = compose("train", overrides=["task=rotate", "task.train_options.goal_timeout=3", "env.num_envs=2",
                                          "task.train_options.start_turn_axis=z"])
    train_env, eval_env = env_from_cfg(cfg, seed=0, training=True), env_from_cfg(cfg, seed=0)
    assert _rotate_task(train_env).goal_timeout == 3
    assert _rotate_task(eval_env).goal_timeout is None
    assert train_env.reset_options.start_turn_axis == "z" and eval_env.reset_options.start_turn_axis is None
    # the training env's hands start at other headings about z; the thesis's all start alike
    yaw = lambda env: twist_angle(env.reset()[keys.OBJECT_POSE][..., 3:], "z")  # noqa: E731
    turned, thesis = yaw(train_env), yaw(eval_env)
    assert (turned[0] - turned[1]).abs() > 0.05 and (thesis[0] - thesis[1]).abs() < 0.02
