"""Run a thesis experiment (conf/experiment/*.yaml) end to end: train, chain, evaluate, report.

An experiment config is a ``# @package _global_`` file of the training config with a ``plan`` node:

- ``kind: runs``: every entry of ``plan.runs`` (a name -> training overrides) for every seed;
- ``kind: curriculum``: every entry trained through ``plan.curriculum`` (objects, one period each,
  ``plan.period_frames`` frames), each period starting from the previous period's policy
  (``init_from``);
- ``kind: forward_model``: ``recipes.train_fm`` over ``plan.grid`` on the transitions that another
  experiment's runs recorded (``plan.data_from``, ``plan.data_run``);
- ``kind: stages``: every run (for every object of ``plan.objects``) trained through the stages of
  ``plan.stages`` (a name -> training overrides, in order), each stage starting from the previous
  stage's ``last.pt`` (``init_from``); a stage that stops early (``stop_frames``) hands on its
  policy at that frame. Each stage is reported as a run of its own, ``<run>.<stage>``.

After training, every trained model is evaluated on every object of ``plan.eval_objects`` (skipped
where its ``eval.json`` already has that object), then ``report.md`` / ``report.csv`` and the plots
are written. Every step is skipped when its output exists and resumed from its last checkpoint when
it was interrupted, so running the same command again continues an experiment where it stopped.

Layout: ``<experiment_dir>/<name>/<budget>/<run>/seed<k>/`` (curriculum: ``.../seed<k>/p<i>_<object>/``;
stages: ``<run>.<stage>/seed<k>/``).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf

from torchhand.conf import CONF_DIR  # the package's configs (conf/ in a clone links there)

KINDS = ("runs", "curriculum", "forward_model", "stages")
#: command-line keys of recipes.experiment that must not reach the training runs
EXPERIMENT_KEYS = ("budget", "seeds", "experiment_dir", "only")


@dataclass
class Job:
    """One training run of an experiment."""

    run: str
    seed: int
    dir: Path
    overrides: list[str]
    frames: int
    object: str
    period: int | None = None
    init_from: Path | None = None
    label: str = ""
    extra: dict = field(default_factory=dict)
    stop_frames: int | None = None  # a stage that stops early: its stop_frames, scaled with the budget

    @property
    def done(self) -> bool:
        return (self.dir / "eval.json").is_file()

    @property
    def checkpoint(self) -> Path:
        return self.dir / "checkpoints" / "last.pt"


@contextlib.contextmanager
def _hydra(config_dir: Path):
    """Compose configs with Hydra: inside a running app its instance is reused, else one is made."""
    if GlobalHydra.instance().is_initialized():
        yield
    else:
        with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
            yield


def experiment_root(cfg: DictConfig) -> Path:
    return Path(cfg.experiment_dir) / cfg.plan.name / cfg.budget


def _budget(cfg: DictConfig) -> DictConfig:
    if cfg.budget not in cfg.budgets:
        raise ValueError(f"budget={cfg.budget!r}: choose one of {', '.join(cfg.budgets)} (see conf/config.yaml budgets)")
    return cfg.budgets[cfg.budget]


def _frames(cfg: DictConfig, full: int) -> int:
    budget = _budget(cfg)
    if budget.get("frames"):
        return int(budget.frames)
    return max(1, int(math.ceil(full * float(budget.fraction))))


def _user_overrides(overrides: list[str]) -> list[str]:
    """The command line minus the experiment's own keys (they pick the plan, not a run's config)."""
    return [o for o in overrides if o.split("=", 1)[0].lstrip("+~") not in EXPERIMENT_KEYS]


def plan_jobs(cfg: DictConfig, overrides: list[str] = ()) -> list[Job]:
    """Every training run of a ``runs`` or ``curriculum`` experiment, in execution order."""
    plan = cfg.plan
    if plan.kind not in KINDS:
        raise ValueError(f"plan.kind={plan.kind!r}: choose one of {KINDS}")
    root = experiment_root(cfg)
    budget = _budget(cfg)
    base = [*_user_overrides(list(overrides)), *budget.get("overrides", [])]
    only = list(cfg.get("only") or [])
    unknown = [r for r in only if r not in plan.runs]
    if unknown:
        raise ValueError(f"only={unknown}: {cfg.plan.name} has runs {list(plan.runs)}")
    jobs = []
    for seed in seed_list(cfg.seeds):
        for run, run_overrides in plan.runs.items():
            if only and run not in only:
                continue
            common = [*base, *run_overrides, f"seed={seed}", f"eval_episodes={budget.eval_episodes}", "progress=false"]
            if plan.kind == "stages":
                jobs += _stage_jobs(cfg, root, run, seed, common)
            elif plan.kind == "runs":
                for obj in plan.get("objects", [cfg.object.name]):
                    # with plan.objects, every run is named after its object, whichever subset a
                    # command runs (plan.objects=[egg] now and all three later share directories)
                    name = f"{run}_{obj}" if plan.get("objects") else run
                    full = int(_checked(common + [f"object={obj}"], plan.name, name, seed).total_frames)
                    jobs.append(Job(run=name, seed=seed, dir=root / name / f"seed{seed}", object=obj,
                                    overrides=common + [f"object={obj}"], frames=_frames(cfg, full), label=name))
            else:
                previous = None
                counts: dict[str, int] = {}
                for i, obj in enumerate(plan.curriculum):
                    counts[obj] = counts.get(obj, 0) + 1
                    label = f"{obj.capitalize()}{counts[obj]}"
                    _checked(common + [f"object={obj}"], plan.name, f"{run} ({label})", seed)
                    job_dir = root / run / f"seed{seed}" / f"p{i}_{obj}"
                    jobs.append(Job(run=run, seed=seed, dir=job_dir, object=obj, period=i, init_from=previous, label=label,
                                    overrides=common + [f"object={obj}"], frames=_frames(cfg, int(plan.period_frames))))
                    previous = job_dir / "checkpoints" / "last.pt"
    if plan.get("equal_frames"):
        _equalize_frames(jobs)
    return jobs


def _stage_jobs(cfg: DictConfig, root: Path, run: str, seed: int, common: list[str]) -> list[Job]:
    """``kind: stages``: ``run``'s stages for every object, chained by ``init_from``. A stage's
    ``stop_frames`` scales with the budget as its ``total_frames`` does (budget=short stops a 2M
    stage meant to stop at 1.6M at 160k of 200k)."""
    plan = cfg.plan
    if not plan.get("stages"):
        raise ValueError(f"{plan.name}: kind: stages needs plan.stages (a stage name -> overrides, in order)")
    jobs = []
    for obj in plan.get("objects", [cfg.object.name]):
        base = f"{run}_{obj}" if plan.get("objects") else run
        previous = None
        for i, (stage, stage_overrides) in enumerate(plan.stages.items()):
            name = f"{base}.{stage}"
            overrides = [*common, *stage_overrides, f"object={obj}"]
            composed = _checked(overrides, plan.name, name, seed)
            full = int(composed.total_frames)
            frames = _frames(cfg, full)
            stop = composed.get("stop_frames")
            if stop is not None:  # run_job passes the scaled value instead of the stage's own
                stop = max(1, min(frames, int(round(int(stop) * frames / full))))
                overrides = [o for o in overrides if o.split("=", 1)[0].lstrip("+") != "stop_frames"]
            job_dir = root / name / f"seed{seed}"
            jobs.append(Job(run=name, seed=seed, dir=job_dir, object=obj, period=i, init_from=previous, label=name,
                            overrides=overrides, frames=frames, stop_frames=stop))
            previous = job_dir / "checkpoints" / "last.pt"
    return jobs


def _fitted_total(job: Job, frames: int) -> int:
    """The frames ``job`` would really train for a budget of ``frames`` (whole collector batches)."""
    from torchhand.training.config import fit_budget

    with _hydra(CONF_DIR):
        # run_dir only so that the config resolves (outside a Hydra app there is no output dir)
        cfg = compose("config", overrides=[*job.overrides, f"total_frames={frames}", f"run_dir={job.dir}"])
    return int(fit_budget(cfg)[0].total_frames)


def _equalize_frames(jobs: list[Job]) -> None:
    """``plan.equal_frames``: runs given the same budget (per seed) train exactly the same frames.

    Each algorithm rounds its budget up to whole collector batches (PPO 4096 frames, SAC 1024), so
    a comparison on equal frames needs a budget that is a whole number of batches for every run of
    the group: the smallest one at or above the budget that every run keeps unchanged.
    """
    groups: dict[tuple[int, int], list[Job]] = {}
    for job in jobs:
        groups.setdefault((job.seed, job.frames), []).append(job)
    for group in groups.values():
        target = max(_fitted_total(job, group[0].frames) for job in group)
        for _ in range(16):  # converges in one or two rounds (batch sizes only shrink for tiny budgets)
            totals = {_fitted_total(job, target) for job in group}
            if totals == {target}:
                break
            target = max(totals)
        else:
            raise RuntimeError(f"no common frame count for {[j.run for j in group]} near {group[0].frames}")
        for job in group:
            job.frames = target


def seed_list(seeds) -> list[int]:
    """``seeds=4`` means seeds 0-3; ``seeds=[2,3]`` exactly those (two processes can then share an
    experiment's seeds, each with its own cores: they never run the same job)."""
    if isinstance(seeds, int) and not isinstance(seeds, bool) and seeds >= 1:
        return list(range(seeds))
    if OmegaConf.is_list(seeds) or isinstance(seeds, (list, tuple)):
        values = list(seeds)
        if values and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in values):
            return sorted(set(values))
    raise ValueError(f"seeds={seeds!r}: give a count (seeds=4 runs seeds 0-3) or a list of seeds >= 0 (seeds=[2,3])")


