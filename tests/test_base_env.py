"""make_base_env: named observations, specs, options, seeding, the drop threshold."""

import math

import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchhand import keys
from torchhand.envs import hand_model, make_base_env
from torchhand.envs.constants import BACKENDS
from torchhand.envs.gym_backend import gym_id
from torchhand.geometry import quat_angle

from conftest import ALL_OBJECTS, ALL_TOUCH

#: the MuJoCo C backends; the optional warp backend has its own (slow) tests: tests/test_warp_backend.py
C_BACKENDS = tuple(b for b in BACKENDS if b != "warp")

WIDTHS = {
    keys.TOUCH: 92,
    keys.OBJECT_POSE: 7,
    keys.OBJECT_VEL: 6,
    keys.JOINT_POS: 24,
    keys.JOINT_VEL: 24,
    keys.ACTUATOR_POS: 20,
    keys.REST_CTRL: 20,
}


def mj(env):
    """The gymnasium-robotics env under a gym-backend torchhand env."""
    return env.base_env._env.unwrapped


@pytest.mark.parametrize("backend", C_BACKENDS)
@pytest.mark.parametrize("touch", ALL_TOUCH)
@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_specs_and_keys(object, touch, backend):
    env = make_base_env(object, touch=touch, seed=0, backend=backend)
    check_env_specs(env)
    td = env.rollout(5)
    for key, width in WIDTHS.items():
        assert td[key].shape == (5, width)
        assert td[key].dtype == torch.float32
        assert torch.isfinite(td["next", key]).all()
    assert env.action_spec.shape == (20,)
    assert (env.action_spec.space.low == -1).all() and (env.action_spec.space.high == 1).all()
    assert (td["next", keys.REWARD] == 0).all()  # rewards come from tasks


def test_backed_by_gymnasium_robotics_ids():
    assert gym_id("cube", "continuous") == "HandManipulateBlock_ContinuousTouchSensors-v1"
    assert gym_id("pen", "boolean") == "HandManipulatePen_BooleanTouchSensors-v1"
    assert gym_id("egg", "log") == "HandManipulateEgg_ContinuousTouchSensors-v1"


def test_observations_match_mujoco_state():
    env = make_base_env("egg", backend="gym", seed=1, randomize_orientation=True)
    td = env.rollout(3)["next"][-1]
    u = mj(env)
    hand = env.hand
    np.testing.assert_allclose(td[keys.OBJECT_POSE].numpy(), u.data.qpos[hand.object_qpos_adr], atol=1e-6)
    np.testing.assert_allclose(td[keys.OBJECT_VEL].numpy(), u.data.qvel[hand.object_dof_adr], atol=1e-5)
    np.testing.assert_allclose(td[keys.JOINT_POS].numpy(), u.data.qpos[hand.hand_qpos_adr], atol=1e-6)
    np.testing.assert_allclose(td[keys.TOUCH].numpy(), u.data.sensordata[hand.touch_adr], rtol=1e-6, atol=1e-6)
    angles = u.data.qpos[hand.hand_qpos_adr][hand.actuator_joint]
    np.testing.assert_allclose(td[keys.ACTUATOR_POS].numpy(), hand.to_action_units(angles), atol=1e-5)


def test_action_is_absolute_target():
    env = make_base_env("cube", backend="gym", seed=0)
    td = env.reset()
    action = torch.linspace(-1, 1, 20)
    td["action"] = action
    env.step(td)
    u = mj(env)
    np.testing.assert_allclose(u.data.ctrl, env.hand.to_angles(action.numpy()), atol=1e-6)


