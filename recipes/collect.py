"""Record transitions: ``python -m recipes.collect out=data/explore objects=[cube,egg,pen] frames=100000``.

Thin on purpose: ``torchhand.training.collect.collect_from_cfg`` does the work (see conf/collection/collect.yaml).
"""

import hydra
from omegaconf import DictConfig

from torchhand.conf import CONF_DIR
from torchhand.training.collect import collect_from_cfg


@hydra.main(version_base="1.3", config_path=str(CONF_DIR / "collection"), config_name="collect")
def main(cfg: DictConfig) -> None:
    collect_from_cfg(cfg)


if __name__ == "__main__":
    main()
