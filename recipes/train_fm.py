"""Train a forward model: ``python -m recipes.train_fm dataset=PATH latent_dim=40 batch_size=256``.

Thin on purpose: ``torchhand.cli.run_train_fm`` (the body of the installed ``torchhand-train-fm``
too) does the work (conf/train_fm/train_fm.yaml). A multirun over ``batch_size`` x ``latent_dim``
ends with the Table 4.6 grid in ``fm_summary.md`` of the sweep directory.
"""

from torchhand.cli import hydra_entry, run_train_fm
from torchhand.conf import CONF_DIR

main = hydra_entry(run_train_fm, str(CONF_DIR / "train_fm"), "train_fm", "train_fm")

if __name__ == "__main__":
    main()
