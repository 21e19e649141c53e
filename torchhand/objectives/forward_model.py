"""ForwardModelLoss: the forward-model losses as a TorchRL ``LossModule``."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.objectives import LossModule

from torchhand import keys
from torchhand.objectives.forward_model_loss import forward_model_contact_loss, forward_model_loss

LOSSES = ("thesis", "contact")


class ForwardModelLoss(LossModule):
    """Runs the forward model on a batch of transitions and returns its loss terms.

    Reads ``state``, ``action``, ``next_touch`` and ``next_pose``; returns a TensorDict whose
    ``loss_*`` entries sum to the loss (TorchRL's convention) beside the unweighted terms.

    Args:
        forward_model: from :func:`~torchhand.models.forward_model.make_forward_model`; its head must
            fit the loss (``"thesis"`` head for ``loss="thesis"``, ``"contact"`` for ``"contact"``).
        loss: ``"thesis"`` (eqs. 3.8-3.10) or ``"contact"`` (see ``forward_model_contact_loss``).
        beta: the thesis's scale (also the contact loss's rotation weight).
        pos_scale: the contact loss's position unit, metres per coordinate.

    Examples:
        >>> from torchhand.models.forward_model import make_forward_model
        >>> fm = make_forward_model(245, 20, latent_dim=5)
        >>> batch = TensorDict({"state": torch.randn(8, 245), "action": torch.rand(8, 20),
        ...     "next_touch": torch.rand(8, 92), "next_pose": torch.rand(8, 7)}, batch_size=[8])
        >>> out = ForwardModelLoss(fm)(batch)
        >>> sorted(k for k in out.keys() if k.startswith("loss_"))
        ['loss_pos', 'loss_rot', 'loss_sensors']
    """

    def __init__(self, forward_model: TensorDictSequential, *, loss: str = "thesis", beta: float = 10.0,
                 pos_scale: torch.Tensor | float = 0.01):
        super().__init__()
        if loss not in LOSSES:
            raise ValueError(f"unknown forward-model loss {loss!r}; choose one of: {', '.join(LOSSES)}")
        has_contact = keys.PRED_CONTACT in forward_model.out_keys
        if has_contact != (loss == "contact"):
            head = "contact" if has_contact else "thesis"
            raise ValueError(f"loss={loss!r} needs the {loss!r} head; this forward model has the {head!r} head")
        self.forward_model = forward_model
        self.loss_type = loss
        self.beta = float(beta)
        self.register_buffer("pos_scale", torch.as_tensor(pos_scale, dtype=torch.float32))

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        td = self.forward_model(tensordict.select(keys.STATE, keys.ACTION).copy())
        touch, pose = tensordict.get(keys.NEXT_TOUCH), tensordict.get(keys.NEXT_POSE)
        if self.loss_type == "thesis":
            terms = forward_model_loss(td[keys.PRED_TOUCH], touch, td[keys.PRED_POSE], pose, beta=self.beta)
            weighted = {"loss_pos": terms["pos"], "loss_rot": self.beta * terms["rot"], "loss_sensors": terms["sensors"]}
        else:
            terms = forward_model_contact_loss(
                td[keys.PRED_CONTACT], td[keys.PRED_LOG_TOUCH], touch, td[keys.PRED_POSE], pose,
                pos_scale=self.pos_scale, rot_weight=self.beta,
            )
            weighted = {"loss_contact": terms["contact"], "loss_log_touch": terms["log_touch"],
                        "loss_pos": terms["pos"], "loss_rot": self.beta * terms["rot"]}
        out = {**weighted, **{k: v.detach() for k, v in terms.items() if k != "loss"}}
        return TensorDict(out, batch_size=[])
