"""The ``torchhand-*`` commands of an installed torchhand, and the bodies of ``python -m recipes.*``.

Each job is a plain function of a composed config (``run_train``, ``run_evaluate``, ...); the
console scripts wrap them with ``hydra.main`` on the configs shipped in the package
(``pkg://torchhand.conf``), so that ``pip install torchhand`` gives, from any directory::

    torchhand-train task=lift object=egg fm=on
    torchhand-evaluate checkpoint=PATH object=pen
    torchhand-render checkpoint=PATH episodes=3
    torchhand-experiment experiment=exp2_cube budget=short
    torchhand-tune tune=lift_cube
    torchhand-collect out=data/explore objects=[cube,egg,pen] frames=100000
    torchhand-train-fm dataset=data/explore latent_dim=40

with the same overrides as ``python -m recipes.train`` etc., which in a clone wrap the same
functions on ``conf/`` (a link to ``torchhand/conf``). A user's mistake ends in one message and
exit status 2, never a Python traceback.
"""

from __future__ import annotations

import difflib
import sys
from pathlib import Path

from omegaconf import DictConfig

from torchhand.conf import CONF_DIR, register_task_configs, set_aside, stored_options
from torchhand.errors import UserError

#: where the console scripts find the configs (Hydra's package search path)
PKG_CONF = "pkg://torchhand.conf"


def run_train(cfg: DictConfig) -> float:
    """Train (``torchhand-train`` / ``python -m recipes.train``); return the trained policy's key
    metric, for Hydra sweepers that optimise a value."""
    from torchhand.training import train

    metrics = train(cfg)
    return next((v for k, v in metrics.items() if k.startswith("eval/trained/") and "episode_reward" not in k), 0.0)


def run_evaluate(cfg: DictConfig) -> None:
    """Evaluate a checkpoint (``torchhand-evaluate checkpoint=PATH object=pen episodes=100``)."""
    from torchhand.training import evaluate_checkpoint
    from torchhand.training.schema import EVALUATE_RULES, validate

    validate(cfg, EVALUATE_RULES)
    _set_torch_threads(cfg)
    evaluate_checkpoint(cfg.checkpoint, object=cfg.object, episodes=cfg.episodes, seed=cfg.seed, out=cfg.out,
                        overwrite=cfg.overwrite)


def run_render(cfg: DictConfig) -> None:
    """Videos of the hand acting (``torchhand-render checkpoint=PATH object=egg episodes=3``).

    The offscreen OpenGL backend was chosen when torchhand was imported (:mod:`torchhand.gl`)."""
    from torchhand.render import render_from_cfg
    from torchhand.training.schema import RENDER_RULES, validate

    validate(cfg, RENDER_RULES)
    _set_torch_threads(cfg)
    render_from_cfg(cfg)


def _set_torch_threads(cfg: DictConfig) -> None:
    # torch_threads=1 where several jobs share the cores, as recipes.train takes it (null: torch's default)
    if cfg.get("torch_threads"):
        import torch

        torch.set_num_threads(int(cfg.torch_threads))


def run_collect(cfg: DictConfig) -> dict:
    """Record transitions for a forward model (``torchhand-collect out=data/explore frames=100000``);
    the same command again completes a dataset a kill cut short."""
    from torchhand.training.collect import collect_from_cfg

    return collect_from_cfg(cfg)


def run_train_fm(cfg: DictConfig) -> float:
    """Train a forward model (``torchhand-train-fm dataset=PATH latent_dim=40``); return its
    validation loss, for Hydra sweepers."""
    from torchhand.training.forward_model import train_forward_model
    from torchhand.training.schema import TRAIN_FM_RULES, validate

    validate(cfg, TRAIN_FM_RULES)
    return train_forward_model(cfg)["val_loss"]


