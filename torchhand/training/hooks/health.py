"""Stops the run when ``max_skipped`` updates in a row were non-finite (``TrainingDiverged`` names
the last good checkpoint, which :class:`PeriodicCheckpoint` kept)."""

from __future__ import annotations

from torchhand.training.hooks.base import Hook, Step
from torchhand.training.hooks.checkpoints import PeriodicCheckpoint


class DivergenceGuard(Hook):
    def __init__(self, guard, max_skipped: int, checkpoints: PeriodicCheckpoint):
        self.guard, self.max_skipped, self.checkpoints = guard, int(max_skipped), checkpoints

    def after_update(self, step: Step) -> None:
        self.guard.check(self.max_skipped, self.checkpoints.last_good)
