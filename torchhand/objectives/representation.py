"""Representation losses trained beside PPO's or SAC's: the forward model's own loss on the run's
transitions (``fm.mode=auxiliary``) and a self-predictive latent loss (``fm.mode=self_predictive``).

Both are TorchRL ``LossModule``s whose ``loss_*`` entries are added to the RL loss's (torchhand's
agents sum every ``loss_*`` term of both, as TorchRL's losses expect to be combined); neither forks
``ClipPPOLoss`` or ``SACLoss``. Both read a collector batch as it comes (no dataset): the named
observations of the encoder's layout at t, and under ``"next"`` the ones at t+1 and
``applied_action`` (the 20 targets the physics received, what the forward model is trained on).

The encoder they train is the policy's own (the same ``nn.Module`` object), so a gradient step on
the sum moves it by the RL loss and the representation loss together.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.modules import MLP
from torchrl.objectives import LossModule

from torchhand import keys
from torchhand.objectives.forward_model import ForwardModelLoss


def _state_of(tensordict: TensorDictBase, layout: Sequence[tuple[str, int]], *, next: bool = False) -> torch.Tensor:
    """The raw state the encoder was trained on, rebuilt from the named observations (never the
    env's ``state``, which obs normalization may have rescaled)."""
    return torch.cat([tensordict.get(("next", k) if next else k).float() for k, _ in layout], dim=-1)


def _unique_keys(names: Sequence) -> list:
    return list(dict.fromkeys(names))


class ForwardModelAuxLoss(LossModule):
    """The forward model's loss (:class:`ForwardModelLoss`, thesis or contact) on a batch of RL
    transitions, each term scaled by ``coeff``: the thesis's outlook, the encoder trained by the
    RL loss and by predicting the next touch and object pose.

    Returns ``loss_fm_<term>`` (weighted by ``coeff``; they sum to ``coeff`` times the forward-model
    loss) and ``fm_<term>`` (unweighted, detached) for logging.

    Args:
        forward_model: from :func:`~torchhand.models.forward_model.make_forward_model`, its encoder
            the policy's (shared module).
        layout: the ``[(key, width), ...]`` the encoder reads (its checkpoint's).
        loss, beta, pos_scale: as :class:`ForwardModelLoss`.
        coeff: the weight beside the RL loss (``fm.aux_coeff``).

    Examples:
        >>> from torchhand.models.forward_model import make_forward_model
        >>> fm = make_forward_model(11, 2, latent_dim=3, touch_dim=4, pose_dim=7)
        >>> aux = ForwardModelAuxLoss(fm, [("touch", 4), ("object_pose", 7)], coeff=0.5)
        >>> td = TensorDict({"touch": torch.rand(6, 4), "object_pose": torch.rand(6, 7),
        ...     "next": {"touch": torch.rand(6, 4), "object_pose": torch.rand(6, 7),
        ...              "applied_action": torch.rand(6, 2)}}, batch_size=[6])
        >>> sorted(k for k in aux(td).keys() if k.startswith("loss_"))
        ['loss_fm_pos', 'loss_fm_rot', 'loss_fm_sensors']
    """

    def __init__(self, forward_model: TensorDictSequential, layout: Sequence[tuple[str, int]], *, loss: str = "thesis",
                 beta: float = 10.0, pos_scale: torch.Tensor | float = 0.01, coeff: float = 1.0):
        super().__init__()
        if not coeff >= 0:
            raise ValueError(f"coeff={coeff!r} must be >= 0 (the forward-model loss's weight beside the RL loss)")
        self.fm_loss = ForwardModelLoss(forward_model, loss=loss, beta=beta, pos_scale=pos_scale)
        self.layout = [(str(k), int(w)) for k, w in layout]
        self.coeff = float(coeff)
        #: what :meth:`forward` reads of a batch (the agents' replay buffers keep only what their losses read)
        self.in_keys = _unique_keys([k for k, _ in self.layout] + [("next", k) for k, _ in self.layout]
                                    + [("next", keys.APPLIED_ACTION), ("next", keys.TOUCH), ("next", keys.OBJECT_POSE)])

    def transitions(self, tensordict: TensorDictBase) -> TensorDict:
        """The forward model's rows (``state``, ``action``, ``next_touch``, ``next_pose``) of a batch."""
        return TensorDict({
            keys.STATE: _state_of(tensordict, self.layout),
            keys.ACTION: tensordict.get(("next", keys.APPLIED_ACTION)).float(),
            keys.NEXT_TOUCH: tensordict.get(("next", keys.TOUCH)).float(),
            keys.NEXT_POSE: tensordict.get(("next", keys.OBJECT_POSE)).float(),
        }, batch_size=tensordict.batch_size)

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        out = self.fm_loss(self.transitions(tensordict))
        terms = {}
        for name, value in out.items():
            if name.startswith("loss_"):
                terms[f"loss_fm_{name.removeprefix('loss_')}"] = self.coeff * value
                terms[f"fm_{name.removeprefix('loss_')}"] = value.detach()
        return TensorDict(terms, batch_size=[])


class SelfPredictiveLoss(LossModule):
    """A self-predictive latent loss (BYOL / SPR style): from the online code z_t = f(s_t) and the
    applied action, a predictor guesses the code of the next state under a slow-moving target
    encoder, z'_{t+1} = f_target(s_{t+1}) (no gradient); the loss is ``coeff * (1 - cos)`` between
    guess and target, averaged over the batch.

    The target encoder is an exponential moving average of the online one (:meth:`update_target`
    after each optimizer step, rate ``tau``), as in BYOL and SPR: it keeps the target from
    collapsing with the online code. Written here rather than with TorchRL's ``SoftUpdate``, which
    needs the loss module to own the online parameters functionally; here they are the policy's
    encoder, owned by the actor.

    Returns ``loss_self_predictive`` (weighted) and ``self_predictive_cos`` (the mean cosine, detached).

    Args:
        encoder: the online ``state -> code`` network (the policy's encoder module).
        layout: the ``[(key, width), ...]`` it reads.
        latent_dim: its code's width; action_dim: the applied action's (20).
        hidden: the predictor's hidden widths.
        coeff: the weight beside the RL loss (``fm.aux_coeff``); tau: the target's update rate.

    Examples:
        >>> enc = nn.Sequential(nn.Linear(4, 3), nn.Tanh())
        >>> loss = SelfPredictiveLoss(enc, [("touch", 4)], latent_dim=3, action_dim=2)
        >>> td = TensorDict({"touch": torch.rand(5, 4), "next": {"touch": torch.rand(5, 4),
        ...     "applied_action": torch.rand(5, 2)}}, batch_size=[5])
        >>> out = loss(td)
        >>> out["loss_self_predictive"].shape, bool(0 <= out["loss_self_predictive"] <= 2)
        (torch.Size([]), True)
    """

    def __init__(self, encoder: nn.Module, layout: Sequence[tuple[str, int]], *, latent_dim: int, action_dim: int,
                 hidden: Sequence[int] = (256,), coeff: float = 1.0, tau: float = 0.01):
        super().__init__()
        if not coeff >= 0:
            raise ValueError(f"coeff={coeff!r} must be >= 0 (the self-predictive loss's weight beside the RL loss)")
        if not 0 < tau <= 1:
            raise ValueError(f"tau={tau!r} must be in (0, 1] (the target encoder's moving-average rate)")
        self.encoder = encoder
        self.target_encoder = copy.deepcopy(encoder).requires_grad_(False)
        self.predictor = MLP(in_features=latent_dim + action_dim, out_features=latent_dim, num_cells=list(hidden),
                             activation_class=nn.ReLU)
        self.layout = [(str(k), int(w)) for k, w in layout]
        self.coeff, self.tau = float(coeff), float(tau)
        #: what :meth:`forward` reads of a batch
        self.in_keys = _unique_keys([k for k, _ in self.layout] + [("next", k) for k, _ in self.layout]
                                    + [("next", keys.APPLIED_ACTION)])

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        z = self.encoder(_state_of(tensordict, self.layout))
        action = tensordict.get(("next", keys.APPLIED_ACTION)).float()
        guess = self.predictor(torch.cat([z, action], dim=-1))
        with torch.no_grad():
            target = self.target_encoder(_state_of(tensordict, self.layout, next=True))
        cos = nn.functional.cosine_similarity(guess, target, dim=-1, eps=1e-6).mean()
        return TensorDict({"loss_self_predictive": self.coeff * (1.0 - cos), "self_predictive_cos": cos.detach()},
                          batch_size=[])

    @torch.no_grad()
    def update_target(self) -> None:
        """target <- (1 - tau) target + tau online, parameters and buffers (the input standardization)."""
        online = list(self.encoder.parameters()) + list(self.encoder.buffers())
        target = list(self.target_encoder.parameters()) + list(self.target_encoder.buffers())
        torch._foreach_lerp_([t for t in target if t.is_floating_point()],
                             [o for o in online if o.is_floating_point()], self.tau)


__all__ = ["ForwardModelAuxLoss", "SelfPredictiveLoss"]
