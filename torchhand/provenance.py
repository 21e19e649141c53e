"""What a result was computed with: versions, thread count, commit, CPU. Written into every eval.json.

A rerun of the same command and seed reproduces a run bit for bit only with the same torch thread
count (reductions are split differently across threads), the same library versions, the same
commit and the same kind of CPU (torch picks its kernels by the CPU's vector instructions, and
MKL/oneDNN by its vendor: an AMD and an Intel core round differently); with anything else it
reproduces only statistically. Recording them is what lets a reader tell which.
"""

from __future__ import annotations

import functools
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import torch

_PACKAGES = ("torch", "torchrl", "tensordict", "mujoco", "gymnasium-robotics", "numpy")


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


@functools.cache
def git_commit(path: str | Path | None = None) -> dict:
    """The commit of the torchhand checkout (``None`` for an installed wheel) and whether the tree
    had uncommitted changes, read once per process: at its first call, which ``train`` makes when
    it starts, so a long run records the code it imported, not a commit made while it ran."""
    root = Path(path) if path else Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        if commit.returncode != 0:
            return {"commit": None, "dirty": None}
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                                capture_output=True, text=True, timeout=10)
        return {"commit": commit.stdout.strip(), "dirty": bool(status.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


@functools.cache
def cpu() -> dict:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else ``platform.processor()``) and the
    vector instruction set torch's kernels use here (``torch.backends.cpu.get_cpu_capability``)."""
    model = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        capability = torch.backends.cpu.get_cpu_capability()
    except (AttributeError, RuntimeError):
        capability = None
    return {"cpu": model, "cpu_capability": capability}


def provenance(torch_threads: int | None = None) -> dict:
    """Versions, threads and commit of this process, as plain JSON values. ``torch_threads``: the
    thread count that decides the numbers (training's update threads), default torch's current one.

    Examples:
        >>> p = provenance()
        >>> p["torch_threads"] == torch.get_num_threads() and p["versions"]["torch"] is not None
        True
    """
    return {
        "versions": {name: _version(name) for name in _PACKAGES},
        "python": platform.python_version(),
        "torch_threads": torch.get_num_threads() if torch_threads is None else int(torch_threads),
        "cpu_count": os.cpu_count(),
        **cpu(),
        **git_commit(),
    }
