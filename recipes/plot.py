"""Plots from TensorBoard logs: ``python -m recipes.plot RUN_OR_SWEEP_OR_EXPERIMENT_DIR [OUT_DIR]``.

Reward curves with mean ± std bands over seeds (the curriculum as coloured periods), or the
forward-model loss curves; PNG files in ``<dir>/plots`` unless OUT_DIR is given.

``python -m recipes.plot PER_SEED.json [OUT_DIR]``: the per-seed figure (each seed's point, the IQM
and its 95 % CI, the thesis's number) of a ``seeds.json`` or a ``docs/data/`` file, one PNG per task
named after the file, beside it unless OUT_DIR is given.
"""

import sys

from torchhand.experiments.plots import plot_experiment


def main(argv: list[str]) -> None:
    if not argv or argv[0] in ("-h", "--help") or len(argv) > 2:
        raise SystemExit(__doc__)
    try:
        plot_experiment(argv[0], argv[1] if len(argv) > 1 else None)
    except FileNotFoundError as err:  # a mistyped directory: one line, no traceback
        raise SystemExit(f"plot: {err}") from None


if __name__ == "__main__":
    main(sys.argv[1:])