def _composed(overrides: list[str]) -> DictConfig:
    with _hydra(CONF_DIR):
        return compose("config", overrides=[o for o in overrides if not o.startswith("hydra")])


def _checked(overrides: list[str], experiment: str, run: str, seed: int) -> DictConfig:
    """One job's composed config, validated when the experiment is planned: a wrong value in its
    last run fails the command at once, not after hours of the runs before it."""
    from torchhand.training.schema import ConfigError, validate

    cfg = _composed(overrides)
    try:
        validate(cfg)
    except ConfigError as err:
        raise ConfigError(f"{experiment}, run {run!r} (seed {seed}), checked before any run trains: {err}") from None
    return cfg


def run_job(job: Job) -> None:
    """Train one job (or resume it after an interruption); nothing to do when it finished."""
    from torchhand.training import train

    if job.done:
        return
    overrides = [*job.overrides, f"total_frames={job.frames}", f"run_dir={job.dir}"]
    if job.stop_frames is not None:
        overrides.append(f"stop_frames={job.stop_frames}")
    if job.checkpoint.is_file():
        overrides.append("resume=true")
    elif job.init_from is not None:
        if not job.init_from.is_file():
            raise FileNotFoundError(f"{job.label or job.run} (seed {job.seed}) starts from {job.init_from}, which does "
                                    f"not exist: the run before it in the chain has not finished")
        overrides.append(f"init_from={job.init_from}")
    with _hydra(CONF_DIR):
        cfg = compose("config", overrides=overrides)
    _record_overrides(job.dir, overrides)
    print(f"\n##### {job.dir}  ({job.frames} frames)", flush=True)
    train(cfg)


