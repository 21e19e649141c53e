"""Evaluate a checkpoint: ``python -m recipes.evaluate checkpoint=PATH object=pen episodes=100``."""

import hydra
from omegaconf import DictConfig

from torchhand.training import evaluate_checkpoint


@hydra.main(version_base="1.3", config_path="../conf/evaluate", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    evaluate_checkpoint(cfg.checkpoint, object=cfg.object, episodes=cfg.episodes, seed=cfg.seed, out=cfg.out)


if __name__ == "__main__":
    main()
