"""Policy, value and Q networks."""

from torchhand.models.actor_critic import make_actor, make_qvalue, make_value
from torchhand.models.batchrenorm import CappedBatchRenorm1d

__all__ = ["CappedBatchRenorm1d", "make_actor", "make_qvalue", "make_value"]
