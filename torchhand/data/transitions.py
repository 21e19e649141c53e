"""Transition datasets for the forward model: memory-mapped TensorDict chunks plus a metadata file.

A dataset is a directory::

    DATASET/
      meta.json            layout of s_t, objects, tasks, frame counts (per object, per task and object),
                           the chunks (written atomically)
      chunk_000000/        one memory-mapped TensorDict (tensordict's own format: *.memmap + meta.json)
      chunk_000001/
      ...

Each row is one env step: ``state`` (s_t, the raw, unnormalized state in the layout the metadata
names), ``action`` (the 20 absolute targets the physics received, ``applied_action``),
``policy_action`` (the policy's own action), ``next_touch``, ``next_pose``, ``done``, ``object_id``,
``task_id`` and ``step_count``.

Why chunks: a chunk is written into a hidden temporary directory and renamed into place only once
complete, so a crash or a kill at any moment loses at most the rows still buffered in memory (less
than one chunk); every ``chunk_*`` directory on disk is whole. ``meta.json`` is replaced atomically
after each chunk, and the reader trusts the chunk directories (it recounts their rows), so a kill
between the rename and the metadata update loses nothing either.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase

from torchhand import keys
from torchhand.atomic import write_json_atomic
from torchhand.envs.constants import OBJECTS as _OBJECTS
from torchhand.errors import DatasetNotFound, UserError

#: ``object_id`` indexes this list (the objects in registry order)
OBJECTS: list[str] = list(_OBJECTS)

FORMAT = "torchhand-transitions"
FORMAT_VERSION = 1
DEFAULT_CHUNK_SIZE = 65_536
_CHUNK_PREFIX = "chunk_"
#: row entries and their dtypes on disk
FIELDS: dict[str, torch.dtype] = {
    keys.STATE: torch.float32,
    keys.ACTION: torch.float32,
    keys.POLICY_ACTION: torch.float32,
    keys.NEXT_TOUCH: torch.float32,
    keys.NEXT_POSE: torch.float32,
    keys.DONE: torch.bool,
    keys.OBJECT_ID: torch.int8,
    keys.TASK_ID: torch.int8,
    keys.STEP_COUNT: torch.int16,
}


def transitions_from_batch(
    batch: TensorDictBase, layout: Sequence[tuple[str, int]], *, object: str, task_id: int = 0
) -> TensorDict:
    """One dataset row per step of a collector batch (any batch shape; flattened).

    ``state`` is rebuilt from the named observations in ``layout`` (they stay beside ``state`` in
    the tensordict), so a training run's normalized ``state`` never reaches the dataset.

    Examples:
        >>> from torchhand import make_env
        >>> env = make_env("explore", "egg", seed=0)
        >>> rows = transitions_from_batch(env.rollout(4), [("touch", 92), ("object_pose", 7)], object="egg")
        >>> rows["state"].shape, rows["action"].shape, rows["object_id"][0].item()
        (torch.Size([4, 99]), torch.Size([4, 20]), 1)
    """
    if object not in OBJECTS:
        raise ValueError(f"unknown object {object!r}; choose one of: {', '.join(OBJECTS)}")
    flat = batch.reshape(-1)
    missing = [k for k, _ in layout if k not in flat.keys()]
    if missing or keys.APPLIED_ACTION not in flat["next"].keys():
        raise KeyError(
            f"the batch lacks {missing or [('next', keys.APPLIED_ACTION)]}: record from an env built by "
            f"torchhand.make_env (it observes the named state entries and applied_action)"
        )
    state = torch.cat([flat.get(k).float() for k, _ in layout], dim=-1)
    n = flat.shape[0]
    nxt = flat["next"]
    rows = TensorDict(
        {
            keys.STATE: state,
            keys.ACTION: nxt.get(keys.APPLIED_ACTION).float(),
            keys.POLICY_ACTION: flat.get(keys.ACTION).float(),
            keys.NEXT_TOUCH: nxt.get(keys.TOUCH).float(),
            keys.NEXT_POSE: nxt.get(keys.OBJECT_POSE).float(),
            keys.DONE: nxt.get(keys.DONE).reshape(n),
            keys.OBJECT_ID: torch.full((n,), OBJECTS.index(object), dtype=torch.int8),
            keys.TASK_ID: torch.full((n,), task_id, dtype=torch.int8),
            keys.STEP_COUNT: flat.get(keys.STEP_COUNT).reshape(n).to(torch.int16),
        },
        batch_size=[n],
    )
    return rows.cpu()


class TransitionWriter:
    """Appends transitions to a dataset directory in whole, memory-mapped chunks.

    Opening an existing dataset continues it (new chunks after the old ones) if its layout matches.
    Use it as a context manager, or call :meth:`close` to write the last, partial chunk.

    Args:
        path: the dataset directory (created if missing).
        layout: ``[(key, width), ...]`` of ``state``, in order.
        tasks: task names that ``task_id`` indexes.
        chunk_size: rows per chunk.
        info: extra metadata to record (e.g. the command, the policy, the seed).

    Examples:
        >>> import tempfile
        >>> rows = TensorDict({k: torch.zeros(10, *([3] if d.is_floating_point else []), dtype=d)
        ...                    for k, d in FIELDS.items()}, batch_size=[10])
        >>> with tempfile.TemporaryDirectory() as tmp:
        ...     with TransitionWriter(tmp, [("touch", 3)], tasks=["explore"], chunk_size=4) as writer:
        ...         writer.add(rows)
        ...     data, meta = load_transitions(tmp)
        >>> data.batch_size, meta["num_chunks"]
        (torch.Size([10]), 3)
    """

    def __init__(
        self,
        path: str | Path,
        layout: Sequence[tuple[str, int]],
        *,
        tasks: Sequence[str],
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        info: dict | None = None,
    ):
        if chunk_size < 1:
            raise ValueError(f"chunk_size={chunk_size} must be >= 1")
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self.layout = [[str(k), int(w)] for k, w in layout]
        self.path.mkdir(parents=True, exist_ok=True)
        self._pending: list[TensorDict] = []
        self._pending_rows = 0
        meta_path = self.path / "meta.json"
        if meta_path.is_file():
            meta = read_meta(self.path)
            if meta["layout"] != self.layout:
                raise UserError(
                    f"{self.path} holds transitions with state layout {meta['layout']}, not {self.layout}; "
                    f"write to a new directory"
                )
            for t in tasks:
                if t not in meta["tasks"]:
                    meta["tasks"].append(t)
            self.meta = meta
        else:
            self.meta = {
                "format": FORMAT,
                "version": FORMAT_VERSION,
                "layout": self.layout,
                "state_dim": sum(w for _, w in self.layout),
                "objects": list(OBJECTS),
                "tasks": list(tasks),
                "info": dict(info or {}),
            }
        # The chunk directories are the truth (a killed writer may have renamed one in without
        # updating meta.json): count them all once here, then each new one as it is written.
        self.meta.update(chunks=[], num_chunks=0, num_transitions=0, transitions_per_object={}, transitions_per_task={},
                         bytes_on_disk=0)
        for chunk in chunk_dirs(self.path):
            self._count(chunk)
        self._write_meta()

    def task_id(self, task: str) -> int:
        return self.meta["tasks"].index(task)

    def add(self, rows: TensorDictBase) -> None:
        """Buffer rows (as made by :func:`transitions_from_batch`) and write every full chunk."""
        missing = set(FIELDS) - set(rows.keys())
        if missing:
            raise KeyError(f"rows lack {sorted(missing)}; build them with transitions_from_batch")
        if rows[keys.STATE].shape[-1] != self.meta["state_dim"]:
            raise ValueError(f"rows have a {rows[keys.STATE].shape[-1]}-D state; this dataset's is {self.meta['state_dim']}-D")
        self._pending.append(rows.select(*FIELDS).cpu())
        self._pending_rows += rows.shape[0]
        while self._pending_rows >= self.chunk_size:
            buffered = torch.cat(self._pending)
            self._write_chunk(buffered[: self.chunk_size])
            rest = buffered[self.chunk_size :]
            self._pending = [rest] if rest.shape[0] else []
            self._pending_rows = rest.shape[0]

    def flush(self) -> None:
        """Write what is buffered as a (possibly short) chunk."""
        if self._pending_rows:
            self._write_chunk(torch.cat(self._pending))
        self._pending, self._pending_rows = [], 0

    def close(self) -> None:
        self.flush()

    def __enter__(self) -> TransitionWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def num_transitions(self) -> int:
        return self.meta["num_transitions"] + self._pending_rows

    def _write_chunk(self, rows: TensorDict) -> None:
        index = self.meta["num_chunks"]
        final = self.path / f"{_CHUNK_PREFIX}{index:06d}"
        tmp = self.path / f".tmp_{_CHUNK_PREFIX}{index:06d}"
        if tmp.exists():  # left by a killed writer
            shutil.rmtree(tmp)
        rows = TensorDict({k: rows[k].to(d) for k, d in FIELDS.items()}, batch_size=rows.batch_size)
        rows.memmap(tmp, num_threads=0)
        os.replace(tmp, final)
        self._count(final)
        self._write_meta()

    def _count(self, chunk: Path) -> None:
        """Add one complete chunk's rows, objects and bytes to the metadata."""
        part = TensorDict.load_memmap(chunk)
        ids, tasks = part[keys.OBJECT_ID], part[keys.TASK_ID]
        meta, counts = self.meta, self.meta["transitions_per_object"]
        per_task = meta["transitions_per_task"]
        meta["chunks"].append([chunk.name, int(ids.shape[0])])
        meta["num_chunks"] += 1
        meta["num_transitions"] += int(ids.shape[0])
        for i, name in enumerate(OBJECTS):
            n = int((ids == i).sum())
            if n:
                counts[name] = counts.get(name, 0) + n
                for t, task in enumerate(meta["tasks"]):
                    m = int(((ids == i) & (tasks == t)).sum())
                    if m:
                        bucket = per_task.setdefault(task, {})
                        bucket[name] = bucket.get(name, 0) + m
        meta["bytes_on_disk"] += _chunk_bytes(chunk)

    def _write_meta(self) -> None:
        write_json_atomic(self.path / "meta.json", self.meta)


