"""Losses: the thesis's forward-model loss (eqs. 3.8-3.10), torchhand's contact loss, metrics;
PPO's clipped loss with a bounded importance ratio; the representation losses trained beside the RL
loss (fm.mode auxiliary and self_predictive)."""

from torchhand.objectives.forward_model import LOSSES, ForwardModelLoss
from torchhand.objectives.forward_model_loss import (
    CONTACT_THRESHOLD,
    forward_model_contact_loss,
    forward_model_loss,
    forward_model_metrics,
)
from torchhand.objectives.ppo import BoundedRatioPPOLoss
from torchhand.objectives.representation import ForwardModelAuxLoss, SelfPredictiveLoss

__all__ = [
    "BoundedRatioPPOLoss",
    "CONTACT_THRESHOLD",
    "LOSSES",
    "ForwardModelAuxLoss",
    "ForwardModelLoss",
    "SelfPredictiveLoss",
    "forward_model_contact_loss",
    "forward_model_loss",
    "forward_model_metrics",
]
