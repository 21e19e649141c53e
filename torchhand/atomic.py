"""Atomic file writes: a temp file beside the target, flushed to disk, then renamed over it.

A crash or a kill at any moment leaves the previous file or the new one, never half of one.
"""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # (Windows: no advisory locks; locked() then only serializes nothing)
    fcntl = None


@contextmanager
def open_atomic(path: str | Path, mode: str = "w") -> Iterator:
    """A file to write ``path`` through: a temp file beside it, flushed to disk and renamed over
    ``path`` when the block ends without an error (on an error the target is untouched and the
    temp file removed). The temp file's name is this write's own (the process id and a random
    part): two processes writing the same file at once never write into one temp file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextmanager
def locked(path: str | Path) -> Iterator[None]:
    """Hold an exclusive advisory lock for ``path`` (on ``.<name>.lock`` beside it) for a
    read-modify-write: two processes merging into one JSON file (two ``recipes.evaluate`` on other
    objects of one run) then take turns instead of one losing the other's entry."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(f".{path.name}.lock"), "a") as handle:
        if fcntl is not None:
            fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            if fcntl is not None:
                fcntl.flock(handle, fcntl.LOCK_UN)


def write_text_atomic(path: str | Path, text: str) -> Path:
    with open_atomic(path) as f:
        f.write(text)
    return Path(path)


def write_json_atomic(path: str | Path, data) -> Path:
    return write_text_atomic(path, json.dumps(data, indent=1))
