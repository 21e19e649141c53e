"""Losses: the thesis's forward-model loss (eqs. 3.8-3.10)."""

from torchhand.objectives.forward_model_loss import forward_model_loss

__all__ = ["forward_model_loss"]