def _record_overrides(run_dir: Path, overrides: list[str]) -> None:
    """Where ``recipes.train`` has Hydra's record of its overrides (``.hydra/overrides.yaml``), a job
    gets the same: an interrupted job prints a resume command that needs no experiment around it
    (``train.resume_command`` reads it)."""
    from torchhand.atomic import write_text_atomic

    kept = [o for o in overrides if not o.startswith("resume=")]  # init_from stays: a job killed before its first checkpoint restarts from it
    record = Path(run_dir) / ".hydra" / "overrides.yaml"
    record.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(record, OmegaConf.to_yaml(OmegaConf.create(kept)))


def evaluate_jobs(cfg: DictConfig, jobs: list[Job]) -> None:
    """Every trained model on every object of ``plan.eval_objects`` (already evaluated ones skipped)."""
    from torchhand.training import evaluate_checkpoint
    from torchhand.training.policy import EVAL_SEED_OFFSET

    episodes = int(_budget(cfg).eval_episodes)
    for job in jobs:
        done = json.loads((job.dir / "eval.json").read_text()).get("results", {})
        for obj in cfg.plan.get("eval_objects", []):
            if obj not in done:
                # the random baseline does not depend on the model: once per object, on the first period's
                evaluate_checkpoint(job.checkpoint, object=obj, episodes=episodes, seed=int(cfg.seed) + EVAL_SEED_OFFSET,
                                    random=not job.period)


