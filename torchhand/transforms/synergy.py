"""SynergyProjection: the policy acts in k synergy coordinates, the env receives 20 targets."""

from __future__ import annotations

import warnings

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs import Transform

from torchhand import keys
from torchhand.envs.model import HandModel
from torchhand.synergies import Synergy, make_synergy
from torchhand.transforms.walk import transforms_of


class SynergyProjection(Transform):
    """Policy sees k synergy coordinates ``z`` in [-1, 1]; env receives the 20 absolute actuator
    targets ``clip(hold * rest_ctrl + matrix @ z + offset, -1, 1)`` (action units).

    It is an absolute map, so every target it produces lies on the synergy set: for ``"adhoc"``
    each input moves exactly its group of actuators, the coupled joints follow their input in
    joint angle, the held actuators stay at the episode's rest control, and no clip ever binds.
    For relative control put :class:`~torchhand.transforms.DeltaActionClip` outside it: the delta
    is then integrated in synergy space and projected here, so the couplings hold in absolute
    joint angle at every step, not only in increments.

    Forward, it observes ``synergy_pos``: the least-squares synergy coordinates of the current
    actuator positions (clipped to [-1, 1]), from which DeltaActionClip restarts at reset.

    Args:
        synergies: ``"adhoc"``, ``"human"``, ``"full18"``, ``"full20"``, a k x 20 matrix, or a
            :class:`~torchhand.synergies.Synergy`.
        num_synergies: how many components of ``"human"`` or a matrix to use.
        hand: the model whose control ranges define ``"adhoc"`` (default: the cube's hand).

    Examples:
        >>> from torchhand.envs import make_base_env
        >>> env = make_base_env("cube", seed=0)
        >>> _ = env.append_transform(SynergyProjection("adhoc"))
        >>> env.action_spec.shape, env.reset()["synergy_pos"].shape
        (torch.Size([7]), torch.Size([7]))
    """

    def __init__(
        self,
        synergies: str | torch.Tensor | Synergy = "adhoc",
        *,
        num_synergies: int | None = None,
        hand: HandModel | None = None,
    ):
        super().__init__(
            in_keys=[keys.ACTUATOR_POS], out_keys=[keys.SYNERGY_POS], in_keys_inv=[keys.ACTION], out_keys_inv=[keys.ACTION]
        )
        syn = synergies if isinstance(synergies, Synergy) else make_synergy(synergies, num_synergies=num_synergies, hand=hand)
        self.synergy = syn
        self.register_buffer("matrix", syn.matrix.clone())
        self.register_buffer("offset", syn.offset.clone())
        self.register_buffer("hold", syn.hold.to(torch.float32))
        self.register_buffer("pinv", torch.linalg.pinv(syn.matrix))

    @property
    def num_synergies(self) -> int:
        return self.synergy.num_synergies

    def _base(self, tensordict: TensorDictBase) -> torch.Tensor:
        rest = tensordict.get(keys.REST_CTRL, None)
        base = self.offset if rest is None else self.hold * rest + self.offset
        return base

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # Clamp z, not only the targets: clipping targets one by one would break the couplings.
        z = tensordict.get(keys.ACTION).clamp(-1.0, 1.0)
        targets = self._base(tensordict) + z @ self.matrix.T
        tensordict.set(keys.ACTION, targets.clamp(-1.0, 1.0))
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        position = next_tensordict.get(keys.ACTUATOR_POS)
        z = (position - self._base(next_tensordict)) @ self.pinv.T
        next_tensordict.set(keys.SYNERGY_POS, z.clamp(-1.0, 1.0))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # outside an env (a replay buffer's sample, after its extend ran the inverse): synergy_pos
        # from the stored step; Transform.forward would look for an _apply_transform
        return self._call(tensordict)

    def _check_width(self, spec) -> None:
        if spec.shape[-1] != self.matrix.shape[0]:
            raise ValueError(
                f"SynergyProjection maps to {self.matrix.shape[0]} actuators but the env below it expects "
                f"{spec.shape[-1]}-D actions; put it directly over the base env (or its tasks)"
            )

    def _warn_on_order(self) -> None:
        """A DeltaActionClip below this projection integrates the projected targets as deltas: the
        couplings then hold only in increments and the offset and rest posture are added again at
        every step. Said once, as a warning: the env still runs."""
        from torchhand.transforms.delta_action import DeltaActionClip

        if getattr(self, "_order_checked", False):
            return
        self._order_checked = True
        if any(isinstance(t, DeltaActionClip) for t in transforms_of(self.parent)):
            warnings.warn(
                "DeltaActionClip sits below SynergyProjection (appended before it): it would integrate the "
                "20 projected targets as deltas, so the synergy couplings hold only in increments, not in "
                "absolute joint angle, and the per-step bound applies before the projection. Append "
                "SynergyProjection first and DeltaActionClip after it (make_env's order; docs/concepts.md).",
                UserWarning, stacklevel=3,
            )

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        input_spec = input_spec.clone()
        inner = input_spec["full_action_spec", keys.ACTION]
        self._check_width(inner)
        self._warn_on_order()
        shape = (*inner.shape[:-1], self.num_synergies)
        input_spec["full_action_spec", keys.ACTION] = Bounded(-1.0, 1.0, shape=shape, dtype=inner.dtype, device=inner.device)
        return input_spec

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = (*observation_spec.shape, self.num_synergies)
        observation_spec[keys.SYNERGY_POS] = Bounded(-1.0, 1.0, shape=shape, device=observation_spec.device)
        return observation_spec

    def extra_repr(self) -> str:
        return f"synergies={self.synergy.name!r}, num_synergies={self.num_synergies}"
