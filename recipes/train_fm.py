"""Train a forward model: ``python -m recipes.train_fm dataset=PATH latent_dim=40 batch_size=256``.

Thin on purpose: ``torchhand.training.forward_model.train_forward_model`` does the work
(conf/train_fm/train_fm.yaml). A multirun over ``batch_size`` x ``latent_dim`` ends with the Table 4.6
grid in ``fm_summary.md`` of the sweep directory.
"""

import hydra
from omegaconf import DictConfig

from torchhand.conf import CONF_DIR
from torchhand.training.forward_model import train_forward_model


@hydra.main(version_base="1.3", config_path=str(CONF_DIR / "train_fm"), config_name="train_fm")
def main(cfg: DictConfig) -> float:
    return train_forward_model(cfg)["val_loss"]


if __name__ == "__main__":
    main()
