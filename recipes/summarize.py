"""Collect a sweep's results into one table: ``python -m recipes.summarize SWEEP_DIR``."""

import sys

from torchhand.training.summarize import summarize

if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python -m recipes.summarize SWEEP_DIR (the multirun directory Hydra printed)")
    summarize(sys.argv[1])
