"""Train a controller: ``python -m recipes.train task=lift object=egg algo=ppo``.

Thin on purpose: Hydra composes ``conf/train.yaml`` (``conf/config.yaml`` with the tuned recipe as
the default where it was measured better: explore); ``torchhand.cli.run_train`` (the body of the
installed ``torchhand-train`` too) does the work.
"""

from torchhand.cli import hydra_entry, run_train
from torchhand.conf import CONF_DIR

main = hydra_entry(run_train, str(CONF_DIR), "train", "train")

if __name__ == "__main__":
    main()
