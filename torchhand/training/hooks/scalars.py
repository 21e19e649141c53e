"""Every ``log_every`` batches: the run's scalars, the losses (``loss/*``) and the timings (``perf/*``)."""

from __future__ import annotations

from torchhand.training.hooks.base import Hook, Step


class ScalarLogger(Hook):
    def __init__(self, logger, log_every: int = 1):
        if log_every < 1:
            raise ValueError(f"log_every={log_every}: collector batches between writes, >= 1")
        self.logger, self.log_every = logger, int(log_every)

    def after_update(self, step: Step) -> None:
        if step.index % self.log_every == 0:
            self.logger.scalars(
                {**step.stats, **{f"loss/{k}": v for k, v in step.losses.items()}, "perf/fps": step.fps,
                 "perf/collect_s": step.collect_s, "perf/update_s": step.update_s},
                step.frames,
            )

    def close(self, error: BaseException | None) -> None:
        if error is not None:  # on success the caller writes the final evaluation first, then closes
            self.logger.close()
