"""Evaluate a checkpoint: ``python -m recipes.evaluate checkpoint=PATH object=pen episodes=100``
(installed: ``torchhand-evaluate``)."""

from torchhand.cli import hydra_entry, run_evaluate
from torchhand.conf import CONF_DIR

main = hydra_entry(run_evaluate, str(CONF_DIR / "evaluate"), "evaluate", "evaluate")

if __name__ == "__main__":
    main()
