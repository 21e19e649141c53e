"""``collect=true``: the run's transitions into a forward-model dataset, closed however the run ends."""

from __future__ import annotations

from torchhand.data import TransitionWriter, transitions_from_batch
from torchhand.training.hooks.base import Hook, Step


class TransitionRecorder(Hook):
    def __init__(self, writer: TransitionWriter, *, object: str, task: str):
        self.writer, self.object, self.task_id = writer, object, writer.task_id(task)

    def after_update(self, step: Step) -> None:
        self.writer.add(transitions_from_batch(step.batch, self.writer.layout, object=self.object, task_id=self.task_id))

    def close(self, error: BaseException | None) -> None:
        self.writer.close()  # what was recorded stays readable after a crash, a kill's SIGTERM or Ctrl-C
