"""The run's own settings (seed, budget, start, cadences, collector, evaluation), typed once.

``train`` reads the env, fm and logger groups into :class:`~torchhand.training.EnvSettings`,
:class:`~torchhand.training.FMSettings` and :class:`~torchhand.training.LoggerSettings`, the algo
group into an :data:`~torchhand.training.algo_config.AlgoConfig`, and the rest of what it needs,
the config's top-level run keys with the ``collector`` and ``eval`` groups, into
:class:`RunSettings` (:func:`run_settings`): what the loop, its hooks, the checkpoints and the
evaluations read below ``train`` is these objects, never the config.

Examples:
    >>> s = RunSettings(total_frames=4096, run_dir="outputs/mine", seed=3)
    >>> s.checkpoint_every, s.collector.num_workers, s.eval_every_episodes
    (50000, 1, 32)
    >>> RunSettings(total_frames=0, run_dir="outputs/mine")
    Traceback (most recent call last):
      ...
    torchhand.training.schema.ConfigError: 1 config value is not allowed:
      total_frames=0: an integer >= 1 (frames to train), e.g. total_frames=700000
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace

from omegaconf import DictConfig, OmegaConf

from torchhand.errors import UserError
from torchhand.training.schema import RULES, problem, refuse


def _checked(settings, prefix: str, keys: Mapping[str, str] | None = None) -> None:
    """Refuse every field of ``settings`` that its config key's rule (:data:`~torchhand.training.schema.RULES`)
    does not allow, all at once, as ``validate`` does a config's."""
    found = []
    for f in fields(settings):
        key = (keys or {}).get(f.name, prefix + f.name)
        if key in RULES and not RULES[key].check(getattr(settings, f.name)):
            found.append(problem(key, getattr(settings, f.name), RULES[key]))
    refuse(found)


@dataclass(frozen=True)
class CollectorSettings:
    """The ``collector`` group (``conf/config.yaml``, same defaults): ``num_workers`` worker
    processes (1: collect in this process), on ``backend`` ``process`` or ``ray``; ``sync=False``
    keeps them collecting during the updates (docs/scaling.md)."""

    num_workers: int = 1
    backend: str = "process"
    sync: bool = True

    def __post_init__(self):
        _checked(self, "collector.")

    @property
    def in_process(self) -> bool:
        """Whether the envs live in this process (one synchronous collector): a task schedule and
        the obs normalization need that."""
        return self.num_workers <= 1 and self.sync


#: RunSettings' fields whose config key is not their name
_KEYS = {"video": "eval.video", "video_episodes": "eval.video_episodes"}


