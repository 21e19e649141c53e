"""The goal-relative observation: the rotation still to do, on hand-computed values and in an env."""

import math

import pytest
import torch
from torchrl.envs import ParallelEnv, SerialEnv
from torchrl.envs.utils import check_env_specs

from torchhand import keys, make_env
from torchhand.geometry import quat_from_axis_angle, quat_mul, twist_angle
from torchhand.transforms import GoalRelative, goal_relative


def test_the_error_about_the_axis_is_the_signed_turn_left_to_do():
    """Object at 170 degrees about z, goal at -170: the short way is +20 degrees (through 180), not
    -340; the relative quaternion turns the object onto the goal."""
    obj = quat_from_axis_angle("z", torch.tensor(math.radians(170)))
    goal = quat_from_axis_angle("z", torch.tensor(math.radians(-170)))
    rel, err = goal_relative(obj, goal, "z")
    assert math.degrees(math.atan2(err[0], err[1])) == pytest.approx(20.0, abs=1e-4)
    turned = quat_mul(rel, obj)
    assert torch.allclose(turned * torch.sign(turned[0]), goal * torch.sign(goal[0]), atol=1e-6)
    assert rel[0] >= 0


def test_a_tilt_off_the_axis_is_no_error_about_it():
    """A goal tilted 40 degrees about x from the object has no twist about z (error angle 0); about
    x it is the whole 40 degrees, clockwise being negative."""
    obj = quat_from_axis_angle("z", torch.tensor(0.3))
    goal = quat_mul(quat_from_axis_angle("x", torch.tensor(math.radians(-40))), obj)
    _, err_z = goal_relative(obj, goal, "z")
    _, err_x = goal_relative(obj, goal, "x")
    assert err_z.tolist() == pytest.approx([0.0, 1.0], abs=1e-6)
    assert math.degrees(math.atan2(err_x[0], err_x[1])) == pytest.approx(-40.0, abs=1e-4)


def test_twist_angle_ignores_the_quaternions_sign():
    q = quat_from_axis_angle("z", torch.tensor([0.5, -2.5, 3.0]))
    assert torch.allclose(twist_angle(q, "z"), twist_angle(-q, "z"))
    assert twist_angle(q, "z").tolist() == pytest.approx([0.5, -2.5, 3.0], abs=1e-5)


def test_make_env_goal_obs_relative_puts_the_error_in_the_state():
    env = make_env("rotate", "cube", goal_obs="relative", num_envs=2, seed=0)
    td = env.rollout(3)
    state, layout = td["next", keys.STATE], env.transform
    assert state.shape[-1] == 245 + 4 + 2
    rel, err = goal_relative(td["next", keys.OBJECT_POSE][..., 3:], td["next", keys.GOAL_QUAT], "z")
    assert torch.allclose(state[..., -6:-2], rel) and torch.allclose(state[..., -2:], err)
    assert keys.GOAL_QUAT not in [k for t in layout if hasattr(t, "in_keys") and t.__class__.__name__ == "StateConcat"
                                  for k in t.in_keys]
    check_env_specs(env)
    assert make_env("rotate", "cube", goal_obs="both", seed=0).reset()[keys.STATE].shape[-1] == 245 + 4 + 4 + 2
    with pytest.raises(ValueError, match="unknown goal_obs 'sideways'"):
        make_env("rotate", "cube", goal_obs="sideways")


@pytest.mark.parametrize("batched", [SerialEnv, ParallelEnv])
def test_goal_relative_under_serial_and_parallel_envs(batched):
    """The transform holds no state: two workers give each hand's own relative goal."""
    env = batched(2, lambda: make_env("rotate", "cube", goal_obs="relative", seed=0))
    try:
        check_env_specs(env)
        td = env.rollout(2)
        rel, err = goal_relative(td["next", keys.OBJECT_POSE][..., 3:], td["next", keys.GOAL_QUAT], "z")
        assert torch.allclose(td["next", keys.GOAL_ERROR], err, atol=1e-6)
    finally:
        env.close()


def test_goal_relative_needs_a_goal():
    env = make_env("lift", "cube", seed=0)
    with pytest.raises(ValueError, match="observes no 'goal_quat'"):
        env.append_transform(GoalRelative("z"))
        env.observation_spec  # the spec is where the transform checks its input
