"""AppliedAction: observe the action the base env actually received."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs import Transform

from torchhand import keys


class AppliedAction(Transform):
    """Policy sees ``applied_action``: the 20 absolute targets the base env received at this step;
    env receives its action unchanged.

    The policy's action goes through relative control, the synergy map and (for stabilize) the
    task's wrist targets before it reaches the physics, and TorchRL runs those inverse transforms on
    a copy of the tensordict, so the rollout never shows the final action. The forward model
    (thesis section 3.5) is trained on that final action (it is the same 20-D quantity whatever
    synergy or control mode collected the data), so this transform, placed right above the base
    env, remembers what it passed down and writes it into the step's output. At reset it reports
    ``rest_ctrl``, the control the hand settled under.

    Examples:
        >>> from torchhand.envs import make_base_env
        >>> env = make_base_env("cube", seed=0)
        >>> _ = env.append_transform(AppliedAction())
        >>> td = env.reset()
        >>> td["action"] = env.action_spec.rand()
        >>> bool((env.step(td)["next", "applied_action"] == td["action"]).all())
        True
    """

    def __init__(self, out_key: str = keys.APPLIED_ACTION):
        super().__init__(in_keys=[], out_keys=[out_key], in_keys_inv=[keys.ACTION], out_keys_inv=[keys.ACTION])
        self.out_key = out_key
        self._sent: torch.Tensor | None = None

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # _step follows this call for the same step in the same process: keeping it here is safe.
        self._sent = tensordict.get(keys.ACTION)
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        sent = self._sent if self._sent is not None else tensordict.get(keys.ACTION)
        next_tensordict.set(self.out_key, sent.detach().clone().expand(*next_tensordict.batch_size, sent.shape[-1]))
        self._sent = None
        return next_tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # outside an env (a replay buffer's sample, after its extend ran the inverse): the stored
        # step already carries applied_action
        return tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        rest = tensordict_reset.get(keys.REST_CTRL, None)
        if rest is None:
            rest = torch.zeros(*tensordict_reset.batch_size, self._width(), device=tensordict_reset.device)
        tensordict_reset.set(self.out_key, rest.clone())
        return tensordict_reset

    def _width(self) -> int:
        return int(self.parent.full_action_spec[keys.ACTION].shape[-1])

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        action = self.parent.full_action_spec[keys.ACTION]
        observation_spec[self.out_key] = Bounded(
            action.space.low.clone(), action.space.high.clone(), shape=action.shape, dtype=action.dtype, device=action.device
        )
        return observation_spec
