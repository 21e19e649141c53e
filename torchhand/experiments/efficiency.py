"""Sample efficiency: how many frames a run needs to reach a fixed level of its task's metric.

The final evaluation says where a run ends; two representations that end level can still differ
in how fast they get there, which is what a representation is expected to buy. The curve read is
the training one (``train/<metric key>``, logged every batch: the stochastic policy's share of
steps off the palm on lift, its orientations per finished episode on explore), smoothed by a
trailing mean over ``window`` logged points so that one lucky batch does not count as "reached".
``plan.efficiency`` (``{task: level}``, or ``{task: {object: level}}`` where the objects differ too much
for one level: the cube's lift curves at a tenth of the budget stay below the egg's) in an
experiment's config turns the table on in its report.
"""

from __future__ import annotations

import statistics
from pathlib import Path

import numpy as np

from torchhand.tasks import TASKS
from torchhand.training.summarize import markdown_table

#: logged points of the trailing mean: 10 batches are 20-40k frames at the recipes' batch sizes
WINDOW = 10


def trailing_mean(values, window: int = WINDOW) -> np.ndarray:
    """The mean of the last ``window`` values at each point (fewer at the start: those there are)."""
    if window < 1:
        raise ValueError(f"window={window} must be >= 1")
    values = np.asarray(values, dtype=np.float64)
    sums = np.cumsum(np.r_[0.0, values])
    ends = np.arange(1, values.size + 1)
    starts = np.maximum(0, ends - window)
    return (sums[ends] - sums[starts]) / (ends - starts)


def frames_to_reach(frames, values, level: float, window: int = WINDOW) -> float | None:
    """The first frame count at which the trailing mean of the last ``window`` values is at least
    ``level`` (fewer points at the start: the mean of those there are); ``None`` if it never is.

    Examples:
        >>> frames_to_reach([1, 2, 3, 4, 5], [0.0, 0.2, 0.4, 0.6, 0.8], 0.5, window=2)
        4.0
        >>> frames_to_reach([1, 2, 3], [0.0, 0.1, 0.2], 0.5) is None
        True
    """
    frames, values = np.asarray(frames, dtype=np.float64), np.asarray(values, dtype=np.float64)
    if frames.shape != values.shape or frames.ndim != 1:
        raise ValueError(f"frames and values must be 1-D and of one length, got {frames.shape} and {values.shape}")
    hit = np.flatnonzero(trailing_mean(values, window) >= level)
    return float(frames[hit[0]]) if hit.size else None


def level_of(levels: dict, task: str, object: str) -> float | None:
    """The level of ``task`` on ``object`` in ``levels`` (``plan.efficiency``): ``levels[task]`` when
    it is a number, ``levels[task][object]`` when it is a mapping by object; None where none is set.

    Examples:
        >>> level_of({"lift": 0.2}, "lift", "pen"), level_of({"lift": {"cube": 0.1}}, "lift", "cube")
        (0.2, 0.1)
        >>> level_of({"lift": {"cube": 0.1}}, "lift", "egg") is None, level_of({"lift": 0.2}, "explore", "egg") is None
        (True, True)
    """
    level = levels.get(task)
    if hasattr(level, "get"):  # a dict or an OmegaConf DictConfig: one level per object
        level = level.get(object)
    if level is None:
        return None
    if isinstance(level, bool) or not isinstance(level, (int, float)):
        raise ValueError(f"plan.efficiency.{task}: {level!r} is not a number; give a level such as {task}: 0.2, "
                         f"or one per object such as {task}: {{cube: 0.1, egg: 0.2}}")
    return float(level)


def run_efficiency(run_dir: str | Path, task: str, level: float, window: int = WINDOW) -> float | None:
    """:func:`frames_to_reach` on a run directory's ``train/<metric key>`` curve (None if it has none)."""
    from torchhand.experiments.plots import read_scalars

    got = read_scalars(Path(run_dir), f"train/{TASKS[task].metric_key}")
    return None if got is None else frames_to_reach(*got, level, window)


def efficiency_table(jobs, levels: dict, tasks: dict[str, str], window: int = WINDOW) -> tuple[str, list[dict]]:
    """Markdown and rows: per run, each seed's frames to reach ``levels[task]`` and their median.

    ``tasks`` maps each run name to its task. A seed that never reached the level counts as more
    than its run's frames (written ``> N``); the median is then ``> N`` too when such seeds are at
    least half of them.
    """
    by_run: dict[str, list] = {}
    for job in jobs:
        task = tasks.get(job.run)
        if task is not None and job.period is None and level_of(levels, task, job.object) is not None:
            by_run.setdefault(job.run, []).append(job)
    rows, body = [], []
    for run, members in by_run.items():
        members = sorted(members, key=lambda j: j.seed)
        task = tasks[run]
        level = level_of(levels, task, members[0].object)  # a run's seeds share its object
        reached = [run_efficiency(j.dir, task, level, window) for j in members]
        budget = max(j.frames for j in members)
        # unreached seeds rank above every reached one: the median of that ordering
        ranked = sorted(reached, key=lambda f: (f is None, f or 0.0))
        middle = ranked[(len(ranked) - 1) // 2: len(ranked) // 2 + 1]  # one value, or the middle two
        median = statistics.fmean(middle) if None not in middle else None
        rows.append({"run": run, "task": task, "level": level, "seeds": [j.seed for j in members], "frames": reached,
                     "median": median, "budget": budget})
        cell = lambda f: f"{f:,.0f}" if f is not None else f"> {budget:,}"  # noqa: E731, B023 - used in this iteration only
        body.append([run, f"{level:g}", ", ".join(f"{j.seed}: {cell(f)}" for j, f in zip(members, reached)), cell(median)])
    text = markdown_table(["run", "level", "frames to reach it, per seed", "median over seeds"], body) if body else ""
    return text, rows
