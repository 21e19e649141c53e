"""Plots from TensorBoard logs: ``python -m recipes.plot RUN_OR_SWEEP_OR_EXPERIMENT_DIR [OUT_DIR]``.

Reward curves with mean ± std bands over seeds (the curriculum as coloured periods), or the
forward-model loss curves; PNG files in ``<dir>/plots`` unless OUT_DIR is given.

``python -m recipes.plot PER_SEED.json [OUT_DIR]``: the per-seed figure (each seed's point, the IQM
and its 95 % CI, the thesis's number) of a ``seeds.json`` or a ``docs/data/`` file, one PNG per task
named after the file, beside it unless OUT_DIR is given.
"""

from torchhand.cli import argv_entry
from torchhand.errors import UserError
from torchhand.experiments.plots import plot_experiment


def _plot(argv: list[str]) -> None:
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return
    if not argv or len(argv) > 2:
        raise UserError(f"usage: python -m recipes.plot RUN_OR_SWEEP_OR_EXPERIMENT_DIR [OUT_DIR] (got {len(argv)} arguments)")
    plot_experiment(argv[0], argv[1] if len(argv) > 1 else None)  # a mistyped directory: one line, exit 2


main = argv_entry("plot", _plot)

if __name__ == "__main__":
    main()
