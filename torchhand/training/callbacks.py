"""Hydra callbacks: summary tables written when a multirun ends."""

from __future__ import annotations

from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig


class ForwardModelSweepSummary(Callback):
    """After ``recipes.train_fm -m ...``: the Table 4.6 grid as ``fm_summary.md`` / ``.json`` in the sweep dir."""

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        from torchhand.training.forward_model import summarize_fm

        sweep_dir = Path(config.hydra.sweep.dir)
        try:
            summarize_fm(sweep_dir)
            print(f"summary: {sweep_dir / 'fm_summary.md'}")
        except FileNotFoundError as err:  # every job failed: Hydra has already reported why
            print(f"no summary: {err}")
