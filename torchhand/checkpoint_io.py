"""Checkpoint I/O: written atomically, read without unpickling arbitrary objects, checked for fit.

Core: the models, transforms, data and the zoo read and write through it, and it imports nothing
of the application layer (training, experiments, the CLI). ``torchhand.training.checkpoint``
re-exports it beside what only training needs (``check_same_recipe``).

A checkpoint is a plain dict of tensors, numbers and strings (``torch.load(weights_only=True)``
reads it): ``meta`` (task, object, algo, action size, observation layout, frames done, the resolved
config as YAML), ``modules`` and ``optimizers`` (state dicts) and ``rng`` (torch's generator state).
"""

from __future__ import annotations

import pickle
import zipfile
from importlib import resources
from pathlib import Path

import torch

from torchhand.atomic import open_atomic
from torchhand.errors import CheckpointNotFound, NotACheckpoint, UserError

CHECKPOINT_VERSION = 1
#: ``checkpoint=zoo:<name>`` names a policy shipped with torchhand (torchhand.zoo)
ZOO_PREFIX = "zoo:"
#: where the shipped policies lie: ``torchhand/models/zoo/<name>.pt`` with ``metrics.json``
ZOO_DIR = Path(str(resources.files("torchhand.models"))) / "zoo"
#: what must agree between a checkpoint and the env it is loaded into
LAYOUT_FIELDS = ("task", "action_dim", "obs_key", "obs_layout", "fm", "fm_mode", "actor_obs")


def save_checkpoint(path: str | Path, payload: dict) -> Path:
    """Write ``payload`` to ``path`` atomically: a temp file, flushed to disk, then renamed.

    A crash or kill at any moment leaves either the previous file or the new one, never half a file.
    """
    return _save_atomic(path, {"version": CHECKPOINT_VERSION, **payload})


