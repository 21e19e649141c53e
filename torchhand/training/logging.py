"""Run logging through TorchRL's loggers (``torchrl.record.loggers``), with the project's stable
scalar names whatever the backend.

``logger=`` picks the backend (conf/logger/*.yaml):

- ``tensorboard`` (default): event files in the run directory itself (``tensorboard --logdir
  <run_dir>``), a resumed run's curves purged past its checkpoint, the eval video as an animated
  image, the config as text and the final metrics as hparams;
- ``csv``: ``<run_dir>/csv/scalars/<name>.csv`` (``step,value`` rows), no extra dependency;
- ``wandb``: a W&B run (``logger.project``, ``group``, ``tags``, ``mode``: ``online``,
  ``offline`` (no network; ``wandb sync`` later) or ``disabled``), its files under
  ``<run_dir>/wandb``; a resumed run logs into the same W&B run;
- ``mlflow``: an MLflow run, by default in a local store in the run directory (the SQLite file
  ``<run_dir>/mlflow.db``, artifacts in ``<run_dir>/mlartifacts``: MLflow 3 refuses its old
  plain-file store); ``logger.tracking_uri`` for a server;
- ``none``: nothing.

Everything goes through :class:`RunLogger`, the one object the training loop talks to, so the
loop never branches on the backend.

Examples:
    >>> import tempfile, pathlib
    >>> run_dir = pathlib.Path(tempfile.mkdtemp())
    >>> logger = RunLogger(run_dir, backend="csv")
    >>> logger.scalars({"train/reward": 1.5}, step=2048)
    >>> logger.close()
    >>> (run_dir / "csv" / "scalars" / "train" / "reward.csv").read_text()
    '2048,1.5\\n'
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from torchhand.errors import UserError

#: the ``logger.backend`` choices
LOGGERS = ("tensorboard", "csv", "wandb", "mlflow", "none")
#: W&B run modes (``logger.mode``)
WANDB_MODES = ("online", "offline", "disabled")
_WANDB_ID_FILE = ".wandb_run_id"


def flat_config(cfg: DictConfig | Mapping) -> dict:
    """The resolved config as ``{"a/b": value}`` with TensorBoard-friendly values."""
    out = {}

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{prefix}{k}/" if prefix or k else k)
        else:
            key = prefix.rstrip("/")
            out[key] = node if isinstance(node, (int, float, str, bool)) else str(node)

    container = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    walk(container, "")
    return out


def _tensorboard_logger(run_dir: Path, purge_step: int | None):
    from torchrl.record.loggers import TensorboardLogger

    class RunDirTensorboardLogger(TensorboardLogger):
        """TorchRL's TensorBoard logger writing into the run directory itself (not a subfolder
        per experiment name, which every torchhand plot and test reads) and purging what a killed
        run wrote past the checkpoint it resumes from (SummaryWriter's ``purge_step``)."""

        def _create_experiment(self):
            from torch.utils.tensorboard import SummaryWriter

            return SummaryWriter(log_dir=self.log_dir, purge_step=purge_step or None)

    return RunDirTensorboardLogger(exp_name="", log_dir=str(run_dir))


def _purge_csv(root: Path, purge_step: int) -> None:
    """Drop the rows a killed run wrote past ``purge_step`` (what TensorBoard's purge does), each
    file rewritten atomically so a crash here loses nothing that was there."""
    from torchhand.atomic import write_text_atomic

    for path in root.rglob("*.csv"):
        rows = path.read_text().splitlines()
        kept = [r for r in rows if r and int(float(r.split(",", 1)[0])) <= purge_step]
        if len(kept) != len(rows):
            write_text_atomic(path, "".join(f"{r}\n" for r in kept))


def _check_backend(backend: str) -> None:
    if backend not in LOGGERS:
        raise ValueError(f"logger={backend!r}: choose one of {', '.join(LOGGERS)} (conf/logger/)")


def _check_wandb_mode(mode: str | None) -> None:
    if mode is not None and mode not in WANDB_MODES:
        raise ValueError(f"logger.mode={mode!r}: choose one of {', '.join(WANDB_MODES)}, or null for W&B's own choice")


def _wandb_logger(run_dir: Path, options: Mapping[str, Any], name: str, resuming: bool):
    from torchrl.record.loggers import WandbLogger

    os.environ.setdefault("WANDB_SILENT", "true")  # W&B's banner would interleave with the progress bar
    # No mode given: W&B decides (WANDB_MODE, as clusters set it, else online); passing "online"
    # explicitly would override a user's WANDB_MODE=offline and fail without an API key.
    mode = options.get("mode")
    _check_wandb_mode(mode)
    # One W&B run per torchhand run: its id is kept in the run directory, so resume=true (or a
    # preempted job started again) continues the same W&B run instead of opening a new one.
    id_file = run_dir / _WANDB_ID_FILE
    if resuming and id_file.exists():
        run_id = id_file.read_text().strip()
    else:
        run_id = uuid.uuid4().hex[:12]
        run_dir.mkdir(parents=True, exist_ok=True)
        id_file.write_text(run_id)
    tags = list(options.get("tags") or [])
    return WandbLogger(
        exp_name=name, offline=mode == "offline", save_dir=str(run_dir), id=run_id,
        project=options.get("project") or "torchhand", group=options.get("group"), tags=tags or None,
        log_env_packages=False, **({} if mode is None else {"mode": mode}),
    )


def _mlflow_logger(run_dir: Path, options: Mapping[str, Any], name: str):
    from torchrl.record.loggers import MLFlowLogger

    # MLflow 3 refuses its plain-file store ("maintenance mode"): the local default is a SQLite
    # file in the run directory, with the artifacts beside it (never MLflow's ./mlruns in the cwd).
    run_dir.mkdir(parents=True, exist_ok=True)
    uri = options.get("tracking_uri") or f"sqlite:///{(run_dir / 'mlflow.db').resolve()}"
    artifacts = (run_dir / "mlartifacts").resolve().as_uri()
    return MLFlowLogger(exp_name=options.get("experiment") or name, tracking_uri=uri, artifact_location=artifacts)


class RunLogger:
    """The run's logger: a TorchRL ``Logger`` chosen by ``backend``, or nothing for ``"none"``.

    Args:
        run_dir: the run directory (TensorBoard's log dir; where CSV, W&B and MLflow files go).
        enabled: ``False`` logs nothing, whatever ``backend`` says.
        purge_step: the frame count a resumed run starts from: TensorBoard and CSV drop what a
            killed run wrote after it, so curves continue cleanly.
        backend: one of :data:`LOGGERS`.
        options: the ``logger`` config group's other keys (W&B ``project``, ``group``, ``tags``,
            ``mode``; MLflow ``tracking_uri``, ``experiment``).
        name: the run's name in W&B / MLflow.
    """

    def __init__(
        self,
        run_dir: str | Path,
        enabled: bool = True,
        purge_step: int | None = None,
        *,
        backend: str = "tensorboard",
        options: Mapping[str, Any] | None = None,
        name: str | None = None,
    ):
        _check_backend(backend)
        run_dir = Path(run_dir)
        options = dict(options or {})
        name = name or run_dir.name
        self.backend = backend if enabled else "none"
        self.logger = None
        if self.backend == "tensorboard":
            self.logger = _tensorboard_logger(run_dir, purge_step)
        elif self.backend == "csv":
            from torchrl.record.loggers import CSVLogger

            if purge_step and (run_dir / "csv").exists():
                _purge_csv(run_dir / "csv", purge_step)
            self.logger = CSVLogger(exp_name="csv", log_dir=str(run_dir))
        elif self.backend == "wandb":
            self.logger = _wandb_logger(run_dir, options, name, resuming=bool(purge_step))
        elif self.backend == "mlflow":
            self.logger = _mlflow_logger(run_dir, options, name)

    @property
    def enabled(self) -> bool:
        return self.logger is not None

    def scalars(self, values: dict[str, float], step: int) -> None:
        if self.logger is not None and values:
            self.logger.log_metrics({k: float(v) for k, v in values.items()}, step=step)

    def gif(self, name: str, data: bytes, shape: tuple[int, ...], step: int, path: str | Path | None = None) -> None:
        """An animated GIF: an image in TensorBoard (what ``add_video`` writes, without moviepy), a
        video in W&B, an artifact in MLflow; for CSV the file in ``<run_dir>/videos`` is the record."""
        if self.backend == "tensorboard":
            from tensorboard.compat.proto.summary_pb2 import Summary

            image = Summary.Image(height=int(shape[0]), width=int(shape[1]), colorspace=3, encoded_image_string=data)
            self.logger.experiment._get_file_writer().add_summary(Summary(value=[Summary.Value(tag=name, image=image)]), step)
        elif self.backend == "wandb" and path is not None:
            import wandb

            self.logger.experiment.log({name: wandb.Video(str(path), format="gif")})
        elif self.backend == "mlflow" and path is not None:
            import mlflow

            with _mlflow_run(self.logger):
                mlflow.log_artifact(str(path), artifact_path="videos")

    def text(self, name: str, value: str) -> None:
        if self.backend == "tensorboard":
            self.logger.experiment.add_text(name, f"```\n{value}\n```")
        elif self.backend == "csv":
            self.logger.experiment.add_text(name, value)
        elif self.backend == "wandb":
            self.logger.experiment.config.update({name: value}, allow_val_change=True)
        elif self.backend == "mlflow":
            import mlflow

            with _mlflow_run(self.logger):
                mlflow.log_text(value, f"{name}.yaml")

    def hparams(self, cfg: DictConfig | Mapping, metrics: dict[str, float]) -> None:
        """The flat config (:func:`flat_config`: a config, or the resolved one as a dict, e.g.
        :attr:`RunSettings.config <torchhand.training.RunSettings>`) beside the final metrics
        (TensorBoard's HPARAMS tab; W&B's config and summary; MLflow's params; a text file for CSV)."""
        if self.logger is None:
            return
        flat = flat_config(cfg)
        if self.backend == "tensorboard":
            self.logger.experiment.add_hparams(flat, metrics, run_name=".")
        elif self.backend == "wandb":
            self.logger.log_hparams(flat)
            self.logger.experiment.summary.update(metrics)
        elif self.backend == "mlflow":
            import mlflow

            with _mlflow_run(self.logger):
                # MLflow caps a param value at 6,000 characters and a batch at 100 params.
                items = [(k, str(v)[:6000]) for k, v in flat.items()]
                for i in range(0, len(items), 100):
                    mlflow.log_params(dict(items[i:i + 100]))
        else:
            self.logger.log_hparams(flat)

    def close(self) -> None:
        if self.logger is None:
            return
        if self.backend == "tensorboard":
            self.logger.experiment.close()
        elif self.backend == "csv":
            for fd in self.logger.experiment.files.values():
                fd.close()
            self.logger.experiment.files.clear()
        elif self.backend == "wandb":
            self.logger.experiment.finish()
        elif self.backend == "mlflow":
            import mlflow

            with _mlflow_run(self.logger):
                mlflow.end_run()
        self.logger = None


class _mlflow_run:
    """Make the logger's MLflow run the active one for a block (MLflow keeps one global active
    run; torchrl's logger starts it at construction)."""

    def __init__(self, logger):
        self.run = logger.experiment

    def __enter__(self):
        import mlflow

        active = mlflow.active_run()
        if active is None or active.info.run_id != self.run.info.run_id:
            mlflow.start_run(run_id=self.run.info.run_id)
        return self

    def __exit__(self, *exc):
        return False


@dataclass(frozen=True)
class LoggerSettings:
    """The ``logger`` group and the run's name, read from a run's config once
    (:func:`logger_settings`) or written by hand; :meth:`make` opens the run's :class:`RunLogger`.

    The fields past ``name`` are the backends' own keys (``conf/logger/<backend>.yaml``, same
    defaults): W&B's ``project``, ``group``, ``tags`` and ``mode``, MLflow's ``tracking_uri`` and
    ``experiment``; the other backends leave them unused. ``name`` (the run's in W&B and MLflow) is
    ``<task>-<object>-<algo>-seed<seed>`` in a run; ``None``: the run directory's name.

    Examples:
        >>> import tempfile
        >>> settings = LoggerSettings("csv", name="lift-egg-ppo-seed0")
        >>> logger = settings.make(tempfile.mkdtemp())
        >>> logger.backend, settings.options["project"], LoggerSettings().backend
        ('csv', 'torchhand', 'tensorboard')
        >>> logger.close()
    """

    backend: str = "tensorboard"
    name: str | None = None
    project: str | None = "torchhand"
    group: str | None = None
    tags: tuple[str, ...] = ()
    mode: str | None = None
    tracking_uri: str | None = None
    experiment: str | None = None

    def __post_init__(self):
        # here as well as in RunLogger: a run fails on a bad choice before it builds anything
        _check_backend(self.backend)
        if self.backend == "wandb":
            _check_wandb_mode(self.mode)

    @property
    def options(self) -> dict:
        """The backends' keys, as :class:`RunLogger` takes them."""
        return {"project": self.project, "group": self.group, "tags": list(self.tags), "mode": self.mode,
                "tracking_uri": self.tracking_uri, "experiment": self.experiment}

    def make(self, run_dir: str | Path, purge_step: int | None = None, *, enabled: bool = True) -> RunLogger:
        """The :class:`RunLogger` into ``run_dir`` (its arguments)."""
        return RunLogger(run_dir, enabled, purge_step, backend=self.backend, options=self.options, name=self.name)

    def replace(self, **changes) -> LoggerSettings:
        """A copy with ``changes`` (checked again)."""
        return replace(self, **changes)


def logger_settings(cfg: DictConfig | LoggerSettings) -> LoggerSettings:
    """A run's config as :class:`LoggerSettings` (the one place that reads its ``logger`` group; a
    config without one logs to TensorBoard); typed settings are returned as they are. A key no
    backend knows fails, naming the known ones: it would otherwise be dropped without a word."""
    if isinstance(cfg, LoggerSettings):
        return cfg
    group = cfg.get("logger")
    values = {} if group is None else OmegaConf.to_container(group, resolve=True)
    known = [f.name for f in fields(LoggerSettings) if f.name != "name"]
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise UserError(f"logger: unknown keys {unknown}; the logger group's keys are {known}")
    if "tags" in values:
        values["tags"] = tuple(values["tags"] or ())
    name = f"{cfg.task.name}-{cfg.object.name}-{cfg.algo.name}-seed{cfg.seed}" if "task" in cfg else None
    return LoggerSettings(name=name, **values)


def make_run_logger(cfg: DictConfig | LoggerSettings, run_dir: str | Path, purge_step: int | None = None) -> RunLogger:
    """The run's :class:`RunLogger` from the ``logger`` config group (a run's config or its
    :class:`LoggerSettings`)."""
    return logger_settings(cfg).make(run_dir, purge_step=purge_step)


__all__ = ["LOGGERS", "LoggerSettings", "RunLogger", "WANDB_MODES", "flat_config", "logger_settings", "make_run_logger"]
