"""BoundedRatioPPOLoss: torchrl's ClipPPOLoss with the log importance ratio bounded before ``exp``.

Why (docs/results-rotate-nan.md): ClipPPOLoss forms the unclipped surrogate as
``exp(log pi_new(a) - log pi_old(a)) * advantage``. With a tanh-Gaussian policy whose actions sit
at the squashing limit (TorchRL clamps them to 1 - 1e-6, where ``atanh`` is 7.25), a small move of
the pre-tanh mean changes the log-probability of those actions by tens of nats per action entry;
summed over the action, the log-ratio passes 88.7 and ``exp`` overflows float32 to ``inf``. Then
``inf * advantage`` is ``-inf`` (negative advantage) or ``NaN`` (zero advantage), the loss and every
gradient become NaN, and one such step makes every weight NaN. Bounding the log-ratio to
``+-log_ratio_bound`` (default 20: a ratio of 5e8, far beyond any ratio the clipped objective lets
through, 1 +- 0.2) keeps the loss finite and changes nothing where the ratio is sane; the samples
beyond the bound get no gradient from the unclipped branch, as clipped samples get none anyway.
The PPO math is torchrl's: only the ratio's range is bounded.
"""

from __future__ import annotations

import inspect

from torchrl.objectives import ClipPPOLoss


class BoundedRatioPPOLoss(ClipPPOLoss):
    """:class:`torchrl.objectives.ClipPPOLoss` with ``log(pi_new / pi_old)`` clamped to
    ``[-log_ratio_bound, log_ratio_bound]`` (``None``: unbounded, torchrl's own behaviour).

    Every other argument is ClipPPOLoss's.

    Examples:
        >>> import torch
        >>> from torchrl.data import Bounded
        >>> from torchhand.models import make_actor, make_value
        >>> actor = make_actor("state", 4, Bounded(-1.0, 1.0, shape=(2,)))
        >>> loss = BoundedRatioPPOLoss(actor, make_value("state", 4), clip_epsilon=0.2, entropy_coeff=0.0)
        >>> loss.log_ratio_bound
        20.0
    """

    def __init__(self, *args, log_ratio_bound: float | None = 20.0, **kwargs):
        if log_ratio_bound is not None and not float(log_ratio_bound) > 0:
            raise ValueError(f"log_ratio_bound={log_ratio_bound!r} must be > 0 (nats), or None for no bound")
        super().__init__(*args, **kwargs)
        self.log_ratio_bound = None if log_ratio_bound is None else float(log_ratio_bound)

    def _log_weight(self, tensordict, adv_shape):
        log_weight, dist, kl_approx, log_is_weight = super()._log_weight(tensordict, adv_shape)
        if self.log_ratio_bound is not None:
            log_weight = log_weight.clamp(-self.log_ratio_bound, self.log_ratio_bound)
        return log_weight, dist, kl_approx, log_is_weight


# The signature Hydra configs are checked against (tests/test_config.py): ClipPPOLoss's named
# arguments plus log_ratio_bound, so a typo in conf/algo/*.yaml is still caught.
_parent = inspect.signature(ClipPPOLoss.__init__).parameters.values()
BoundedRatioPPOLoss.__init__.__signature__ = inspect.Signature(
    [p for p in _parent if p.kind is not p.VAR_KEYWORD]
    + [inspect.Parameter("log_ratio_bound", inspect.Parameter.KEYWORD_ONLY, default=20.0)]
    + [p for p in _parent if p.kind is p.VAR_KEYWORD]
)