def run_forward_model_grid(cfg: DictConfig) -> list[Path]:
    """``kind: forward_model``: the train_fm grid on another experiment's recorded transitions."""
    from torchhand.training.forward_model import summarize_fm, train_forward_model

    plan = cfg.plan
    root = experiment_root(cfg)
    source = Path(cfg.experiment_dir) / plan.data_from / cfg.budget / plan.data_run
    datasets = sorted(str(p) for p in source.rglob("transitions") if (p / "meta.json").is_file())
    if not datasets:
        raise FileNotFoundError(
            f"{plan.name} trains on the transitions {plan.data_from} records in {source}, and there are none: run "
            f"`python -m recipes.experiment experiment={plan.data_from} budget={cfg.budget}` first"
        )
    outs = []
    grid = {k: list(v) for k, v in plan.grid.items()}
    for values in itertools.product(*grid.values()):
        point = dict(zip(grid, values))
        out = root / _point_name(point)
        outs.append(out)
        if (out / "metrics.json").is_file():
            continue
        # train_fm's own config root, read as a file (it is not a group of the training config)
        fm_cfg = OmegaConf.load(CONF_DIR / "train_fm" / "train_fm.yaml")
        fm_cfg.pop("hydra")
        fm_cfg.merge_with({"dataset": datasets, "out_dir": str(out), "max_epochs": int(_budget(cfg).fm_max_epochs),
                           "progress": False, "seed": int(cfg.seed), **point, **dict(plan.get("train_fm", {}))})
        train_forward_model(fm_cfg)
    summarize_fm(root)
    return outs


def _point_name(point: dict) -> str:
    """A forward-model grid point's directory name, e.g. ``batch_size256_latent_dim40``."""
    return "_".join(f"{k}{v}" for k, v in point.items())


def chosen_forward_model(cfg: DictConfig) -> Path:
    """The forward model an ``fm_from`` experiment uses: the ``chosen`` point of that grid."""
    with _hydra(CONF_DIR):
        source = compose("config", overrides=[f"experiment={cfg.plan.fm_from}"])
    return Path(cfg.experiment_dir) / cfg.plan.fm_from / cfg.budget / _point_name(source.plan.chosen) / "forward_model.pt"


def run_experiment(cfg: DictConfig, overrides: list[str] = ()) -> Path:
    """Run (or continue) the experiment ``cfg.plan`` describes; returns its directory."""
    from torchhand.experiments.plots import plot_experiment
    from torchhand.experiments.report import write_report

    if "plan" not in cfg or cfg.plan is None:
        raise ValueError("no experiment selected: pass experiment=<name> (conf/experiment/*.yaml: exp1_ppo_vs_sac ... exp6_synergies)")
    root = experiment_root(cfg)
    root.mkdir(parents=True, exist_ok=True)
    (root / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    if cfg.plan.kind == "forward_model":
        run_forward_model_grid(cfg)
    else:
        overrides = list(overrides)
        if cfg.plan.get("fm_from"):
            path = chosen_forward_model(cfg)
            if not path.is_file():
                raise FileNotFoundError(
                    f"{cfg.plan.name} uses the forward model of {cfg.plan.fm_from} ({path}), which does not exist yet: "
                    f"run `python -m recipes.experiment experiment={cfg.plan.fm_from} budget={cfg.budget}` first"
                )
            overrides += ["fm=on", f"fm.checkpoint={path}"]
        jobs = plan_jobs(cfg, overrides)
        for job in jobs:
            run_job(job)
        evaluate_jobs(cfg, jobs)
        write_report(cfg, jobs, root)
    plot_experiment(root)
    print(f"\nexperiment {cfg.plan.name} ({cfg.budget}) in {root}")
    return root
