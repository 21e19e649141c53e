"""Test helpers: a physics-free env with the base env's keys that records what it received.

TorchRL's own mock envs (``torchrl.testing.mocking_classes``) do not carry the hand's named
observations, so transforms that read ``actuator_pos`` or ``rest_ctrl`` cannot run on them; this one
does, and it is fast and exact enough to pin what reaches the base env.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, Transform

from torchhand import keys
from torchhand.envs.model import HandModel, hand_model


class RecordingEnv(EnvBase):
    """Same keys and specs as ``make_base_env``'s output (less ``step_count``), no physics.

    The actuators track their targets exactly (``actuator_pos`` = the last action received), the
    object rests at the model's resting height, and touch is zero, unless a test sets entries of
    :attr:`overrides` (key -> tensor) to script the next observations. Every action the env
    receives is appended to :attr:`received`.

    Examples:
        >>> env = RecordingEnv(batch_size=(2,))
        >>> td = env.rand_step(env.reset())
        >>> len(env.received), env.received[0].shape
        (1, torch.Size([2, 20]))
    """

    def __init__(self, hand: HandModel | None = None, *, batch_size=(), rest_ctrl: torch.Tensor | None = None):
        super().__init__(batch_size=torch.Size(batch_size))
        self.hand = hand or hand_model("cube")
        h, shape = self.hand, self.batch_size
        nu = h.nu
        self.observation_spec = Composite(
            {k: Unbounded((*shape, w)) for k, w in h.observation_widths.items()}, shape=shape
        )
        self.observation_spec[keys.SIM_RESET] = Categorical(2, (*shape, 1), dtype=torch.bool)
        self.action_spec = Bounded(-1.0, 1.0, shape=(*shape, nu))
        self.reward_spec = Unbounded((*shape, 1))
        self.done_spec = Composite(
            {k: Categorical(2, (*shape, 1), dtype=torch.bool) for k in (keys.DONE, keys.TERMINATED, keys.TRUNCATED)},
            shape=shape,
        )
        self.rest_ctrl = torch.zeros(nu) if rest_ctrl is None else torch.as_tensor(rest_ctrl, dtype=torch.float32)
        self.received: list[torch.Tensor] = []
        self.overrides: dict[str, torch.Tensor] = {}
        self._position = torch.zeros((*shape, nu))

    def _observation(self) -> TensorDict:
        shape = self.batch_size
        pose = torch.zeros((*shape, 7))
        pose[..., 2] = self.hand.rest_height
        pose[..., 3] = 1.0
        jpos = torch.zeros((*shape, self.hand.n_joints))
        jpos[..., torch.as_tensor(self.hand.actuator_joint)] = torch.as_tensor(
            self.hand.to_angles(self._position.numpy()), dtype=torch.float32
        )
        obs = {
            keys.TOUCH: torch.zeros((*shape, self.hand.n_touch)),
            keys.OBJECT_POSE: pose,
            keys.OBJECT_VEL: torch.zeros((*shape, 6)),
            keys.JOINT_POS: jpos,
            keys.JOINT_VEL: torch.zeros((*shape, self.hand.n_joints)),
            keys.ACTUATOR_POS: self._position.clone(),
            keys.REST_CTRL: self.rest_ctrl.expand(*shape, -1).clone(),
        }
        for key, value in self.overrides.items():
            obs[key] = torch.as_tensor(value, dtype=torch.float32).expand_as(obs[key]).clone()
        obs[keys.SIM_RESET] = torch.zeros((*shape, 1), dtype=torch.bool)
        return TensorDict(obs, batch_size=shape)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        out = self._observation()
        for key in (keys.DONE, keys.TERMINATED, keys.TRUNCATED):
            out.set(key, torch.zeros((*self.batch_size, 1), dtype=torch.bool))
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(keys.ACTION).clone()
        self.received.append(action)
        self._position = action
        out = self._observation()
        out.set(keys.REWARD, torch.zeros((*self.batch_size, 1)))
        for key in (keys.DONE, keys.TERMINATED, keys.TRUNCATED):
            out.set(key, torch.zeros((*self.batch_size, 1), dtype=torch.bool))
        return out

    def _set_seed(self, seed: int | None) -> None:
        pass


class NaNReward(Transform):
    """Makes ``reward`` NaN from the ``after``-th step on (counted over calls, any batch): a
    diverging run to test the health guard with.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> env = TransformedEnv(RecordingEnv(), NaNReward(after=1))
        >>> env.rollout(2)["next", "reward"].isnan().flatten().tolist()
        [False, True]
    """

    def __init__(self, after: int = 0):
        super().__init__(in_keys=[], out_keys=[])
        self.after = int(after)
        self.steps = 0

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self.steps += 1
        if self.steps > self.after:
            next_tensordict.set(keys.REWARD, torch.full_like(next_tensordict.get(keys.REWARD), float("nan")))
        return next_tensordict
