"""Ctrl-C and preemption: SIGINT or SIGTERM ends training after the current batch, with a checkpoint.

Slurm and submitit send SIGTERM before they kill a job; a user presses Ctrl-C. Either way the
batch being collected or learned from finishes, ``checkpoints/last.pt`` is written, one line says
how to resume, and the process exits with 128 + the signal (130 for SIGINT, 143 for SIGTERM) without
a traceback. A second signal exits at once (the default handlers are back after the first).
"""

from __future__ import annotations

import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class GracefulStop:
    """While active (a context manager), the first SIGINT/SIGTERM only sets :attr:`signum`."""

    def __init__(self):
        self.signum: int | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame) -> None:
        self.signum = signum
        for s, handler in self._previous.items():  # a second signal: the default behaviour, at once
            signal.signal(s, handler)

    def __enter__(self) -> GracefulStop:
        if threading.current_thread() is threading.main_thread():  # signals can only be caught there
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    @property
    def requested(self) -> bool:
        return self.signum is not None


class Interrupted(SystemExit):
    """Raised after the checkpoint is written; its code is 128 + the signal number."""
