"""The ``"gym"`` backend: gymnasium-robotics ``HandManipulate*TouchSensors-v1`` through TorchRL.

The gymnasium-robotics env class is used as registered (same kwargs as its id), with one change:
its ``_reset_sim`` is replaced by :func:`torchhand.envs.reset.reset_sim`, because the thesis's
initial-pose randomization and wrist option differ from what gymnasium-robotics draws; and its
MuJoCo helpers are the corrected ones of :mod:`torchhand.envs.gym_compat` (MuJoCo >= 3.12). TorchRL's
``GymWrapper`` turns it into an ``EnvBase`` and :class:`HandObservation` splits its 153-D vector
into named float32 keys.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import mujoco
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, GymWrapper, Transform

from torchhand import keys
from torchhand.envs.constants import OBJECTS, TOUCH_MODES
from torchhand.envs.gym_compat import JOINT_SAFE_UTILS
from torchhand.envs.model import MAX_SPEED, HandModel, check_finite_action, import_gymnasium_robotics
from torchhand.envs.reset import ResetOptions, reset_sim

import_gymnasium_robotics()

REST_CTRL_OBS = "rest_ctrl"  # extra entries of the gym observation dict
SIM_RESET_OBS = "sim_reset"


def gym_id(object: str, touch: str) -> str:
    """The gymnasium-robotics id behind ``object`` and ``touch``.

    Examples:
        >>> gym_id("egg", "boolean")
        'HandManipulateEgg_BooleanTouchSensors-v1'
    """
    return f"HandManipulate{OBJECTS[object]}_{TOUCH_MODES[touch][0]}-v1"


class _ThesisReset:
    """Mixin over a gymnasium-robotics hand class: torchhand's reset, the rest control observed, and
    the solver warm start of each step as in the native backend."""

    def __init__(self, *, torchhand_object: str, reset_options: ResetOptions, **kwargs):
        self._reset_options = reset_options
        self._rest_units = None
        super().__init__(**kwargs)
        self.hand = HandModel.from_model(torchhand_object, self.model)
        self._rest_units = np.zeros(self.hand.nu)
        obs_spaces = dict(self.observation_space.spaces)
        obs_spaces[REST_CTRL_OBS] = spaces.Box(-np.inf, np.inf, shape=(self.hand.nu,), dtype="float64")
        obs_spaces[SIM_RESET_OBS] = spaces.Box(0.0, 1.0, shape=(1,), dtype="float64")
        self.observation_space = spaces.Dict(obs_spaces)

    def _initialize_simulation(self):
        # gymnasium-robotics' joint helpers fail on MuJoCo >= 3.12: use the corrected ones (gym_compat).
        self._utils = JOINT_SAFE_UTILS
        super()._initialize_simulation()

    def _reset_sim(self):
        ok, ctrl = reset_sim(self.hand, self.data, self.initial_qpos, self._reset_options, self.np_random)
        self._rest_units = self.hand.to_action_units(ctrl)
        return ok

    def _mujoco_step(self, action):
        # Each env step's constraint solve starts from a zero warm start, as one call of MuJoCo's
        # batched rollout (the native backend) does. Stock gymnasium-robotics carries the warm start
        # over; that differs at the solver's tolerance (~1e-13 per step), which chaotic contact grows
        # to ~1e-4 within 100 steps. With this the two backends are bit-identical.
        self.data.qacc_warmstart[:] = 0.0
        started_at = self.data.time
        super()._mujoco_step(action)
        # As the native backend: an unstable step (NaN/Inf, runaway speed, or MuJoCo's own reset of
        # the data on a bad state, which sets its clock back) restarts the hand, reported as sim_reset.
        state = np.concatenate([self.data.qpos, self.data.qvel, self.data.qacc, self.data.sensordata])
        self._sim_reset = bool(
            not np.isfinite(state).all() or np.abs(self.data.qvel).max() > MAX_SPEED
            or self.data.time < started_at + 0.5 * self.n_substeps * self.model.opt.timestep
        )
        if self._sim_reset:
            self._reset_sim()
            mujoco.mj_forward(self.model, self.data)

    def _get_obs(self):
        obs = super()._get_obs()
        rest = self._rest_units if self._rest_units is not None else np.zeros(self.model.nu)
        obs[REST_CTRL_OBS] = rest.copy()
        obs[SIM_RESET_OBS] = np.array([float(getattr(self, "_sim_reset", False))])
        self._sim_reset = False
        return obs


@functools.cache
def _env_class(object: str):
    base = gym.spec(gym_id(object, "continuous")).entry_point
    if isinstance(base, str):
        module, name = base.split(":")
        base = getattr(__import__(module, fromlist=[name]), name)
    return type(f"Torchhand{base.__name__}", (_ThesisReset, base), {})


class HandObservation(Transform):
    """Policy sees the named observations; env receives nothing (observation-only transform).

    Splits gymnasium-robotics' ``observation`` vector ``[qpos 24, qvel 24, object qvel 6,
    object qpos 7, touch 92]`` into :data:`~torchhand.keys.JOINT_POS`, ``JOINT_VEL``,
    ``OBJECT_VEL``, ``OBJECT_POSE``, ``TOUCH``, adds ``ACTUATOR_POS`` (the actuated joints in
    action units) and ``REST_CTRL``, casts to float32 and drops the goal entries, which play no
    role in torchhand's tasks.
    """

    RAW = ("observation", "achieved_goal", "desired_goal", REST_CTRL_OBS, SIM_RESET_OBS)

    def __init__(self, hand: HandModel, touch_threshold: float | None = None):
        super().__init__(in_keys=["observation", REST_CTRL_OBS, SIM_RESET_OBS], out_keys=[*hand.observation_widths, keys.SIM_RESET])
        self.hand = hand
        # gymnasium-robotics' boolean touch is ``reading > 0``; another threshold is applied here to
        # the continuous env's readings (make_base_env builds that env for it)
        self.touch_threshold = touch_threshold
        self.register_buffer("_act_joint", torch.as_tensor(hand.actuator_joint))
        # float64, as the physics: both backends compute actuator_pos identically, then cast.
        self.register_buffer("_center", torch.as_tensor(hand.ctrl_center, dtype=torch.float64))
        self.register_buffer("_half", torch.as_tensor(hand.ctrl_half_range, dtype=torch.float64))

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # Checked before gymnasium-robotics clips the action (which would turn an Inf into the
        # bound): both backends refuse what the native one refuses.
        check_finite_action(tensordict.get(keys.ACTION).detach().cpu().numpy())
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        obs = next_tensordict.get("observation").to(torch.float64)
        widths = self.hand.observation_widths
        sizes = [widths[k] for k in (keys.JOINT_POS, keys.JOINT_VEL, keys.OBJECT_VEL, keys.OBJECT_POSE, keys.TOUCH)]
        jpos, jvel, ovel, opose, touch = obs.split(sizes, dim=-1)
        if self.touch_threshold is not None:
            touch = (touch > self.touch_threshold).to(touch.dtype)
        act_pos = (jpos[..., self._act_joint] - self._center) / self._half
        rest = next_tensordict.get(REST_CTRL_OBS)
        sim_reset = next_tensordict.get(SIM_RESET_OBS) > 0.5
        next_tensordict = next_tensordict.exclude(*self.RAW)
        next_tensordict.set(keys.SIM_RESET, sim_reset)
        if sim_reset.any():  # the episode ends, truncated: the hand was restarted under it
            for key in (keys.TRUNCATED, keys.DONE):
                if key in next_tensordict.keys():
                    next_tensordict.set(key, next_tensordict.get(key) | sim_reset)
        # gymnasium-robotics rewards reaching its goal marker, which plays no role here: the base
        # env's reward is zero and every reward comes from a task (torchhand.tasks).
        if keys.REWARD in next_tensordict.keys():
            next_tensordict.set(keys.REWARD, torch.zeros_like(next_tensordict.get(keys.REWARD)))
        named = {
            keys.JOINT_POS: jpos,
            keys.JOINT_VEL: jvel,
            keys.OBJECT_VEL: ovel,
            keys.OBJECT_POSE: opose,
            keys.TOUCH: touch,
            keys.ACTUATOR_POS: act_pos,
            keys.REST_CTRL: rest,
        }
        next_tensordict.update({k: v.to(torch.float32) for k, v in named.items()})
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        device = observation_spec.device
        for key in self.RAW:
            if key in observation_spec.keys():
                del observation_spec[key]
        for key, width in self.hand.observation_widths.items():
            observation_spec[key] = Unbounded(shape=(*shape, width), dtype=torch.float32, device=device)
        observation_spec[keys.SIM_RESET] = Categorical(2, (*shape, 1), dtype=torch.bool, device=device)
        return observation_spec


def make_gym_env(object: str, touch: str, reset_options: ResetOptions, device="cpu") -> tuple[EnvBase, HandModel]:
    """The wrapped gymnasium-robotics env (no transforms) and its :class:`HandModel`."""
    spec_kwargs = dict(gym.spec(gym_id(object, touch)).kwargs)
    spec_kwargs["touch_get_obs"] = TOUCH_MODES[touch][1]
    env = _env_class(object)(torchhand_object=object, reset_options=reset_options, **spec_kwargs)
    return GymWrapper(env, device=device), env.hand