@pytest.mark.parametrize("touch", ["boolean", "log"])
def test_touch_modes(touch):
    cont = make_base_env("cube", seed=0).rollout(10, policy=lambda td: td.set("action", torch.ones(20)))
    other = make_base_env("cube", seed=0, touch=touch).rollout(10, policy=lambda td: td.set("action", torch.ones(20)))
    raw = cont["next", keys.TOUCH]
    assert (raw > 0).any()
    expected = (raw > 0).float() if touch == "boolean" else torch.log1p(raw)
    torch.testing.assert_close(other["next", keys.TOUCH], expected, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("backend", ["native", "gym"])
def test_boolean_touch_at_a_threshold_is_the_reading_above_it(backend):
    """``touch_threshold``: a boolean sensor reads 1 above the threshold, not above 0; taken at the
    median of the positive readings, so that it turns about half of the contacts off."""
    push = lambda td: td.set("action", torch.ones(20))  # noqa: E731
    raw = make_base_env("cube", seed=0, backend=backend).rollout(10, policy=push)["next", keys.TOUCH]
    threshold = float(raw[raw > 0].median())
    got = make_base_env("cube", seed=0, backend=backend, touch="boolean", touch_threshold=threshold).rollout(10, policy=push)
    expected = (raw > threshold).float()
    assert 0 < expected.sum() < (raw > 0).sum()  # the threshold turned some contacts off, not all
    torch.testing.assert_close(got["next", keys.TOUCH], expected)


def test_a_touch_threshold_is_a_reading_for_boolean_touch_only():
    with pytest.raises(ValueError, match=r"touch_threshold=-0.1: a reading >= 0"):
        make_base_env("cube", touch="boolean", touch_threshold=-0.1)
    with pytest.raises(ValueError, match=r"touch_threshold=0.01 binarizes touch: use it with touch='boolean'"):
        make_base_env("cube", touch_threshold=0.01)


def test_unknown_names_list_the_choices():
    with pytest.raises(ValueError, match="unknown object 'ball'.*'cube', 'egg', 'pen'"):
        make_base_env("ball")
    with pytest.raises(ValueError, match="unknown touch mode 'sparse'.*'continuous'"):
        make_base_env("cube", touch="sparse")
    with pytest.raises(ValueError, match="unknown backend 'mjx'.*'native', 'gym'"):
        make_base_env("cube", backend="mjx")
    with pytest.raises(ValueError, match="max_steps=0"):
        make_base_env("cube", max_steps=0)
    with pytest.raises(ValueError, match="initial_wrist='left'"):
        make_base_env("cube", initial_wrist="left")


def _trajectory(seed, actions, backend="native", **options):
    env = make_base_env("pen", seed=seed, backend=backend, randomize_position=True, randomize_orientation=True, **options)
    td = env.reset()
    frames = [td.select(*WIDTHS)]
    for action in actions:
        td["action"] = action
        td = env.step(td)["next"]
        frames.append(td.select(*WIDTHS))
    frames.append(env.reset().select(*WIDTHS))  # the next episode's start too
    return torch.stack(frames)


@pytest.mark.parametrize("backend", C_BACKENDS)
def test_same_seed_same_trajectory_bit_for_bit(backend):
    actions = torch.rand(15, 20, generator=torch.Generator().manual_seed(0)) * 2 - 1
    a, b = _trajectory(3, actions, backend), _trajectory(3, actions, backend)
    for key in WIDTHS:
        assert torch.equal(a[key], b[key]), key
    c = _trajectory(4, actions, backend)
    assert not torch.equal(a[keys.OBJECT_POSE], c[keys.OBJECT_POSE])


def test_reset_randomization_follows_the_thesis():
    hand = hand_model("cube")
    fixed = [make_base_env("cube", seed=s).reset()[keys.OBJECT_POSE] for s in range(2)]
    assert torch.equal(fixed[0], fixed[1])  # no randomization: the same start every time
    env = make_base_env("cube", seed=0, randomize_orientation=True, randomize_position=True)
    starts = torch.stack([env.reset()[keys.OBJECT_POSE] for _ in range(8)])
    turns = quat_angle(starts[:, 3:], fixed[0][3:])
    assert (turns > 0.3).float().mean() > 0.5  # orientations spread over the sphere
    assert starts[:, 2].sub(hand.rest_height).abs().max() < hand.drop_threshold


def test_initial_wrist():
    hand = hand_model("cube")
    env = make_base_env("cube", seed=0, initial_wrist=(-0.3, 0.2))
    td = env.reset()
    angles = hand.to_angles(td[keys.REST_CTRL].numpy())[hand.wrist_index]
    np.testing.assert_allclose(angles, [-0.3, 0.2], atol=1e-5)
    joint = td[keys.JOINT_POS][torch.as_tensor(hand.actuator_joint[hand.wrist_index])]
    # The settle held it near there (kp = 5 position servos sag under the hand's weight).
    np.testing.assert_allclose(joint.numpy(), [-0.3, 0.2], atol=0.1)
    env = make_base_env("cube", seed=0, initial_wrist="random")
    draws = torch.stack([env.reset()[keys.REST_CTRL][:2] for _ in range(4)])
    assert draws.std(0).min() > 0.05 and draws.abs().max() <= 1


def test_episode_length():
    env = make_base_env("egg", seed=0, max_steps=7)
    td = env.rollout(20)
    assert td.shape == (7,) and td["next", keys.TRUNCATED][-1].item()


@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_rest_height_is_where_the_object_settles(object):
    hand = hand_model(object)
    td = make_base_env(object, seed=0).reset()
    assert abs(td[keys.OBJECT_POSE][2].item() - hand.rest_height) < 1e-4
    # The threshold is the object's bounding radius, read from the model.
    model = hand.model
    assert hand.drop_threshold == pytest.approx(model.geom_rbound[model.geom("object").id])
    assert hand.rest_height - hand.drop_threshold > 0  # above the floor: a drop is detectable


def push_off_the_hand(env):
    """Move the object 20 cm sideways from the palm, into the air."""
    u = mj(env)
    u.data.qpos[env.hand.object_qpos_adr[1]] -= 0.2
    mujoco.mj_forward(u.model, u.data)


def test_object_pushed_off_the_hand_falls_below_the_threshold():
    env = make_base_env("cube", backend="gym", seed=0, max_steps=50)
    td = env.reset()
    push_off_the_hand(env)
    heights = []
    for _ in range(25):
        td["action"] = torch.zeros(20)
        td = env.step(td)["next"]
        heights.append(td[keys.OBJECT_POSE][2].item())
    assert min(heights) < env.hand.rest_height - env.hand.drop_threshold
    assert all(math.isfinite(h) for h in heights)


def test_joint_helpers_read_mujoco_addresses_on_any_mujoco():
    """The corrected gymnasium-robotics helpers (torchhand.envs.gym_compat) give every joint of the
    model its own qpos/qvel entries, as MuJoCo's address tables say, whatever the MuJoCo version;
    and the gym env calls them (upstream's fail on MuJoCo >= 3.12)."""
    from torchhand.envs.gym_compat import JOINT_SAFE_UTILS as utils

    hand = hand_model("cube")
    model = hand.model
    data = mujoco.MjData(model)
    data.qpos[:] = np.arange(model.nq) / 10
    data.qvel[:] = -np.arange(model.nv) / 10
    widths = {mujoco.mjtJoint.mjJNT_FREE: (7, 6), mujoco.mjtJoint.mjJNT_HINGE: (1, 1), mujoco.mjtJoint.mjJNT_SLIDE: (1, 1)}
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        nq, nv = next(w for t, w in widths.items() if int(t) == int(model.jnt_type[j]))
        qa, va = model.jnt_qposadr[j], model.jnt_dofadr[j]
        np.testing.assert_array_equal(utils.get_joint_qpos(model, data, name), data.qpos[qa:qa + nq])
        np.testing.assert_array_equal(utils.get_joint_qvel(model, data, name), data.qvel[va:va + nv])
    pose = np.array([0.9, 0.8, 0.3, 0.0, 1.0, 0.0, 0.0])
    utils.set_joint_qpos(model, data, "object:joint", pose)
    utils.set_joint_qvel(model, data, "object:joint", np.ones(6))
    np.testing.assert_array_equal(data.qpos[hand.object_qpos_adr], pose)
    with pytest.raises(ValueError, match="incorrect shape object:joint"):
        utils.set_joint_qpos(model, data, "object:joint", np.zeros(3))
    with pytest.raises(ValueError, match="'robot0:nope' is not part of the model"):
        utils.get_joint_qpos(model, data, "robot0:nope")
    qpos, qvel = utils.robot_get_obs(model, data, [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)])
    assert qpos.shape == qvel.shape == (hand.n_joints,)
    env = make_base_env("cube", backend="gym", seed=0)
    assert env.base_env._env.unwrapped._utils is utils


@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_physics_options_are_the_ones_measured(object):
    """The solver options every measured number was taken with, as the assets compile them on
    MuJoCo 3.x and 4.x alike (pyproject.toml's mujoco comment): a MuJoCo release that changed one
    of these defaults would change every result, and fails here rather than in a learning margin.
    ``fricmix`` and ``solmix`` (4.1+) must be their defaults, 3.x's only rules (max, average)."""
    opt = hand_model(object).model.opt
    assert opt.timestep == 0.002
    assert opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert opt.jacobian == mujoco.mjtJacobian.mjJAC_AUTO
    assert (opt.iterations, opt.ls_iterations, opt.noslip_iterations) == (20, 50, 0)
    assert (opt.tolerance, opt.impratio, opt.ccd_iterations) == (1e-8, 1.0, 35)
    assert opt.disableflags == 0 and opt.enableflags == 0  # native CCD on, no noslip, warm start on
    assert getattr(opt, "fricmix", 0) == 0 and getattr(opt, "solmix", 0) == 0
