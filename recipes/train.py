"""Train a controller: ``python -m recipes.train task=lift object=egg algo=ppo``.

Thin on purpose: Hydra composes ``conf/config.yaml``; ``torchhand.cli.run_train`` (the body of the
installed ``torchhand-train`` too) does the work.
"""

from torchhand.cli import hydra_entry, run_train
from torchhand.conf import CONF_DIR

main = hydra_entry(run_train, str(CONF_DIR), "config", "train")

if __name__ == "__main__":
    main()
