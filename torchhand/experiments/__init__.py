"""The thesis's experiments 1-6 (Table 3.5): planning, running, reports and plots."""

from torchhand.experiments.plots import plot_experiment
from torchhand.experiments.report import write_report
from torchhand.experiments.runner import plan_jobs, run_experiment

__all__ = ["plan_jobs", "plot_experiment", "run_experiment", "write_report"]
