"""The hook interface and what the loop hands to each hook after an update."""

from __future__ import annotations

from dataclasses import dataclass, field

from tensordict import TensorDictBase


@dataclass
class Step:
    """One collector batch after its update.

    ``stats`` is the run's dict of scalars: hooks add to it (``train/*``, ``reward/*``, ``eval/*``)
    and later hooks read it; it persists across steps, so a scalar not written this step keeps its
    last value (an episode statistic when no episode ended in the batch).
    """

    index: int                      # the batch's number in this run (0 first)
    frames: int                     # frames trained so far, this batch included
    total: int                      # the run's frame budget
    batch: TensorDictBase
    losses: dict[str, float]
    collect_s: float                # wall-clock of collecting this batch
    update_s: float                 # ... and of its update
    stats: dict[str, float] = field(default_factory=dict)
    stop_requested: bool = False    # a signal arrived: the run ends after this batch (StopOnSignal)
    end: int | None = None          # stop_frames: where this run stops, before ``total`` (None: at ``total``)

    @property
    def fps(self) -> float:
        return self.batch.numel() / max(self.collect_s + self.update_s, 1e-9)

    @property
    def last(self) -> bool:
        """The run's last batch: its budget reached, or the ``stop_frames`` it stops at."""
        return self.frames >= (self.total if self.end is None else min(self.end, self.total))


class Hook:
    """A concern of the training loop. Subclasses override what they need."""

    def after_update(self, step: Step) -> None:
        """Called after every update, in the loop's hook order."""

    def close(self, error: BaseException | None) -> None:
        """Called once when the loop ends: ``error`` is what ended it (``None``: it finished)."""
