"""Training health: the non-finite-update guard, the scalars that show a run going wrong, and the
stop that ends a run which cannot recover.

Why a guard and a stop: one update with a NaN gradient would make every weight NaN and the policy's
actions NaN for the rest of the run (seen on rotate at ~570k frames, docs/results-rotate-nan.md; the causes
found so far are fixed at their source, ``BoundedRatioPPOLoss`` and ``StableVecNorm``). The guard
skips such a step and leaves the weights as they were; a run whose updates are non-finite again and
again (``max_skipped_updates`` in a row) is not going to recover, and going on would only burn CPU:
it stops with :class:`TrainingDiverged`, which names the last good checkpoint.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

#: |a| above this counts as a saturated action entry (tanh squashing makes exactly 1 unreachable)
SATURATION = 0.99
#: the scalars to read when a run diverges, as logged to TensorBoard every batch
HEALTH_SCALARS = ("train/entropy", "train/grad_norm", "train/action_saturation", "train/value_mean",
                  "loss/skipped_updates")


class TrainingDiverged(RuntimeError):
    """``max_skipped_updates`` updates in a row had a non-finite loss or gradient."""


class UpdateGuard:
    """Steps optimizers only on finite gradients; counts skipped steps, in a row and in all.

    Examples:
        >>> p = torch.nn.Parameter(torch.zeros(1))
        >>> opt = torch.optim.SGD([p], lr=1.0)
        >>> guard = UpdateGuard()
        >>> p.grad = torch.tensor([float("nan")])
        >>> guard.step(p.grad.norm(), opt), guard.in_a_row, p.item()
        (False, 1, 0.0)
        >>> p.grad = torch.tensor([1.0])
        >>> guard.step(p.grad.norm(), opt), guard.in_a_row, p.item()
        (True, 0, -1.0)
    """

    def __init__(self):
        self.in_a_row = 0
        self.total = 0

    def step(self, grad_norm: torch.Tensor, *optimizers: torch.optim.Optimizer) -> bool:
        """Step ``optimizers`` if ``grad_norm`` is finite, else drop their gradients; True if stepped."""
        if torch.isfinite(grad_norm):
            for opt in optimizers:
                opt.step()
            self.in_a_row = 0
            return True
        for opt in optimizers:
            opt.zero_grad()
        self.in_a_row += 1
        self.total += 1
        return False

    def check(self, limit: int | None, last_good: str | None) -> None:
        """Raise :class:`TrainingDiverged` once ``limit`` updates in a row were skipped."""
        if limit and self.in_a_row >= limit:
            where = f"the last good checkpoint is {last_good}" if last_good else "no checkpoint was written before it"
            raise TrainingDiverged(
                f"training diverged: the last {self.in_a_row} updates had a non-finite loss or gradient and were "
                f"skipped (max_skipped_updates={limit}); the weights are still finite but are not going to recover. "
                f"{where.capitalize()} (never overwritten by a non-finite one): resume from it with a smaller "
                f"learning rate or max_grad_norm, or inspect it with recipes.evaluate. Look at the health scalars "
                f"in TensorBoard first: {', '.join(HEALTH_SCALARS)} (a saturating action or an exploding "
                f"gradient norm before the first skip usually names the cause). Raise max_skipped_updates "
                f"(or set it to 0) to go on regardless."
            )


def action_saturation(batch: TensorDictBase, action_key="action") -> float:
    """Share of the policy's action entries with ``|a| > 0.99`` in a collector batch.

    Examples:
        >>> from tensordict import TensorDict
        >>> action_saturation(TensorDict({"action": torch.tensor([[1.0, 0.5], [-0.995, 0.0]])}, [2]))
        0.5
    """
    return (batch.get(action_key).abs() > SATURATION).float().mean().item()


def is_finite_state(state: dict) -> bool:
    """Whether every floating tensor in a (nested) state dict is finite: a checkpoint that is not
    must never replace a good one.

    Examples:
        >>> import math
        >>> is_finite_state({"actor": {"w": torch.ones(2)}}), is_finite_state({"w": torch.tensor([math.inf])})
        (True, False)
    """
    for value in state.values():
        if isinstance(value, dict):
            if not is_finite_state(value):
                return False
        elif isinstance(value, torch.Tensor) and value.is_floating_point() and not torch.isfinite(value).all():
            return False
    return True