@dataclass(frozen=True)
class RunSettings:
    """What a training run reads of its config besides the env, fm, logger and algo groups, read
    once (:func:`run_settings`) or written by hand.

    The fields are the top-level keys of ``conf/config.yaml`` that ``train`` reads (same defaults;
    ``total_frames`` and ``run_dir`` have none: the task's budget and Hydra's directory;
    ``stop_frames``, where the run stops before ``total_frames``: :attr:`end`), with
    ``collector`` (the group, :class:`CollectorSettings`), ``video`` and ``video_episodes`` (the
    ``eval`` group's ``eval.video`` and ``eval.video_episodes``) and ``schedule`` (the task's
    ``task.train_options.schedule``, which the loop applies: not an env option). A value the
    config's rules (:mod:`torchhand.training.schema`) do not allow is refused, naming its key.

    ``config`` and ``config_yaml`` are the resolved config itself, as a dict and as the YAML
    text: not settings, but what the run records (a checkpoint's ``meta.config``, which
    ``resume=true`` and ``check_same_recipe`` read back; the logger's config text and hparams).
    """

    total_frames: int
    run_dir: str
    stop_frames: int | None = None
    seed: int = 0
    device: str = "cpu"
    torch_threads: int | None = None
    eval_episodes: int = 20
    eval_every: int = 0
    eval_every_episodes: int = 32
    keep_best: bool = False
    max_skipped_updates: int = 50
    video: bool = False
    video_episodes: int = 1
    checkpoint_every: int = 50000
    log_every: int = 1
    resume: bool = False
    checkpoint: str | None = None
    init_from: str | None = None
    init_widen: bool = False
    progress: bool = True
    collect: bool = False
    collector: CollectorSettings = field(default_factory=CollectorSettings)
    schedule: dict | None = None
    config: dict = field(default_factory=dict, repr=False)
    config_yaml: str = field(default="", repr=False)

    def __post_init__(self):
        _checked(self, "", _KEYS)
        found = []
        if not isinstance(self.device, str) or not self.device:
            found.append(f"device={self.device!r}: a torch device name (where the collector puts its batches), e.g. device=cpu")
        if not isinstance(self.run_dir, str) or not self.run_dir:
            found.append(f"run_dir={self.run_dir!r}: the run's directory, e.g. run_dir=outputs/mine")
        for key in ("checkpoint", "init_from"):
            value = getattr(self, key)
            if value is not None and (not isinstance(value, str) or not value):
                found.append(f"{key}={value!r}: a checkpoint's path, zoo:<name> or null, e.g. {key}=zoo:lift-cube")
        if self.schedule is not None and not isinstance(self.schedule, Mapping):
            found.append(f"task.train_options.schedule={self.schedule!r}: {{name: {{start, end, frames}}}} or null, "
                         "e.g. {weights.drop: {start: 0, end: -10, frames: 200000}}")
        if isinstance(self.stop_frames, int) and isinstance(self.total_frames, int) and self.stop_frames > self.total_frames:
            found.append(f"stop_frames={self.stop_frames} is beyond total_frames={self.total_frames}: the run would never "
                         f"stop early; give stop_frames <= total_frames (or null to train to total_frames)")
        if self.keep_best is True and not self.eval_every:
            found.append("keep_best=true picks the best of the intermediate evaluations, and there are none: "
                         "set eval_every=N (frames between them, e.g. eval_every=50000) or drop keep_best")
        if not isinstance(self.collector, CollectorSettings):
            found.append(f"collector={self.collector!r}: the collector group (CollectorSettings)")
        refuse(found)

    @property
    def end(self) -> int:
        """The frame count this run trains to: ``stop_frames`` where given, else ``total_frames``.

            >>> RunSettings(total_frames=2000000, stop_frames=1597440, run_dir="outputs/spin").end
            1597440
        """
        return self.total_frames if self.stop_frames is None else self.stop_frames

    @property
    def update_threads(self) -> int:
        """The torch thread count of the gradient updates: ``torch_threads``, else every core (what
        decides whether a rerun reproduces bit for bit; provenance records it)."""
        return int(self.torch_threads or os.cpu_count() or 1)

    def replace(self, **changes) -> RunSettings:
        """A copy with ``changes`` (checked again)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class _EvalGroup:
    """The ``eval`` group's keys (RunSettings' ``video`` and ``video_episodes``)."""

    video: bool = False
    video_episodes: int = 1


def _group(cfg: DictConfig, name: str, cls) -> dict:
    """The ``name`` group's values, refusing a key ``cls`` has no field for (it would otherwise be
    dropped without a word)."""
    node = cfg.get(name)
    values = {} if node is None else OmegaConf.to_container(node, resolve=True)
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise UserError(f"{name}: unknown keys {unknown}; the {name} group's keys are {known}")
    return values


def _path(value):
    return os.fspath(value) if isinstance(value, os.PathLike) else value


def run_settings(cfg: DictConfig | RunSettings) -> RunSettings:
    """A run's config as :class:`RunSettings` (the one place that reads its run keys and its
    ``collector`` and ``eval`` groups); typed settings are returned as they are. A key of those two
    groups that no field holds is refused, naming the known ones; a key the config lacks (an older
    run's config) keeps the default. ``cfg`` must resolve (``train`` reads it after ``fit_budget``)."""
    if isinstance(cfg, RunSettings):
        return cfg
    collector = CollectorSettings(**_group(cfg, "collector", CollectorSettings))
    evaluation = _group(cfg, "eval", _EvalGroup)
    train_options = cfg.task.get("train_options") if "task" in cfg else None
    schedule = None if not train_options else train_options.get("schedule")
    defaults = {f.name: f.default for f in fields(RunSettings)}

    def top(key):
        value = cfg.get(key)
        return defaults[key] if value is None else value

    return RunSettings(
        total_frames=cfg.total_frames,
        run_dir=_path(cfg.run_dir),
        stop_frames=cfg.get("stop_frames"),
        seed=cfg.seed,
        device=top("device"),
        torch_threads=cfg.get("torch_threads"),
        eval_episodes=top("eval_episodes"),
        eval_every=top("eval_every"),
        eval_every_episodes=top("eval_every_episodes"),
        keep_best=top("keep_best"),
        max_skipped_updates=top("max_skipped_updates"),
        video=evaluation.get("video", defaults["video"]),
        video_episodes=evaluation.get("video_episodes", defaults["video_episodes"]),
        checkpoint_every=top("checkpoint_every"),
        log_every=top("log_every"),
        resume=top("resume"),
        checkpoint=_path(cfg.get("checkpoint")),
        init_from=_path(cfg.get("init_from")),
        init_widen=top("init_widen"),
        progress=top("progress"),
        collect=top("collect"),
        collector=collector,
        schedule=OmegaConf.to_container(schedule, resolve=True) if isinstance(schedule, DictConfig) else schedule,
        config=OmegaConf.to_container(cfg, resolve=True),
        config_yaml=OmegaConf.to_yaml(cfg),
    )


__all__ = ["CollectorSettings", "RunSettings", "run_settings"]
