"""Atomic file writes: a temp file beside the target, flushed to disk, then renamed over it.

A crash or a kill at any moment leaves the previous file or the new one, never half of one.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def open_atomic(path: str | Path, mode: str = "w") -> Iterator:
    """A file to write ``path`` through: a temp file beside it, flushed to disk and renamed over
    ``path`` when the block ends without an error (on an error the target is untouched)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, mode) as f:
        yield f
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_text_atomic(path: str | Path, text: str) -> Path:
    with open_atomic(path) as f:
        f.write(text)
    return Path(path)


def write_json_atomic(path: str | Path, data) -> Path:
    return write_text_atomic(path, json.dumps(data, indent=1))
