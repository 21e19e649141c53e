"""Hyperparameter studies with Optuna: each trial one ``train(cfg)``, pruned on its intermediate
evaluations, the study in SQLite so that a killed study resumes and two processes share one.

A study is a ``conf/tune/<name>.yaml`` node (``cfg.tune``): the fixed overrides every trial gets, the
frames per trial, the intermediate evaluations (``eval_every``, ``eval_episodes``), the number of
trials and the search space, one entry per config key::

    space:
      algo.optimizer.lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
      algo.epochs: {type: int, low: 3, high: 15}
      synergy: {type: categorical, choices: [adhoc, full20, human]}   # a config group

Optuna is used directly, not through Hydra's Optuna sweeper plugin: that plugin pins optuna < 3
and cannot prune. Layout: ``<tune_dir>/<name>/study.db`` (the study), ``trial_<k>/`` (each trial's
run directory), and at the end ``best.yaml``, ``best_overrides.txt``, ``top_trials.md``,
``history.png``, ``importances.png``.
"""

from __future__ import annotations

import datetime
import os
import shlex
import socket
import time
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf

from torchhand.errors import UserError
from torchhand.experiments.runner import CONF_DIR, _hydra

KINDS = ("float", "int", "categorical")
#: config groups a search can choose between (conf/<group>/*.yaml)
CONF_GROUPS = ("synergy", "algo", "env", "fm", "object", "task")


class SearchSpaceError(UserError):
    """A search-space entry that names no config key, or a range its type cannot take."""


def _group_options(group: str) -> list[str]:
    from hydra.core.global_hydra import GlobalHydra

    with _hydra(CONF_DIR):
        return sorted(GlobalHydra.instance().config_loader().get_group_options(group))


def validate_space(space: DictConfig, base: DictConfig) -> None:
    """Fail before the first trial on an entry that names no key of ``base`` (the composed training
    config) or asks for values its type cannot take; the message names the entry."""
    if not space:
        raise SearchSpaceError("tune.space is empty: give at least one config key to search")
    for key, spec in space.items():
        where = f"tune.space[{key!r}]"
        kind = spec.get("type")
        if kind not in KINDS:
            raise SearchSpaceError(f"{where}: type={kind!r}; choose one of {KINDS}")
        options = _group_options(key) if "." not in key and key in CONF_GROUPS else None
        if options is not None:
            if kind != "categorical":
                raise SearchSpaceError(f"{where}: {key} is a config group; search it with type: categorical")
            bad = [c for c in spec.choices if str(c) not in options]
            if bad:
                raise SearchSpaceError(f"{where}: {bad} are not in the {key} group; it has {options}")
            continue
        current = OmegaConf.select(base, key, default="<missing>")
        if isinstance(current, str) and current == "<missing>":
            raise SearchSpaceError(f"{where}: the training config has no key {key!r} (check the spelling, e.g. algo.optimizer.lr)")
        if kind == "categorical":
            choices = list(spec.get("choices") or [])
            if not choices:
                raise SearchSpaceError(f"{where}: a categorical entry needs choices: [...]")
            for c in choices:
                _check_type(where, key, current, _parse(c))
            continue
        low, high = spec.get("low"), spec.get("high")
        if not isinstance(low, (int, float)) or not isinstance(high, (int, float)) or isinstance(low, bool) or not low < high:
            raise SearchSpaceError(f"{where}: needs numbers low < high, got low={low!r}, high={high!r}")
        if spec.get("log") and low <= 0:
            raise SearchSpaceError(f"{where}: log: true needs low > 0, got {low}")
        if kind == "int" and not (float(low).is_integer() and float(high).is_integer()):
            raise SearchSpaceError(f"{where}: type int needs whole bounds, got {low}, {high}")
        _check_type(where, key, current, int(low) if kind == "int" else float(low))


def _parse(choice):
    """A choice written as a string in YAML (``"[256,256]"``) means the value it spells."""
    import yaml

    if isinstance(choice, str) and choice.startswith("["):
        return yaml.safe_load(choice)
    return choice


