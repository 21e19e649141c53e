"""CappedBatchRenorm1d: TorchRL's BatchRenorm1d with its warm-up counter capped, for CrossQ's critic."""

from __future__ import annotations

import torch
from torchrl.modules import BatchRenorm1d


class CappedBatchRenorm1d(BatchRenorm1d):
    """:class:`torchrl.modules.BatchRenorm1d` whose ``num_batches_tracked`` stops at ``warmup_steps``.

    TorchRL 0.15's forward ends with ``self.num_batches_tracked.clamp_max(self.warmup_steps)``,
    which returns a clamped copy and leaves the counter growing. The warm-up factor
    (``num_batches_tracked // warmup_steps``; ``/`` with ``smooth``) then reaches 2, 3, ... after
    two, three warm-ups, and scales the renormalization's ``r - 1`` and ``d`` past the paper's
    correction: with TorchRL's CrossQ defaults a critic's activations drift after 20k updates.
    This subclass clamps in place after the parent's step, the smallest fix; upstream, the parent's
    ``clamp_max`` should be ``clamp_max_`` (docs/algorithms.md).

    Examples:
        >>> norm = CappedBatchRenorm1d(3, warmup_steps=4)
        >>> for _ in range(10):
        ...     _ = norm(torch.randn(8, 3))
        >>> int(norm.num_batches_tracked)
        4
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = super().forward(x)
        if self.training:
            with torch.no_grad():  # (copy_ of an out-of-place clamp: vmap, which CrossQ runs, has no clamp_ rule)
                self.num_batches_tracked.copy_(self.num_batches_tracked.clamp_max(self.warmup_steps))
        return out
