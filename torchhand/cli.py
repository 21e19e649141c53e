"""The ``torchhand-*`` commands of an installed torchhand, and the bodies of ``python -m recipes.*``.

Each job is a plain function of a composed config (``run_train``, ``run_evaluate``, ...); the
console scripts wrap them with ``hydra.main`` on the configs shipped in the package
(``pkg://torchhand.conf``), so that ``pip install torchhand`` gives, from any directory::

    torchhand-train task=lift object=egg fm=on
    torchhand-evaluate checkpoint=PATH object=pen
    torchhand-render checkpoint=PATH episodes=3
    torchhand-experiment experiment=exp2_cube budget=short
    torchhand-tune tune=lift_cube

with the same overrides as ``python -m recipes.train`` etc., which in a clone wrap the same
functions on ``conf/`` (a link to ``torchhand/conf``). A user's mistake ends in one message and
exit status 2, never a Python traceback.
"""

from __future__ import annotations

import os
import sys

from omegaconf import DictConfig

#: where the console scripts find the configs (Hydra's package search path)
PKG_CONF = "pkg://torchhand.conf"


def _fail(prefix: str, err: Exception, status: int = 2):
    print(f"{prefix}{err}", file=sys.stderr)
    sys.exit(status)


def run_train(cfg: DictConfig) -> float:
    """Train (``torchhand-train`` / ``python -m recipes.train``); return the trained policy's key
    metric, for Hydra sweepers that optimise a value."""
    from torchhand.training import train
    from torchhand.training.checkpoint import CheckpointMismatch
    from torchhand.training.health import TrainingDiverged
    from torchhand.training.schema import ConfigError

    try:
        metrics = train(cfg)
    except TrainingDiverged as err:  # one paragraph that says what to do, not a traceback
        _fail("\n", err, status=1)
    except ConfigError as err:
        _fail("config error: ", err)
    except CheckpointMismatch as err:  # resume=, checkpoint=, init_from= of another run's layout
        _fail("checkpoint: ", err)
    return next((v for k, v in metrics.items() if k.startswith("eval/trained/") and "episode_reward" not in k), 0.0)


def run_evaluate(cfg: DictConfig) -> None:
    """Evaluate a checkpoint (``torchhand-evaluate checkpoint=PATH object=pen episodes=100``)."""
    from torchhand.training import evaluate_checkpoint

    try:
        evaluate_checkpoint(cfg.checkpoint, object=cfg.object, episodes=cfg.episodes, seed=cfg.seed, out=cfg.out,
                            overwrite=cfg.overwrite)
    except (FileNotFoundError, ValueError) as err:  # a wrong path or object: the message says which
        _fail("evaluate: ", err)


def run_render(cfg: DictConfig) -> None:
    """Videos of the hand acting (``torchhand-render checkpoint=PATH object=egg episodes=3``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: offscreen, no display
    from torchhand.render import render_from_cfg

    render_from_cfg(cfg)


def run_experiment_job(cfg: DictConfig) -> None:
    """A thesis experiment end to end (``torchhand-experiment experiment=exp2_cube budget=short``);
    the same command again continues an interrupted one."""
    from hydra.core.hydra_config import HydraConfig

    from torchhand.experiments import run_experiment
    from torchhand.training.schema import ConfigError, validate

    try:
        validate(cfg)  # the shared overrides, before the first of many runs starts
        run_experiment(cfg, overrides=list(HydraConfig.get().overrides.task))
    except ConfigError as err:
        _fail("config error: ", err)


def run_tune(cfg: DictConfig) -> None:
    """An Optuna study (``torchhand-tune tune=lift_cube``); the same command resumes a killed one."""
    from torchhand.experiments.tune import SearchSpaceError, run_study
    from torchhand.training.schema import ConfigError, validate

    if cfg.get("tune") is None:
        _fail("", "no study selected: pass tune=<name> (conf/tune/*.yaml: lift_cube, explore_cube, smoke)")
    try:
        validate(cfg)
        run_study(cfg)
    except SearchSpaceError as err:  # bad input: one line naming the entry, no traceback
        _fail("bad search space: ", err)
    except ConfigError as err:
        _fail("config error: ", err)


def hydra_entry(job, config_path: str, config_name: str, job_name: str):
    """``job`` as a Hydra application reading ``config_name`` under ``config_path``, with Hydra's job
    name ``job_name`` (what Hydra would take from the script's file name: ``train``, not ``cli``)."""
    import hydra

    app = hydra.main(version_base="1.3", config_path=config_path, config_name=config_name)(job)

    def main():
        if not any(arg.startswith("hydra.job.name=") for arg in sys.argv[1:]):
            sys.argv.append(f"hydra.job.name={job_name}")
        return app()

    main.__doc__ = job.__doc__
    return main


#: (job, config package, primary config name) of each command; evaluate and render have primary
#: configs of their own (with their own Hydra settings), in packages under torchhand.conf
COMMANDS = {
    "train": (run_train, PKG_CONF, "train"),
    "evaluate": (run_evaluate, f"{PKG_CONF}.evaluate", "evaluate"),
    "render": (run_render, f"{PKG_CONF}.render", "render"),
    "experiment": (run_experiment_job, PKG_CONF, "config"),
    "tune": (run_tune, PKG_CONF, "config"),
}


def _console(name: str):
    def main() -> None:
        job, config_path, config_name = COMMANDS[name]
        hydra_entry(job, config_path, config_name, name)()

    main.__name__ = main.__qualname__ = f"torchhand_{name}"
    main.__doc__ = f"``torchhand-{name}``: {COMMANDS[name][0].__doc__}"
    return main


train = _console("train")
evaluate = _console("evaluate")
render = _console("render")
experiment = _console("experiment")
tune = _console("tune")

__all__ = ["COMMANDS", "PKG_CONF", "evaluate", "experiment", "hydra_entry", "render", "run_evaluate",
           "run_experiment_job", "run_render", "run_train", "run_tune", "train", "tune"]