def run_experiment_job(cfg: DictConfig) -> None:
    """A thesis experiment end to end (``torchhand-experiment experiment=exp2_cube budget=short``);
    the same command again continues an interrupted one."""
    from hydra.core.hydra_config import HydraConfig

    from torchhand.experiments import run_experiment
    from torchhand.training.schema import validate

    validate(cfg)  # the shared overrides, before the first of many runs starts
    run_experiment(cfg, overrides=list(HydraConfig.get().overrides.task))


def run_tune(cfg: DictConfig) -> None:
    """An Optuna study (``torchhand-tune tune=lift_cube``); the same command resumes a killed one."""
    from torchhand.experiments.tune import run_study
    from torchhand.training.schema import validate

    if cfg.get("tune") is None:
        raise UserError("no study selected: pass tune=<name> (conf/tune/*.yaml: lift_cube, explore_cube, smoke)")
    validate(cfg)
    run_study(cfg)


def user_errors(name: str, job):
    """``job`` with the one error path every command shares: a :class:`~torchhand.errors.UserError`
    (a bad config value, path or name) is one line, ``<name>: <message>``, on stderr and exit
    status 2; a diverged run is its paragraph and exit status 1; anything else is a bug and keeps
    its traceback."""
    from torchhand.training.health import TrainingDiverged

    def checked(cfg: DictConfig):
        try:
            return job(cfg)
        except TrainingDiverged as err:  # one paragraph that says what to do, not a traceback
            print(f"\n{err}", file=sys.stderr)
            sys.exit(1)
        except UserError as err:
            print(f"{name}: {err}", file=sys.stderr)
            sys.exit(2)

    # Hydra names the job (hydra.job.name: its output paths, its log file) after the last part of
    # the task function's module, and unwraps __wrapped__ to find it; so no functools.wraps here,
    # and a module name that ends in the command's name. (Appending hydra.job.name=... to argv
    # instead broke Hydra's own flags after an override: `task=lift --cfg job`.)
    checked.__module__ = f"{__name__}.{name}"
    checked.__name__ = checked.__qualname__ = getattr(job, "__name__", name)
    checked.__doc__ = job.__doc__
    return checked


def argv_entry(name: str, job):
    """``job(argv)`` of a recipe that takes plain arguments (``recipes.summarize``, ``recipes.plot``,
    ``recipes.demo``) with the error path the Hydra commands share: a :class:`~torchhand.errors.UserError`
    is one line, ``<name>: <message>``, on stderr and exit status 2.

    Examples:
        >>> def job(argv):
        ...     raise UserError(f"no directory {argv[0]}")
        >>> argv_entry("plot", job)(["nope"])
        Traceback (most recent call last):
          ...
        SystemExit: 2
    """

    def main(argv: list[str] | None = None):
        try:
            return job(sys.argv[1:] if argv is None else list(argv))
        except UserError as err:
            print(f"{name}: {err}", file=sys.stderr)
            sys.exit(2)

    main.__doc__ = job.__doc__
    return main


