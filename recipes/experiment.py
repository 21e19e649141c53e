"""Run a thesis experiment end to end: ``python -m recipes.experiment experiment=exp2_cube budget=short seeds=2``.

Thin on purpose: ``torchhand.experiments.run_experiment`` does the work. Running the same command
again continues an interrupted experiment (finished runs are skipped, interrupted ones resumed).
"""

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from torchhand.experiments import run_experiment
from torchhand.training.schema import ConfigError, validate


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    try:
        validate(cfg)  # the shared overrides, before the first of many runs starts
        run_experiment(cfg, overrides=list(HydraConfig.get().overrides.task))
    except ConfigError as err:
        print(f"config error: {err}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