def _check_type(where: str, key: str, current, value) -> None:
    """``value`` must be of the kind ``current`` (the config's value) is: bool, int, float or a list."""
    if isinstance(current, bool) or current is None:
        ok = isinstance(value, bool) if isinstance(current, bool) else True
    elif isinstance(current, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(current, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif isinstance(current, (list, ListConfig)):
        ok = isinstance(value, list)
    else:
        ok = isinstance(value, type(current))
    if not ok:
        raise SearchSpaceError(
            f"{where}: {value!r} cannot be a value of {key} (now {current!r}, a {type(current).__name__})"
        )


def suggest(trial, space: DictConfig) -> list[str]:
    """The trial's values as Hydra overrides, in the order of the space."""
    overrides = []
    for key, spec in space.items():
        if spec.type == "float":
            value = trial.suggest_float(key, float(spec.low), float(spec.high), log=bool(spec.get("log", False)))
        elif spec.type == "int":
            value = trial.suggest_int(key, int(spec.low), int(spec.high), log=bool(spec.get("log", False)))
        else:
            choices = [c if isinstance(c, (bool, int, float, str)) or c is None else str(c) for c in spec.choices]
            value = trial.suggest_categorical(key, choices)
        overrides.append(f"{key}={_override_value(value)}")
    return overrides


def _override_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value).replace(" ", "")


def study_dir(cfg: DictConfig) -> Path:
    return Path(cfg.tune_dir) / cfg.tune.name


# A trial's process records its host and pid first thing, milliseconds after Optuna creates the
# trial; one killed in between leaves a RUNNING trial that names no process. Past this age such a
# trial was never taken up (generous, for workers on other machines whose clocks differ).
UNCLAIMED_AFTER_S = 600.0


def _fail_orphans(study, unclaimed_after_s: float = UNCLAIMED_AFTER_S) -> int:
    """Trials left RUNNING by a process of this machine that no longer exists (killed), or by a
    process that never recorded itself and started them over ``unclaimed_after_s`` ago, become
    FAIL, so a resumed study neither counts nor waits on them; another live process's trials stay."""
    from optuna.trial import TrialState

    host, failed, now = socket.gethostname(), 0, datetime.datetime.now()
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        pid = t.user_attrs.get("pid")
        killed = t.user_attrs.get("host") == host and pid is not None and not _alive(int(pid))
        unclaimed = pid is None and t.datetime_start is not None and \
            (now - t.datetime_start).total_seconds() > unclaimed_after_s
        if killed or unclaimed:
            study.tell(t.number, state=TrialState.FAIL)
            failed += 1
    return failed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


PRUNERS = ("median", "threshold", "none")


def make_pruner(spec: DictConfig):
    """``median`` (the default: stop a trial whose intermediate value is worse than the median of the
    trials before it at the same frame count), ``threshold`` (below ``lower`` / above ``upper``),
    or ``none``."""
    import optuna

    kind = spec.get("type", "median")
    warmup = int(spec.get("n_warmup_steps", 0))
    if kind == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=int(spec.get("n_startup_trials", 5)), n_warmup_steps=warmup)
    if kind == "threshold":
        return optuna.pruners.ThresholdPruner(lower=spec.get("lower"), upper=spec.get("upper"), n_warmup_steps=warmup)
    if kind == "none":
        return optuna.pruners.NopPruner()
    raise SearchSpaceError(f"tune.pruner.type={kind!r}; choose one of {PRUNERS}")


def open_storage(db: Path, attempts: int = 30):
    """Optuna's SQLite storage of ``db``, created if it is new.

    Two processes that open a new database at the same moment race in Optuna's schema creation: its
    ``create_all`` checks for a table and then creates it, and both insert the schema version, so
    one of them fails with ``table already exists`` or a UNIQUE constraint (measured: 8 of 20 pairs).
    The schema is complete once one of them has won, so the loser opens it again. Without this, the
    second of two workers started together for one study (docs/tuning.md) dies at its start.
    """
    import optuna
    from sqlalchemy.exc import SQLAlchemyError

    url = f"sqlite:///{Path(db).resolve()}"
    for attempt in range(attempts):
        try:
            return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 60}})
        except (SQLAlchemyError, optuna.exceptions.StorageInternalError):
            if attempt == attempts - 1:
                raise
            time.sleep(0.05 * (attempt + 1))


