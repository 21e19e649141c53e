"""SIGINT/SIGTERM end the run after the batch in progress: the checkpoint hook has saved it (the
loop marks ``step.stop_requested``), this hook prints how to resume and raises ``Interrupted``."""

from __future__ import annotations

import signal
from collections.abc import Callable

from torchhand.training.hooks.base import Hook, Step
from torchhand.training.hooks.checkpoints import PeriodicCheckpoint
from torchhand.training.interrupt import GracefulStop, Interrupted


class StopOnSignal(Hook):
    def __init__(self, stop: GracefulStop, checkpoints: PeriodicCheckpoint, say: Callable[[str], None]):
        self.stop, self.checkpoints, self.say = stop, checkpoints, say

    def after_update(self, step: Step) -> None:
        if step.stop_requested and not step.last:
            name = signal.Signals(self.stop.signum).name
            self.say(f"\n{name}: stopped at {step.frames} of {step.total} frames, checkpoint {self.checkpoints.last_good}.")
            raise Interrupted(128 + self.stop.signum)
