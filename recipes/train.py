"""Train a controller: ``python -m recipes.train task=lift object=egg algo=ppo``.

Thin on purpose: Hydra composes ``conf/config.yaml``; ``torchhand.training.train`` does the work.
"""

import sys

import hydra
from omegaconf import DictConfig

from torchhand.training import train
from torchhand.training.health import TrainingDiverged
from torchhand.training.schema import ConfigError


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> float:
    try:
        metrics = train(cfg)
    except TrainingDiverged as err:  # one paragraph that says what to do, not a traceback
        print(f"\n{err}", file=sys.stderr)
        sys.exit(1)
    except ConfigError as err:  # a user's mistake on the command line: the message, no traceback
        print(f"config error: {err}", file=sys.stderr)
        sys.exit(2)
    # Returned for Hydra sweepers that optimise a value: the trained policy's key metric.
    return next((v for k, v in metrics.items() if k.startswith("eval/trained/") and "episode_reward" not in k), 0.0)


if __name__ == "__main__":
    main()