def load_study(cfg: DictConfig):
    """The study of ``cfg.tune`` in ``<tune_dir>/<name>/study.db``, created or resumed."""
    import optuna

    root = study_dir(cfg)
    root.mkdir(parents=True, exist_ok=True)
    pruner = make_pruner(cfg.tune.pruner)
    storage = open_storage(root / "study.db")
    return optuna.create_study(
        study_name=cfg.tune.name, storage=storage, direction=cfg.tune.direction, load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=int(cfg.tune.seed) + os.getpid() % 1000), pruner=pruner,
    )


def trial_config(cfg: DictConfig, overrides: list[str], run_dir: Path) -> DictConfig:
    t = cfg.tune
    with _hydra(CONF_DIR):
        from hydra import compose

        return compose("config", overrides=[
            *t.overrides, *overrides, f"total_frames={int(t.frames)}", f"eval_every={int(t.eval_every)}",
            f"eval_every_episodes={int(t.eval_episodes)}", f"eval_episodes={int(t.eval_episodes)}",
            f"run_dir={run_dir}", "progress=false", f"seed={int(t.seed)}",
        ])


def run_study(cfg: DictConfig) -> Path:
    """Run (or resume, or join) the study ``cfg.tune`` until it holds ``n_trials`` finished trials
    (complete or pruned); then write its summary. Returns the study directory."""
    import optuna
    from optuna.study import MaxTrialsCallback
    from optuna.trial import TrialState

    from torchhand.tasks import TASKS
    from torchhand.training import train
    from torchhand.training.health import TrainingDiverged

    t = cfg.tune
    root = study_dir(cfg)
    base = trial_config(cfg, [], root / "_validate")
    validate_space(t.space, base)
    study = load_study(cfg)
    orphans = _fail_orphans(study)
    if orphans:
        print(f"{orphans} trial(s) of a killed process marked failed; the study goes on")
    metric = f"eval/trained/{TASKS[base.task.name].metric_key}_mean"

    def objective(trial) -> float:
        trial.set_user_attr("host", socket.gethostname())
        trial.set_user_attr("pid", os.getpid())
        overrides = suggest(trial, t.space)
        trial.set_user_attr("overrides", overrides)
        run_cfg = trial_config(cfg, overrides, root / f"trial_{trial.number:03d}")

        def report(frames: int, value: float) -> None:
            trial.report(value, step=frames)
            # The last evaluation comes at the end of the budget: pruning there would throw away
            # a finished trial's objective (the sampler learns from complete trials' values; in
            # the first explore study 3 of 11 trials ran their whole 80k frames and were pruned).
            if frames < int(run_cfg.total_frames) and trial.should_prune():
                raise optuna.TrialPruned(f"pruned at {frames} frames ({value:.4g})")

        return float(train(run_cfg, on_eval=report)[metric])

    done = (TrialState.COMPLETE, TrialState.PRUNED)
    left = int(t.n_trials) - len(study.get_trials(deepcopy=False, states=done))
    if left > 0:
        study.optimize(objective, callbacks=[MaxTrialsCallback(int(t.n_trials), states=done)], catch=(TrainingDiverged,),
                       gc_after_trial=True)
    write_summary(study, root, t)
    return root


def study_overrides(study: str | Path) -> list[str]:
    """The best trial's overrides of a study (``recipes.train study=<dir>``): its fixed overrides
    and the trial's values, as the study's ``best_overrides.txt`` lists them. ``study`` is the
    study's directory (``tune/<name>``) or that file.

    Examples:
        >>> import tempfile
        >>> d = Path(tempfile.mkdtemp())
        >>> _ = (d / "best_overrides.txt").write_text("task=lift synergy=full20 'algo.hidden_sizes=[64, 64]'\\n")
        >>> study_overrides(d)
        ['task=lift', 'synergy=full20', 'algo.hidden_sizes=[64, 64]']
    """
    path = Path(study)
    file = path / "best_overrides.txt" if path.is_dir() else path
    if not file.is_file():
        hint = ("the study has no complete trial yet (it writes best_overrides.txt when one completes)" if path.is_dir()
                else "pass a study's directory (tune/<name>, as recipes.tune writes it) or its best_overrides.txt")
        raise UserError(f"study={study}: no {file}; {hint}")
    try:
        overrides = shlex.split(file.read_text())
    except ValueError as err:
        raise UserError(f"study={study}: {file} is not a list of overrides ({err})") from None
    if not overrides or not all("=" in o for o in overrides):
        raise UserError(f"study={study}: {file} is not a list of key=value overrides")
    return overrides


