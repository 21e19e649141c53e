"""A tqdm bar over the run's frames, with log lines (torchrl's, MuJoCo's) written above it, not through it."""

from __future__ import annotations

import logging

from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from torchhand.training.hooks.base import Hook, Step


class ProgressBar(Hook):
    def __init__(self, *, total: int, initial: int, desc: str, metric_key: str, enabled: bool = True):
        self.bar = tqdm(total=total, initial=initial, unit="frame", desc=desc, disable=not enabled)
        self.metric_key = metric_key
        self.quiet = logging_redirect_tqdm(loggers=[logging.getLogger("torchrl"), logging.getLogger()])
        self.quiet.__enter__()

    def after_update(self, step: Step) -> None:
        # before a stop ends the loop (the hook after this one): the bar shows what the stop message says
        self.bar.update(step.batch.numel())
        self.bar.set_postfix(
            fps=f"{step.fps:.0f}",
            reward=f"{step.stats.get('train/episode_reward', float('nan')):.2f}",
            **{self.metric_key: f"{step.stats.get(f'train/{self.metric_key}', float('nan')):.3g}"},
        )

    def close(self, error: BaseException | None) -> None:
        self.quiet.__exit__(None, None, None)
        self.bar.close()
