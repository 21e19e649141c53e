"""Collect a sweep's results into one table: ``python -m recipes.summarize SWEEP_DIR``."""

from torchhand.cli import argv_entry
from torchhand.errors import UserError
from torchhand.training.summarize import summarize


def _summarize(argv: list[str]):
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return None
    if len(argv) != 1:
        raise UserError("usage: python -m recipes.summarize SWEEP_DIR (the multirun directory Hydra printed)")
    return summarize(argv[0])


main = argv_entry("summarize", _summarize)

if __name__ == "__main__":
    main()