def write_summary(study, root: Path, t: DictConfig, top: int = 10) -> None:
    """``best.yaml`` / ``best_overrides.txt`` (the best trial, ready to use), ``top_trials.md`` and
    Optuna's history and importance plots (matplotlib PNGs)."""
    from optuna.trial import TrialState

    from torchhand.atomic import write_text_atomic

    complete = [tr for tr in study.get_trials(deepcopy=False) if tr.state == TrialState.COMPLETE]
    if not complete:
        print("no complete trial yet: nothing to summarize")
        return
    sign = -1 if t.direction == "maximize" else 1
    ranked = sorted(complete, key=lambda tr: sign * tr.value)
    best = ranked[0]
    overrides = list(best.user_attrs.get("overrides", []))
    # shell-quoted (a value with a space stays one override): `recipes.train study=<dir>` and
    # `$(cat best_overrides.txt)` both read it back with shell rules
    write_text_atomic(root / "best_overrides.txt", shlex.join([*t.overrides, *overrides]) + "\n")
    write_text_atomic(root / "best.yaml", best_yaml(overrides, t, best))
    counts = {s.name.lower(): sum(tr.state == s for tr in study.get_trials(deepcopy=False)) for s in TrialState}
    lines = [f"# study {t.name}: {len(complete)} complete of {sum(counts.values())} trials "
             f"({', '.join(f'{k} {v}' for k, v in counts.items() if v)}), {int(t.frames)} frames each, "
             f"objective over {int(t.eval_episodes)} episodes", "",
             "| rank | trial | value | " + " | ".join(t.space) + " |", "|---|---|---|" + "---|" * len(t.space)]
    for rank, tr in enumerate(ranked[:top], 1):
        lines.append(f"| {rank} | {tr.number} | {tr.value:.4g} | " + " | ".join(_fmt(tr.params.get(k)) for k in t.space) + " |")
    write_text_atomic(root / "top_trials.md", "\n".join(lines) + "\n")
    _plots(study, root, len(complete))
    print("\n".join(lines))
    print(f"\nbest trial {best.number}: {best.value:.4g}\n  {root / 'best.yaml'}\n  overrides: {' '.join(overrides)}")


def best_yaml(overrides: list[str], t: DictConfig, best) -> str:
    """The best trial as a ``# @package _global_`` config: group choices as ``defaults`` overrides,
    values as nested keys. Copy its values into a config of your own; ``recipes.train study=<dir>`` trains with them directly."""
    import yaml

    groups, values = [], {}
    for item in overrides:
        key, value = item.split("=", 1)
        if "." not in key and key in CONF_GROUPS:
            groups.append({f"override /{key}": value})
            continue
        node = values
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = yaml.safe_load(value)
    head = (f"# @package _global_\n# best trial {best.number} of study {t.name}: {best.value:.6g} "
            f"({int(t.frames)} frames, {int(t.eval_episodes)} episodes); fixed: {' '.join(t.overrides)}\n")
    body = {"defaults": groups} if groups else {}
    body.update(values)
    return head + yaml.safe_dump(body, sort_keys=False)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def _plots(study, root: Path, n_complete: int) -> None:
    import warnings

    import matplotlib
    from optuna.exceptions import ExperimentalWarning

    warnings.filterwarnings("ignore", category=ExperimentalWarning)  # the matplotlib backend is "experimental" since v2.2

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna.visualization.matplotlib as ovm

    ax = ovm.plot_optimization_history(study)
    ax.figure.savefig(root / "history.png", dpi=100, bbox_inches="tight")
    plt.close(ax.figure)
    if n_complete >= 2:
        try:
            ax = ovm.plot_param_importances(study)
        except (RuntimeError, ValueError) as err:  # e.g. every trial drew the same values
            print(f"no importance plot: {err}")
        else:
            ax.figure.savefig(root / "importances.png", dpi=100, bbox_inches="tight")
            plt.close(ax.figure)


__all__ = ["SearchSpaceError", "load_study", "run_study", "suggest", "validate_space", "write_summary"]