def chunk_dirs(path: str | Path) -> list[Path]:
    """The dataset's complete chunks, in order (temporary directories of a killed writer excluded)."""
    return sorted(p for p in Path(path).glob(f"{_CHUNK_PREFIX}*") if p.is_dir() and (p / "meta.json").is_file())


def _chunk_bytes(chunk: Path) -> int:
    return sum(f.stat().st_size for f in chunk.iterdir())


def read_meta(path: str | Path) -> dict:
    """A dataset's metadata; a clear error if ``path`` is not a torchhand transition dataset."""
    path = Path(path)
    meta_path = path / "meta.json"
    if not path.is_dir():
        raise DatasetNotFound(
            f"no transition dataset at {path}: record one with `python -m recipes.collect out={path}` "
            f"(or train with collect=true) and pass its directory"
        )
    if not meta_path.is_file():
        raise DatasetNotFound(f"{path} is not a transition dataset (no meta.json); pass a directory written by recipes.collect")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as err:
        raise UserError(f"{meta_path} is corrupted ({err}); its chunks may still be readable, re-run recipes.collect to rewrite it") from None
    if meta.get("format") != FORMAT:
        raise UserError(f"{path} is not a torchhand transition dataset (format {meta.get('format')!r})")
    return meta


def load_transitions(
    paths: str | Path | Iterable[str | Path], *, max_transitions: int | None = None
) -> tuple[TensorDict, dict]:
    """Read one or more datasets (same state layout) into one TensorDict; returns (rows, metadata).

    Rows are read into memory (about 1.5 GB per million rows: the thesis's 1.3M fit easily on a
    24 GB machine). ``max_transitions`` keeps the first rows only.
    """
    paths = [paths] if isinstance(paths, (str, Path)) else list(paths)
    if not paths:
        raise UserError("no dataset given: pass dataset=PATH (or a list of paths)")
    metas, parts = [], []
    for p in paths:
        meta = read_meta(p)
        if metas and meta["layout"] != metas[0]["layout"]:
            raise UserError(f"{p} has state layout {meta['layout']}, {paths[0]} has {metas[0]['layout']}; combine datasets of one layout")
        metas.append(meta)
        chunks = chunk_dirs(p)
        if not chunks:
            raise UserError(f"{p} holds no complete chunk yet; collect more transitions (chunks hold {meta.get('chunks')})")
        lut = None
        if len(metas) > 1:  # task ids index each dataset's own task list: map them to the first's
            merged = metas[0]["tasks"]
            merged.extend(n for n in meta["tasks"] if n not in merged)
            lut = torch.tensor([merged.index(n) for n in meta["tasks"]], dtype=torch.int8)
        for c in chunks:
            part = TensorDict.load_memmap(c)
            if lut is not None:
                part = part.clone()
                part[keys.TASK_ID] = lut[part[keys.TASK_ID].long()]
            parts.append(part)
    # One copy from the memory maps into memory (torch.cat of memory-mapped parts allocates anew).
    rows = torch.cat(parts) if len(parts) > 1 else parts[0].to_tensordict()
    if max_transitions is not None:
        rows = rows[: int(max_transitions)]
    meta = dict(metas[0])
    meta["paths"] = [str(Path(p).resolve()) for p in paths]
    meta["num_transitions"] = int(rows.shape[0])
    return rows, meta


def size_on_disk(path: str | Path) -> int:
    """Bytes of a dataset's chunks."""
    return sum(_chunk_bytes(c) for c in chunk_dirs(path))