def _save_atomic(path: str | Path, obj: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open_atomic(path, "wb") as f:
        torch.save(obj, f)
    return path


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint written by :func:`save_checkpoint`, with ``weights_only=True``.

    ``zoo:<name>`` reads the shipped policy ``name`` (:mod:`torchhand.zoo`).

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: the file is truncated, corrupted, or not a torchhand checkpoint; an unknown zoo name.
    """
    if is_zoo(path):
        path = zoo_path(str(path))
    path = Path(path)
    if not path.is_file():
        raise CheckpointNotFound(
            f"no checkpoint at {path}: pass the path of a .pt file under a run's checkpoints/ directory, "
            f"or zoo:<name> for a shipped policy"
        )
    with open(path, "rb") as f:
        head = f.read(4)
    # torch.save writes a zip archive; anything else (another tool's file, random bytes) would
    # otherwise surface as an unpickling error about weights_only, which misleads
    if head != b"PK\x03\x04":
        raise NotACheckpoint(f"{path} is not a torch checkpoint (torch.save writes a zip archive; this file is not one): "
                             f"pass a .pt file that torchhand wrote")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        if "weights_only" in str(err).lower() or "weights only" in str(err).lower():
            raise NotACheckpoint(
                f"{path} holds objects other than tensors, numbers and strings; torchhand never unpickles "
                f"arbitrary objects (weights_only=True): load only checkpoints torchhand wrote"
            ) from None
        raise NotACheckpoint(f"checkpoint {path} is truncated or corrupted ({err}); use an earlier one from {path.parent} or retrain") from None
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile, ValueError) as err:
        raise NotACheckpoint(
            f"checkpoint {path} is truncated or corrupted ({type(err).__name__}: {str(err)[:200]}); "
            f"use an earlier one from {path.parent} or retrain"
        ) from None
    if not isinstance(payload, dict) or "meta" not in payload or "modules" not in payload:
        raise NotACheckpoint(f"{path} is not a torchhand checkpoint (no 'meta'/'modules' entries)")
    return payload


def save_replay(path: str | Path, frames: int, state: dict) -> Path:
    """Write an off-policy agent's replay buffer beside the checkpoints, atomically, tagged with the
    frame count of the checkpoint it belongs to. It is its own file (``checkpoints/replay.pt``, one
    copy, overwritten) so the periodic ``frames_*.pt`` stay small; it is written before
    ``last.pt``, so a kill between the two leaves a buffer newer than ``last.pt``, which
    :func:`load_replay` then refuses."""
    return _save_atomic(path, {"version": CHECKPOINT_VERSION, "frames": int(frames), "buffer": state})


def load_replay(path: str | Path, frames: int) -> tuple[dict | None, str | None]:
    """The replay buffer saved with the checkpoint of ``frames``, or ``(None, why not)``: no file,
    a file of another frame count (a kill between the buffer and ``last.pt``, or a resume from an
    older ``frames_*.pt``), or an unreadable one. The caller then starts on an empty buffer."""
    path = Path(path)
    if not path.is_file():
        return None, f"no replay buffer was saved ({path} is missing)"
    try:
        saved = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # truncated or corrupted: the run goes on without it
        return None, f"{path} is unreadable ({type(err).__name__}: {str(err)[:120]})"
    if not isinstance(saved, dict) or "buffer" not in saved:
        return None, f"{path} is not a torchhand replay buffer"
    if int(saved.get("frames", -1)) != int(frames):
        return None, f"{path} was saved at {saved.get('frames')} frames, the checkpoint at {frames}"
    return saved["buffer"], None


def is_zoo(checkpoint) -> bool:
    return isinstance(checkpoint, str) and checkpoint.startswith(ZOO_PREFIX)


def zoo_available() -> list[str]:
    """The shipped policies' names (``torchhand.zoo.available``)."""
    return sorted(p.stem for p in ZOO_DIR.glob("*.pt"))


def zoo_path(name: str) -> Path:
    """The file of zoo entry ``name`` (``zoo:`` prefix optional); an unknown name lists the available ones.

    Examples:
        >>> zoo_path("zoo:lift-cube").name
        'lift-cube.pt'
    """
    name = name.removeprefix(ZOO_PREFIX)
    file = ZOO_DIR / f"{name}.pt"
    if not file.is_file():
        raise UserError(f"no zoo policy {name!r}; available: {', '.join(zoo_available()) or '(none)'} "
                        f"(use checkpoint=zoo:<name>, or a path to a .pt file)")
    return file


def run_dir_of(checkpoint, default_root: str | Path = "outputs") -> Path:
    """Where outputs about a checkpoint go (its evaluation, videos): the run directory it lies in,
    or ``outputs/zoo/<name>`` for a zoo policy (never the installed package)."""
    if is_zoo(checkpoint):
        return Path(default_root) / "zoo" / checkpoint.removeprefix(ZOO_PREFIX)
    return Path(checkpoint).resolve().parent.parent


def eval_path(checkpoint: str | Path) -> Path:
    """Where ``recipes.evaluate`` writes a checkpoint's evaluation by default: ``eval.json`` of its
    run directory for the run's ``last.pt`` (and a zoo policy), ``eval_<name>.json`` beside it for
    any other checkpoint (``eval_frames_000319488.json``, ``eval_best.json``).

    ``eval.json`` is the run's result, its last policy's (the reports and ``recipes.summarize`` read
    it): an evaluation of an earlier checkpoint written there replaced it.

        >>> eval_path("runs/a/checkpoints/last.pt").name, eval_path("runs/a/checkpoints/frames_000319488.pt").name
        ('eval.json', 'eval_frames_000319488.json')
    """
    if is_zoo(checkpoint) or Path(checkpoint).name == "last.pt":
        return run_dir_of(checkpoint) / "eval.json"
    return run_dir_of(checkpoint) / f"eval_{Path(checkpoint).stem}.json"


class CheckpointMismatch(UserError):
    """A checkpoint that does not fit the run that loads it (its env layout or its networks): the
    message names what differs and what to pass; the recipes print it without a traceback."""


def check_compatible(saved: dict, current: dict, *, source: str = "checkpoint") -> None:
    """Raise a ``ValueError`` naming every layout field where ``saved`` and ``current`` differ."""
    diffs = [
        f"{field}: {source} has {saved.get(field)!r}, this env has {current.get(field)!r}"
        for field in LAYOUT_FIELDS
        if _norm(saved.get(field)) != _norm(current.get(field))
    ]
    if diffs:
        raise CheckpointMismatch(
            f"the {source} does not fit this env:\n  " + "\n  ".join(diffs)
            + "\nuse the task, synergy and state layout it was trained with"
        )


def _norm(value):
    if isinstance(value, (list, tuple)):
        return [_norm(v) for v in value]
    return value
