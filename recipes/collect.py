"""Record transitions: ``python -m recipes.collect out=data/explore objects=[cube,egg,pen] frames=100000``.

Thin on purpose: ``torchhand.cli.run_collect`` (the body of the installed ``torchhand-collect``
too) does the work (conf/collection/collect.yaml). The same command again completes a dataset that
a kill or Ctrl-C cut short.
"""

from torchhand.cli import hydra_entry, run_collect
from torchhand.conf import CONF_DIR

main = hydra_entry(run_collect, str(CONF_DIR / "collection"), "collect", "collect")

if __name__ == "__main__":
    main()
