"""Every ``every`` frames, at the end and at a stop: ``save(frames)`` writes the checkpoint (and
returns its path, or ``None`` when it refused a non-finite one: the last good one is kept)."""

from __future__ import annotations

from collections.abc import Callable

from torchhand.training.hooks.base import Hook, Step


class PeriodicCheckpoint(Hook):
    def __init__(self, save: Callable[[int], str | None], every: int, *, frames: int, last_good: str | None = None):
        if every < 1:
            raise ValueError(f"checkpoint_every={every}: frames between checkpoints, >= 1")
        self.save, self.every, self.last_frames, self.last_good = save, int(every), frames, last_good

    def after_update(self, step: Step) -> None:
        if step.frames - self.last_frames >= self.every or step.last or step.stop_requested:
            self.last_good = self.save(step.frames) or self.last_good
            self.last_frames = step.frames
