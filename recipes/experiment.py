"""Run a thesis experiment end to end: ``python -m recipes.experiment experiment=exp2_cube budget=short seeds=2``
(installed: ``torchhand-experiment``).

Thin on purpose: ``torchhand.experiments.run_experiment`` does the work. Running the same command
again continues an interrupted experiment (finished runs are skipped, interrupted ones resumed).
"""

from torchhand.cli import hydra_entry, run_experiment_job
from torchhand.conf import CONF_DIR

main = hydra_entry(run_experiment_job, str(CONF_DIR), "config", "experiment")

if __name__ == "__main__":
    main()
