"""Policy, value and Q networks."""

from torchhand.models.actor_critic import make_actor, make_qvalue, make_value

__all__ = ["make_actor", "make_qvalue", "make_value"]
