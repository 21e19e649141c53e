import contextlib
import io
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

os.environ.setdefault("MUJOCO_GL", "egl")
# One torch thread per training the tests start (conf/config.yaml reads TORCHHAND_TORCH_THREADS):
# with two pytest-xdist workers on two cores, a training of "every core" runs two threads beside
# the other worker's, and oversubscribed OpenMP threads made the SAC updates of test_sac_smoke 3x
# slower (41 s against 13 s, measured here with the cores busy). The subprocesses inherit it.
os.environ.setdefault("TORCHHAND_TORCH_THREADS", "1")

# torchhand.conf stores the recipe_<task> entries that composing conf/train.yaml needs, as the
# recipes do through torchhand.cli: a test file composing on its own failed without it
import torchhand.conf  # noqa: F401
from torchhand.envs.constants import OBJECTS, TOUCH_MODES
from torchhand.synergies import SYNERGIES
from torchhand.tasks import TASKS

ALL_OBJECTS = sorted(OBJECTS)
ALL_TASKS = sorted(TASKS)
ALL_SYNERGIES = list(SYNERGIES)
ALL_TOUCH = sorted(TOUCH_MODES)


@pytest.fixture(autouse=True)
def _few_threads():
    torch.set_num_threads(1)
    yield


ROOT = Path(__file__).resolve().parents[1]


def train_cmd(run_dir, *overrides):
    """``python -m recipes.train`` into ``run_dir`` with ``overrides``."""
    return [sys.executable, "-m", "recipes.train", f"hydra.run.dir={run_dir}", *overrides]


def _to_stderr(message, category, filename, lineno, file=None, line=None):
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def run_here(recipe, *args, check=True):
    """``python -m recipes.<recipe> args`` (a Hydra recipe: train, evaluate, experiment, tune,
    collect, train_fm, render) in this process: the same Hydra application (composition, the
    ``.hydra/`` record, the job, the exit status and messages), only without a fresh interpreter,
    whose imports (torch, torchrl, mujoco: ~7 s of CPU here) were half of a smoke run. For the
    tests of what a recipe does; the tests of the process itself (signals, kills, the installed
    commands, the README) start real ones with ``run``.

    Returns a ``CompletedProcess`` with the exit status and what the recipe printed; ``check``:
    fail the test, with its stderr, unless it succeeded.
    """
    import atexit
    import importlib
    import shutil
    import tempfile

    main = importlib.import_module(f"recipes.{recipe}").main
    args = [str(a) for a in args]
    hydra_dir = next((a.split("=", 1)[1] for a in args if a.startswith("hydra.run.dir=")), None)
    if hydra_dir is None:
        # Hydra writes its record (.hydra/, the job's log) under outputs/<name>/<time> of the working
        # directory unless told otherwise, and a test's working directory is the user's clone:
        # a throwaway directory instead (a test that gives run_dir= only would otherwise leave one)
        hydra_dir = tempfile.mkdtemp(prefix=f"run_here_{recipe}_")
        atexit.register(shutil.rmtree, hydra_dir, ignore_errors=True)  # kept for the test to read, gone with the worker
        # before Hydra's own flags (--cfg job): argparse takes overrides only ahead of them
        flag = next((i for i, a in enumerate(args) if a.startswith("-")), len(args))
        args.insert(flag, f"hydra.run.dir={hydra_dir}")
    argv = [f"recipes/{recipe}.py", *args]
    out, err, status = io.StringIO(), io.StringIO(), 0
    # catch_warnings: each run warns afresh (a warning already shown in this process would
    # otherwise be swallowed by the "once per location" rule) and leaves the filters as they were;
    # inside, the filters a fresh process has: Python's defaults and what torchhand silences at
    # import (pytest's own, and a filter installed during another test and dropped with it, are not)
    from torchhand.training.envs import ignore_known_warnings

    with warnings.catch_warnings(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        warnings.resetwarnings()
        warnings.simplefilter("default")
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", category)  # Python's defaults outside __main__
        ignore_known_warnings()
        warnings.showwarning = _to_stderr  # to the run's stderr, as in a process, not to pytest's record
        saved_argv, sys.argv = sys.argv, argv
        try:
            main()
        except SystemExit as exit_:
            status = exit_.code if isinstance(exit_.code, int) else 1
        finally:
            sys.argv = saved_argv
    done = subprocess.CompletedProcess(argv, status, out.getvalue(), err.getvalue())
    done.hydra_dir = Path(hydra_dir)
    if check:
        assert status == 0, done.stderr[-3000:]
    return done


def train_here(run_dir, *overrides, check=True):
    """``python -m recipes.train hydra.run.dir=run_dir overrides`` in this process (``run_here``)."""
    return run_here("train", f"hydra.run.dir={run_dir}", *overrides, check=check)


def run(cmd, timeout=600):
    """Run ``cmd`` in the repository root; fail the test with its stderr unless it succeeds."""
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return out


# The files with the longest trainings first: with -n (pytest-xdist, --dist loadfile) the files go
# to the workers in collection order, so the long ones start at once and the many short ones fill
# in around them instead of one long file running alone at the end (measured: test_learning's
# SAC run was the last ~5 minutes of a 28-minute run on 2 workers).
LONGEST_FIRST = ["test_learning.py", "test_training.py", "test_experiments.py", "test_faults.py", "test_resume.py",
                 "test_representations.py"]


def zero_rows(n):
    """``n`` all-zero transition rows of every field (3 wide where a field is a vector): for the
    tests of dataset files, whose values do not matter."""
    from tensordict import TensorDict

    from torchhand.data import FIELDS

    return TensorDict({k: torch.zeros(n, *([3] if d.is_floating_point else []), dtype=d) for k, d in FIELDS.items()}, batch_size=[n])


def state_tensors(state, prefix=""):
    """A state dict's tensors by dotted name, nested dicts flattened (VecNorm's state nests them),
    each cloned: a snapshot to compare a later state with."""
    out = {}
    for k, v in state.items():
        if isinstance(v, dict):
            out.update(state_tensors(v, f"{prefix}{k}."))
        elif isinstance(v, torch.Tensor):
            out[prefix + k] = v.clone()
    return out


def per_hand_arrays(obj, n, prefix="", *, into_objects=False, _seen=None):
    """The arrays with one row per hand (first dimension ``n``) reachable from ``obj``, as
    ``(container, key, path)``: ``container[key]`` is the array (so a test can read or replace it),
    ``path`` its dotted name. ``obj`` is a dict (an object's ``vars``) or, with ``into_objects``, any
    object. Nested dicts are searched (not an ``nn.Module``'s ``_modules``/``_parameters``: child
    transforms are walked on their own, parameters are not per hand); with ``into_objects`` also the
    attributes of torchhand objects (a task's reward terms), never those of TorchRL or MuJoCo objects,
    which lead back to the env and its physics."""
    seen = set() if _seen is None else _seen
    if id(obj) in seen:
        return []
    seen.add(id(obj))
    if not isinstance(obj, dict):
        if not (into_objects and hasattr(obj, "__dict__") and type(obj).__module__.startswith("torchhand")):
            return []
        obj = vars(obj)
    out = []
    for k, v in obj.items():
        path = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, (torch.Tensor, np.ndarray)) and v.ndim >= 1 and v.shape[0] == n:
            out.append((obj, k, path))
        elif (isinstance(v, dict) and k not in ("_modules", "_parameters")) or into_objects:
            out += per_hand_arrays(v, n, path, into_objects=into_objects, _seen=seen)
    return out


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the order within a file stays
