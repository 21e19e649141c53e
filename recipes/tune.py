"""Tune hyperparameters with Optuna: ``python -m recipes.tune tune=lift_cube``.

Thin on purpose: ``torchhand.experiments.tune.run_study`` does the work. The same command again
resumes a killed study; two processes with the same command share it (``docs/tuning.md``).
"""

import sys

import hydra
from omegaconf import DictConfig

from torchhand.experiments.tune import SearchSpaceError, run_study
from torchhand.training.schema import ConfigError, validate


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    if cfg.get("tune") is None:
        print("no study selected: pass tune=<name> (conf/tune/*.yaml: lift_cube, explore_cube, smoke)", file=sys.stderr)
        sys.exit(2)
    try:
        validate(cfg)
        run_study(cfg)
    except SearchSpaceError as err:  # bad input: one line naming the entry, no traceback
        print(f"bad search space: {err}", file=sys.stderr)
        sys.exit(2)
    except ConfigError as err:
        print(f"config error: {err}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
