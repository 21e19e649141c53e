"""RewardTerm: a reward term of the user's own, appended after a task."""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from torchhand import keys


class RewardTerm(Transform):
    """Policy sees ``reward + weight * fn(next)`` and the unweighted ``reward_terms/<name>``; env
    receives nothing (observation-side only).

    ``fn`` gets the step's output tensordict (``next``: the observations after the step, the task's
    ``reward`` and ``reward_terms``) and returns the term, batched: shape ``[*batch, 1]``. At reset
    the term is 0, so every step and reset carries it (as TorchRL's ``check_env_specs`` and
    collectors require). Training logs it as ``reward/<name>``, like the task's own terms. Append it
    after the task (``make_env(..., extra_rewards=[...])`` does).

    Args:
        name: the term's name (a key under ``reward_terms``; not one of the task's).
        fn: ``next_tensordict -> Tensor [*batch, 1]``.
        weight: multiplies the term in the reward.

    Examples:
        >>> from torchhand import make_env, keys
        >>> spin = RewardTerm("spin", lambda td: td[keys.OBJECT_VEL][..., 3:].norm(dim=-1, keepdim=True), weight=-0.05)
        >>> env = make_env("lift", "cube", extra_rewards=[spin], seed=0)
        >>> td = env.rollout(5)
        >>> sorted(td["next", "reward_terms"].keys())
        ['drop', 'height', 'palm', 'spin']
    """

    def __init__(self, name: str, fn: Callable[[TensorDictBase], torch.Tensor], weight: float = 1.0):
        if not isinstance(name, str) or not name or "/" in name:
            raise ValueError(f"RewardTerm name={name!r}: give a non-empty name without '/' (it becomes reward_terms/<name>)")
        if not callable(fn):
            raise TypeError(f"RewardTerm {name!r}: fn must be a callable next_tensordict -> Tensor [*batch, 1]; got {fn!r}")
        super().__init__(in_keys=[], out_keys=[keys.reward_term(name)])
        self.name, self.fn, self.weight = name, fn, float(weight)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        reward = next_tensordict.get(keys.REWARD)
        value = torch.as_tensor(self.fn(next_tensordict), device=reward.device)
        if value.shape != reward.shape:
            raise ValueError(
                f"RewardTerm {self.name!r}: fn returned shape {tuple(value.shape)}; the reward is {tuple(reward.shape)} "
                f"([*batch, 1]): keep the last dimension (e.g. .norm(dim=-1, keepdim=True))"
            )
        value = value.to(reward.dtype)
        next_tensordict.set(keys.reward_term(self.name), value)
        next_tensordict.set(keys.REWARD, reward + self.weight * value)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        shape = (*tensordict_reset.batch_size, 1)
        tensordict_reset.set(keys.reward_term(self.name), torch.zeros(shape, device=tensordict_reset.device))
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = observation_spec.shape, observation_spec.device
        if keys.REWARD_TERMS not in observation_spec.keys():
            observation_spec[keys.REWARD_TERMS] = Composite(shape=shape, device=device)
        if self.name in observation_spec[keys.REWARD_TERMS].keys():
            raise ValueError(f"RewardTerm {self.name!r}: the env already has a reward term of that name; choose another")
        observation_spec[keys.reward_term(self.name)] = Unbounded(shape=(*shape, 1), device=device)
        return observation_spec

    def extra_repr(self) -> str:
        return f"name={self.name!r}, weight={self.weight}"
