"""At every multiple of ``every`` frames (the first batch past it), at the end and at a stop:
``save(frames)`` writes the checkpoint (and returns its path, or ``None`` when it refused a
non-finite one: the last good one is kept); and, with ``keep_best=true``, the policy of the best
intermediate evaluation as ``best.pt``."""

from __future__ import annotations

import math
from collections.abc import Callable

from torchhand.training.hooks.base import Hook, Step


class PeriodicCheckpoint(Hook):
    def __init__(self, save: Callable[[int], str | None], every: int, *, frames: int, last_good: str | None = None):
        if every < 1:
            raise ValueError(f"checkpoint_every={every}: frames between checkpoints, >= 1")
        self.save, self.every, self.last_good = save, int(every), last_good
        # on the multiples of ``every``, counted from frame 0, not from a resume: a run resumed at
        # 327,680 frames writes the frames_001597440.pt an uninterrupted one does (the rotate
        # recipe's second stage starts from that file)
        self.next_save = (frames // self.every + 1) * self.every

    def after_update(self, step: Step) -> None:
        if step.frames >= self.next_save or step.last or step.stop_requested:
            self.last_good = self.save(step.frames) or self.last_good
            self.next_save = (step.frames // self.every + 1) * self.every


class BestCheckpoint:
    """``keep_best=true``: called with each intermediate evaluation (``on_eval(frames, metric)``),
    it writes ``save(frames, metric)`` (``checkpoints/best.pt``) whenever the metric beats the best
    so far. ``best``: the metric of the best.pt a resumed run already has (``None``: none yet).

    A policy can peak mid-run and unlearn what it found (rotate's second stage did, docs/tasks.md):
    the periodic checkpoints keep every policy but not which one was best.

        >>> saved = []
        >>> best = BestCheckpoint(lambda frames, metric: saved.append(frames) or "best.pt")
        >>> for frames, metric in [(10, 0.5), (20, 0.4), (30, 0.9), (40, 0.9)]:
        ...     best(frames, metric)
        >>> saved, best.best, best.frames
        ([10, 30], 0.9, 30)
    """

    def __init__(self, save: Callable[[int, float], str | None], *, best: float | None = None,
                 frames: int | None = None):
        self.save, self.best, self.frames = save, best, frames

    def __call__(self, frames: int, metric: float) -> None:
        # strictly better: a tie keeps the earlier policy (less trained on the same score); a
        # non-finite metric (a diverged policy) never counts
        if math.isfinite(metric) and (self.best is None or metric > self.best):
            if self.save(frames, metric) is not None:
                self.best, self.frames = float(metric), int(frames)