def check_config_groups(overrides: list[str], conf_dir: Path) -> None:
    """Refuse an override that chooses an option a config group does not have (``task=lfit``), with
    the options it does have, before Hydra composes anything (Hydra reports it as a failure, exit
    status 1, with a traceback-like dump of the search path).

    Examples:
        >>> from torchhand.conf import CONF_DIR
        >>> check_config_groups(["task=lift", "seed=3", "algo.epochs=2"], CONF_DIR)
        >>> check_config_groups(["task=lfit"], CONF_DIR)
        Traceback (most recent call last):
          ...
        torchhand.errors.UserError: task=lfit: no such task (did you mean lift?); choose one of: explore, lift, rotate, stabilize
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    for text in overrides:
        try:
            override = parser.parse_override(text)
            group = override.key_or_group
            folder = conf_dir / group
            if group.split("/")[0] == "hydra" or not folder.is_dir() or override.is_delete():
                continue  # Hydra's own groups (launchers, sweepers) live in its plugins, not in conf/
            values = list(override.sweep_string_iterator()) if override.is_sweep_override() else [override.value()]
        except HydraException:
            continue  # a malformed override, a flag's value or a range sweep: Hydra itself reports what is wrong
        options = sorted({p.stem for p in folder.glob("*.yaml")} | set(stored_options(group)))
        for value in values:
            if isinstance(value, str) and value not in options and not any(ch in value for ch in "*?$"):
                close = difflib.get_close_matches(value, options, n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise UserError(f"{group}={value}: no such {group}{hint}; choose one of: {', '.join(options)}")


def with_study(argv: list[str]) -> list[str]:
    """``argv`` with ``study=<dir>`` replaced by the study's best trial's overrides, placed before
    the user's own overrides so that any of them (``seed=1``, ``total_frames=700000``) wins, and
    inside their run of arguments so that Hydra's flags keep working wherever they stand.

    Examples:
        >>> import tempfile
        >>> d = Path(tempfile.mkdtemp())
        >>> _ = (d / "best_overrides.txt").write_text("task=lift algo.epochs=3\\n")
        >>> with_study(["seed=1", f"study={d}", "--cfg", "job"])
        ['task=lift', 'algo.epochs=3', 'seed=1', '--cfg', 'job']
        >>> with_study(["seed=1"])
        ['seed=1']
    """
    studies = [i for i, a in enumerate(argv) if a.startswith("study=")]
    if not studies:
        return argv
    if len(studies) > 1:
        raise UserError("study= given twice: train from one study's best trial at a time")
    from torchhand.experiments.tune import study_overrides

    value = argv[studies[0]].partition("=")[2]
    if not value or value == "null":
        return [a for i, a in enumerate(argv) if i != studies[0]]
    best = study_overrides(value)
    rest = [a for i, a in enumerate(argv) if i != studies[0]]
    print(f"study={value}: the best trial's overrides: {' '.join(best)}", file=sys.stderr)
    first = next((i for i, a in enumerate(rest) if "=" in a and not a.startswith("-")), None)
    if first is None:  # no other override: at the end, after any flags
        return rest + best
    return rest[:first] + best + rest[first:]


def _conf_dir(config_path: str) -> Path:
    """The directory behind ``config_path``: a path, or ``pkg://torchhand.conf[.sub]``."""
    if config_path.startswith("pkg://"):
        package, _, sub = config_path.removeprefix("pkg://").partition(".")
        from importlib import resources

        return Path(str(resources.files(package))).joinpath(*filter(None, sub.split(".")))
    return Path(config_path)


def hydra_entry(job, config_path: str, config_name: str, job_name: str):
    """``job`` as a Hydra application reading ``config_name`` under ``config_path``, with Hydra's job
    name ``job_name`` (what Hydra would take from the script's file name: ``train``, not ``cli``)
    and the shared error path (:func:`user_errors`)."""
    import hydra

    app = hydra.main(version_base="1.3", config_path=config_path, config_name=config_name)(user_errors(job_name, job))

    def main():
        register_task_configs()  # the tasks registered since torchhand.conf was imported
        try:
            if job_name == "train":
                sys.argv[1:] = with_study(sys.argv[1:])
            check_config_groups([a for a in sys.argv[1:] if not a.startswith("-")], _conf_dir(config_path))
        except UserError as err:
            print(f"{job_name}: {err}", file=sys.stderr)
            sys.exit(2)
        if config_path in (PKG_CONF, str(CONF_DIR)):
            return app()
        with set_aside():  # another root (collect, evaluate, ...): the training config's stored groups are not its groups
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
    "collect": (run_collect, f"{PKG_CONF}.collection", "collect"),
    "train_fm": (run_train_fm, f"{PKG_CONF}.train_fm", "train_fm"),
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
collect = _console("collect")
train_fm = _console("train_fm")

__all__ = ["COMMANDS", "PKG_CONF", "argv_entry", "check_config_groups", "collect", "evaluate", "experiment", "hydra_entry", "render",
           "run_collect", "run_evaluate", "run_experiment_job", "run_render", "run_train", "run_train_fm", "run_tune", "train",
           "train_fm", "tune", "user_errors"]
