"""DeltaActionClip: relative control (thesis section 3.4), implemented in the transform.

gymnasium-robotics' own ``relative_control=True`` calls a mujoco-py API and fails with the official
bindings; it would also only know the 20-D actuator space, not synergy coordinates.
"""

from __future__ import annotations

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs import Transform

from torchhand import keys
from torchhand.envs.base import reset_mask


class DeltaActionClip(Transform):
    """Policy sees a delta action in [-1, 1]; env receives absolute targets.

    The transform keeps the current targets (observed as ``ctrl_target``), adds
    ``max_delta * a * half_range`` per entry, clips to the bounds of the action the inner env
    expects and sends those absolute targets. Over the base env, entries are actuators and the
    bounds their control ranges (in action units [-1, 1]); over a
    :class:`~torchhand.transforms.SynergyProjection` they are synergy coordinates. Consecutive
    targets never differ by more than ``max_delta * half_range``.

    At reset the targets restart from where the hand is: ``position_key`` (default:
    ``synergy_pos`` when the inner env observes it, else ``actuator_pos``), clipped to the bounds.
    ``ctrl_target`` is part of the env's state, so partial resets of batched envs keep the targets
    of the envs that go on.

    Args:
        max_delta: largest step per env step, as a fraction of each half range (thesis: 0.1).
        position_key: observation the targets restart from at reset.
        target_key: where the targets are kept.

    Examples:
        >>> from torchhand.envs import make_base_env
        >>> env = make_base_env("cube", seed=0)
        >>> _ = env.append_transform(DeltaActionClip(0.1))
        >>> td = env.reset()
        >>> td["action"] = env.action_spec.one()  # push every actuator up
        >>> step = env.step(td)["next"]
        >>> bool(((step["ctrl_target"] - td["ctrl_target"]).abs() <= 0.1 + 1e-6).all())
        True
    """

    def __init__(
        self,
        max_delta: float = 0.1,
        *,
        position_key: NestedKey | None = None,
        target_key: NestedKey = keys.CTRL_TARGET,
    ):
        if not 0 < max_delta <= 2:
            raise ValueError(f"max_delta={max_delta} must be in (0, 2] (a fraction of each half range; thesis: 0.1)")
        super().__init__(in_keys=[], out_keys=[target_key], in_keys_inv=[keys.ACTION], out_keys_inv=[keys.ACTION])
        self.max_delta = float(max_delta)
        self.position_key = position_key
        self.target_key = target_key
        self._bounds = None

    # The bounds of the action the inner env expects, read from its spec (never assumed) and
    # cached: building ``self.parent`` is far too slow for every step.
    def _inner_bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        if self._bounds is None:
            self._set_bounds(self.parent.full_action_spec[keys.ACTION])
        return self._bounds

    def _set_bounds(self, spec) -> None:
        if not isinstance(spec, Bounded):
            raise TypeError(f"DeltaActionClip needs a bounded action below it; got {type(spec).__name__}")
        self._bounds = (spec.space.low.clone(), spec.space.high.clone())

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        low, high = self._inner_bounds()
        half = (high - low) / 2
        action = tensordict.get(keys.ACTION)
        target = tensordict.get(self.target_key)
        new = torch.minimum(torch.maximum(target + self.max_delta * action.clamp(-1, 1) * half, low), high)
        tensordict.set(keys.ACTION, new)
        # Overwrites the target in the env-side copy only; _step reads it back from there.
        tensordict.set(self.target_key, new)
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict.set(self.target_key, tensordict.get(self.target_key).clone())
        return next_tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # outside an env (a replay buffer's sample, after its extend ran the inverse): the targets
        # are state the stored step already carries, there is nothing to recompute
        return tensordict

    def _position_key(self, tensordict: TensorDictBase) -> NestedKey:
        if self.position_key is not None:
            return self.position_key
        return keys.SYNERGY_POS if keys.SYNERGY_POS in tensordict.keys() else keys.ACTUATOR_POS

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        low, high = self._inner_bounds()
        key = self._position_key(tensordict_reset)
        position = tensordict_reset.get(key)
        if position.shape[-1] != low.shape[-1]:
            raise ValueError(
                f"DeltaActionClip: {key!r} has {position.shape[-1]} entries but the action below it has "
                f"{low.shape[-1]}; pass position_key= the observation in the action's coordinates"
            )
        start = torch.minimum(torch.maximum(position, low), high)
        previous = None if tensordict is None else tensordict.get(self.target_key, None)
        if previous is not None:
            mask = reset_mask(tensordict, tensordict_reset.batch_size, position.device).unsqueeze(-1)
            start = torch.where(mask, start, previous)
        tensordict_reset.set(self.target_key, start)
        return tensordict_reset

    def _target_spec(self, action_spec: Bounded) -> Bounded:
        return Bounded(
            action_spec.space.low.clone(), action_spec.space.high.clone(), shape=action_spec.shape,
            dtype=action_spec.dtype, device=action_spec.device,
        )

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        input_spec = input_spec.clone()
        inner = input_spec["full_action_spec", keys.ACTION]
        self._set_bounds(inner)
        input_spec["full_state_spec"][self.target_key] = self._target_spec(inner)
        input_spec["full_action_spec", keys.ACTION] = Bounded(
            -1.0, 1.0, shape=inner.shape, dtype=inner.dtype, device=inner.device
        )
        return input_spec

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec[self.target_key] = self._target_spec(self.parent.full_action_spec[keys.ACTION])
        return observation_spec

    def extra_repr(self) -> str:
        return f"max_delta={self.max_delta}"
