"""Transition datasets for the forward model: recording, chunked memory-mapped storage, loading."""

from torchhand.data.collect import collect
from torchhand.data.transitions import (
    FIELDS,
    TransitionWriter,
    chunk_dirs,
    load_transitions,
    read_meta,
    size_on_disk,
    transitions_from_batch,
)

__all__ = [
    "FIELDS",
    "TransitionWriter",
    "chunk_dirs",
    "collect",
    "load_transitions",
    "read_meta",
    "size_on_disk",
    "transitions_from_batch",
]
