"""Tune hyperparameters with Optuna: ``python -m recipes.tune tune=lift_cube`` (installed: ``torchhand-tune``).

Thin on purpose: ``torchhand.experiments.tune.run_study`` does the work. The same command again
resumes a killed study; two processes with the same command share it (``docs/tuning.md``).
"""

from torchhand.cli import hydra_entry, run_tune
from torchhand.conf import CONF_DIR

main = hydra_entry(run_tune, str(CONF_DIR), "config", "tune")

if __name__ == "__main__":
    main()
