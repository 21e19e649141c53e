"""What the training loop does besides collecting and updating, one hook per concern.

The loop (:func:`torchhand.training.loop.run_loop`) calls each hook's ``after_update(step)`` in
order after every update, and ``close(error)`` once at the end (``error`` is the exception that
ended the loop, or ``None``). The order matters and is the loop's contract: the task's schedule
first (the next batch trains on its values), the batch's scalars next, then what reads them (recording, evaluation, logging), then the checkpoint, the divergence
guard, the progress bar, and last the signal stop, so that a stopped run has its checkpoint.
"""

from torchhand.training.hooks.base import Hook, Step
from torchhand.training.hooks.checkpoints import BestCheckpoint, PeriodicCheckpoint
from torchhand.training.hooks.evaluation import IntermediateEval
from torchhand.training.hooks.health import DivergenceGuard
from torchhand.training.hooks.progress import ProgressBar
from torchhand.training.hooks.recording import TransitionRecorder
from torchhand.training.hooks.scalars import ScalarLogger
from torchhand.training.hooks.schedule import Ramp, TaskSchedule, parse_schedule
from torchhand.training.hooks.signals import StopOnSignal
from torchhand.training.hooks.stats import BatchStats, Timings

__all__ = ["BatchStats", "BestCheckpoint", "DivergenceGuard", "Hook", "IntermediateEval", "PeriodicCheckpoint", "ProgressBar", "Ramp",
           "ScalarLogger", "Step", "StopOnSignal", "TaskSchedule", "Timings", "TransitionRecorder", "parse_schedule"]
