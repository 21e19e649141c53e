"""Every ``every`` frames (and at the end): the deterministic policy's mean metric as ``eval/metric``,
logged at its own frame count and handed to ``on_eval(frames, metric)`` (the tuner's report)."""

from __future__ import annotations

from collections.abc import Callable

from torchhand.training.hooks.base import Hook, Step


class IntermediateEval(Hook):
    def __init__(self, evaluate: Callable[[], float], every: int, *, frames: int, log_scalars: Callable,
                 on_eval: Callable[[int, float], None] | None = None):
        if every < 1:
            raise ValueError(f"IntermediateEval(every={every}): frames between evaluations, >= 1")
        self.evaluate, self.every, self.log_scalars, self.on_eval = evaluate, int(every), log_scalars, on_eval
        self.next_eval = (frames // self.every + 1) * self.every

    def after_update(self, step: Step) -> None:
        if step.frames < self.next_eval and not step.last:
            return
        metric = self.evaluate()
        self.next_eval = (step.frames // self.every + 1) * self.every
        self.log_scalars({"eval/metric": metric}, step.frames)  # at its own frame count, whatever log_every says
        if self.on_eval is not None:
            self.on_eval(step.frames, metric)  # a tuner prunes here: what it raises ends the run
