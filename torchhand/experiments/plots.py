"""Plots read from TensorBoard logs: reward curves with mean ± std bands over seeds, the curriculum
as coloured periods, forward-model loss curves. PNG files, matplotlib (Agg: no display needed).

Runs are grouped by their path with the ``seed<k>`` part removed, so a sweep, an experiment or a
single run directory all plot the same way.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from torchhand.errors import NothingThere
from torchhand.tasks import TASKS, TaskAttribute

REWARD_TAGS = ("train/episode_reward", "train/reward")
FM_TAGS = ("fm/train_loss", "fm/val_loss")
EVAL_TAG = "eval/metric"
_SEED = re.compile(r"^seed\d+$")
_PERIOD = re.compile(r"^p(\d+)_(\w+)$")
OBJECT_COLOURS = {"cube": "#4c72b0", "egg": "#dd8452", "pen": "#55a868"}
#: the thesis's trained controller on the cube, Table 4.4 (stabilize: Table 4.2, PPO), drawn as lines
THESIS_CUBE: Mapping[str, float] = TaskAttribute("thesis_cube")


def _save(fig, path: Path) -> Path:
    """Lay out, write (the folder made) and close a figure."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def read_scalars(run_dir: Path, tag: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(steps, values) of ``tag`` from the event files directly in ``run_dir``; None if absent."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    steps, values = [], []
    for events in sorted(run_dir.glob("events.out.tfevents*")):
        acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            for e in acc.Scalars(tag):
                steps.append(e.step)
                values.append(e.value)
    if not steps:
        return None
    order = np.argsort(steps, kind="stable")
    steps, values = np.asarray(steps)[order], np.asarray(values)[order]
    keep = np.r_[steps[1:] != steps[:-1], True]  # a resumed run rewrote some steps: keep the last
    return steps[keep], values[keep]


def _curve(run_dir: Path, tags=REWARD_TAGS):
    for tag in tags:
        got = read_scalars(run_dir, tag)
        if got is not None:
            return tag, got
    return None, None


def _groups(root: Path) -> dict[str, list[Path]]:
    """Seed directories (or run directories) grouped by their path without the seed part."""
    groups: dict[str, list[Path]] = defaultdict(list)
    seen = set()
    for events in sorted(root.rglob("events.out.tfevents*")):
        run = events.parent
        if _PERIOD.match(run.name):  # a curriculum period: the seed directory is the unit
            run = run.parent
        if run in seen:
            continue
        seen.add(run)
        rel = [p for p in run.relative_to(root).parts if not _SEED.match(p)] if run != root else [root.name]
        groups["/".join(rel) or root.name].append(run)
    return groups


def _series(run: Path):
    """One seed's curve; a curriculum's periods chained end to end with their boundaries."""
    periods = sorted((p for p in run.iterdir() if p.is_dir() and _PERIOD.match(p.name)), key=lambda p: int(_PERIOD.match(p.name)[1]))
    if not periods:
        tag, got = _curve(run)
        return tag, got, []
    xs, ys, spans, offset, tag = [], [], [], 0, None
    for p in periods:
        tag, got = _curve(p)
        if got is None:
            continue
        steps, values = got
        xs.append(steps + offset)
        ys.append(values)
        spans.append((offset, offset + steps.max(), _PERIOD.match(p.name)[2]))
        offset += steps.max()
    if not xs:
        return None, None, []
    return tag, (np.concatenate(xs), np.concatenate(ys)), spans


def _mean_band(curves: list[tuple[np.ndarray, np.ndarray]]):
    """Curves on one frame grid (over the range all share): mean and std across seeds."""
    hi = min(c[0].max() for c in curves)
    lo = max(c[0].min() for c in curves)
    grid = np.linspace(lo, hi, 200) if hi > lo else np.array([lo])
    stack = np.stack([np.interp(grid, x, y) for x, y in curves])
    return grid, stack.mean(0), stack.std(0)


def plot_rewards(root: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """One PNG per group: the training reward, mean ± std over seeds; curriculum periods shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = Path(root)
    out_dir = Path(out_dir) if out_dir else root / "plots"
    written = []
    for name, runs in sorted(_groups(root).items()):
        series = [_series(r) for r in runs]
        series = [s for s in series if s[1] is not None]
        if not series:
            continue
        tag = series[0][0]
        fig, ax = plt.subplots(figsize=(7, 3.8))
        for start, end, obj in series[0][2]:
            ax.axvspan(start, end, color=OBJECT_COLOURS.get(obj, "#999999"), alpha=0.15, lw=0)
            ax.text((start + end) / 2, 1.0, obj, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=8)
        grid, mean, std = _mean_band([s[1] for s in series])
        ax.plot(grid, mean, color="black", lw=1.5, label=f"mean of {len(series)} seed(s)")
        ax.fill_between(grid, mean - std, mean + std, color="black", alpha=0.2, lw=0, label="± std over seeds")
        ax.set_xlabel("frames")
        ax.set_ylabel(tag.split("/")[-1].replace("_", " "))
        ax.set_title(name, fontsize=10, pad=16 if series[0][2] else 6)  # clear of the period labels
        ax.legend(loc="lower right", fontsize=8)
        path = _save(fig, out_dir / (name.replace("/", "__") + ".png"))
        written.append(path)
        evals = [c for c in (read_scalars(r, EVAL_TAG) for r in runs) if c is not None and len(c[0]) > 1]
        if evals:  # the intermediate evaluations (eval_every): the number the tables report
            written.append(_plot_eval(plt, name, evals, out_dir))
    return written


def _plot_eval(plt, name: str, curves, out_dir: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 3.4))
    grid, mean, std = _mean_band(curves)
    ax.plot(grid, mean, color="black", lw=1.5, marker=".", label=f"eval/metric, mean of {len(curves)} seed(s)")
    ax.fill_between(grid, mean - std, mean + std, color="black", alpha=0.2, lw=0)
    task = next((t for t in THESIS_CUBE if name.split("/")[-1].startswith(t)), None)
    if task is not None:
        ax.axhline(THESIS_CUBE[task], color="#c44e52", ls="--", lw=1, label="thesis (cube, trained)")
    ax.set_xlabel("frames")
    ax.set_ylabel("key metric (deterministic policy)")
    ax.set_title(f"{name}: intermediate evaluations", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, out_dir / (name.replace("/", "__") + "__eval_metric.png"))


def plot_fm_losses(root: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Training and validation loss of every forward model under ``root`` (Figure 4.4): one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = Path(root)
    models = sorted({p.parent for p in root.rglob("forward_model.pt")})
    curves = [(m, read_scalars(m, FM_TAGS[0]), read_scalars(m, FM_TAGS[1])) for m in models]
    curves = [c for c in curves if c[1] is not None and c[2] is not None]
    if not curves:
        return []
    fig, ax = plt.subplots(figsize=(7, 4))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(curves)))
    for (model, train, val), colour in zip(curves, colours):
        label = model.name if model != root else root.name
        ax.plot(*train, color=colour, lw=1, ls="--")
        ax.plot(*val, color=colour, lw=1.5, label=label)
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (solid: validation, dashed: training)")
    ax.set_yscale("log")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"forward-model loss: {root.name}", fontsize=10)
    out_dir = Path(out_dir) if out_dir else root / "plots"
    path = _save(fig, out_dir / "fm_loss.png")
    return [path]


def plot_seeds(root: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """From an experiment's ``seeds.json``: per task, each run's key metric per seed (points), its
    IQM with the 95 % CI (bar), the random policy's, and the thesis's number on the cube (line).

    ``root`` is an experiment directory (its ``seeds.json``; ``plots/seeds_<task>.png``) or a JSON
    file of the same layout (``<stem>_<task>.png`` beside it unless ``out_dir``): the per-seed files
    under ``docs/data/`` gather rows of several experiments and sessions, whose run directories
    need not be on the machine that draws them.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = Path(root)
    if root.suffix == ".json":
        path, prefix = root, f"{root.stem}_"
        out_dir = Path(out_dir) if out_dir else root.parent
    else:
        path, prefix = root / "seeds.json", "seeds_"
        out_dir = Path(out_dir) if out_dir else root / "plots"
    if not path.is_file():
        return []
    data = _read_json(path)
    if not isinstance(data, dict):
        raise NothingThere(f"{path} holds a {type(data).__name__}, not a per-seed file ({{'rows': [...]}} as seeds.json)")
    by_task = defaultdict(list)
    for r in data.get("rows", []):
        by_task[r["task"]].append(r)
    written = []
    for task, rows in sorted(by_task.items()):
        rows = sorted(rows, key=lambda r: (r["policy"] != "trained", r["run"], r["object"]))
        fig, ax = plt.subplots(figsize=(max(5.0, 1.2 + 1.1 * len(rows)), 3.6))
        for i, r in enumerate(rows):
            colour = "#999999" if r["policy"] == "random" else OBJECT_COLOURS.get(r["object"], "black")
            ys = r["metric_per_seed"]
            ax.scatter(np.full(len(ys), i) + np.linspace(-0.12, 0.12, len(ys)), ys, color=colour, s=18, zorder=3)
            ci = r["metric_iqm_ci"]  # null for one seed (older files: [NaN, NaN])
            if ci and ci[0] == ci[0]:  # an interval: two seeds or more
                lo, hi = ci
                ax.errorbar(i + 0.25, r["metric_iqm"], yerr=[[r["metric_iqm"] - lo], [hi - r["metric_iqm"]]], fmt="D",
                            color="black", ms=4, capsize=3, zorder=4)
        if task in THESIS_CUBE:
            ax.axhline(THESIS_CUBE[task], color="#c44e52", ls="--", lw=1, label="thesis (cube, trained)")
            ax.legend(fontsize=7, loc="best")
        ax.set_xticks(range(len(rows)), [f"{r['run']}\n{r['object']} {r['policy']}" for r in rows], fontsize=7)
        ax.set_ylabel(f"{task}: key metric")
        ax.set_title(f"{data.get('experiment', path.stem)} ({data.get('budget', '')})\nper seed, IQM and 95 % CI", fontsize=9)
        written.append(_save(fig, out_dir / f"{prefix}{task}.png"))
    return written


def plot_efficiency(root: str | Path, levels: dict, out_dir: str | Path | None = None) -> list[Path]:
    """Sample-efficiency curves: per task of ``levels`` one PNG with every group's training metric
    (trailing mean of :data:`efficiency.WINDOW` batches, mean ± std over seeds) and the level as a
    dashed line; where a curve crosses it is the report's "frames to reach it"."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from torchhand.experiments.efficiency import WINDOW, trailing_mean
    root = Path(root)
    out_dir = Path(out_dir) if out_dir else root / "plots"
    written = []
    for task, level in levels.items():
        tag = f"train/{TASKS[task].metric_key}"
        fig, ax = plt.subplots(figsize=(7, 3.8))
        drawn = 0
        for name, runs in sorted(_groups(root).items()):
            curves = [c for c in (read_scalars(r, tag) for r in runs) if c is not None and len(c[0]) > 1]
            if not curves:
                continue
            smooth = [(x, trailing_mean(y)) for x, y in curves]
            grid, mean, std = _mean_band(smooth)
            line, = ax.plot(grid, mean, lw=1.5, label=f"{name} ({len(curves)} seed(s))")
            ax.fill_between(grid, mean - std, mean + std, color=line.get_color(), alpha=0.15, lw=0)
            drawn += 1
        if not drawn:
            plt.close(fig)
            continue
        # one level for the task, or one per object (plan.efficiency.<task>: {object: level})
        marks = level.items() if hasattr(level, "items") else [(None, level)]
        for (obj, value), style in zip(marks, ["--", ":", "-.", (0, (5, 5))] * 4):
            ax.axhline(float(value), color="#c44e52", ls=style, lw=1,
                       label=f"level {float(value):g}" + (f" ({obj})" if obj is not None else ""))
        ax.set_xlabel("frames")
        ax.set_ylabel(f"{tag} (trailing mean of {WINDOW})")
        ax.set_title(f"{task}: sample efficiency", fontsize=10)
        ax.legend(loc="best", fontsize=7)
        written.append(_save(fig, out_dir / f"efficiency_{task}.png"))
    return written


def _efficiency_levels(root: Path) -> dict | None:
    """``plan.efficiency`` of the experiment whose directory ``root`` is (its ``config.yaml``)."""
    from omegaconf import OmegaConf

    config = root / "config.yaml"
    if not config.is_file():
        return None
    plan = OmegaConf.load(config).get("plan") or {}
    levels = plan.get("efficiency") if hasattr(plan, "get") else None
    return dict(levels) if levels else None


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise NothingThere(f"{path} is not valid JSON ({err}); pass a per-seed file such as an experiment's seeds.json") from None


def plot_experiment(root: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Every plot that fits what is under ``root`` (a run, a sweep or an experiment directory), or
    the per-seed figures of a per-seed JSON file (an experiment's ``seeds.json`` or one of
    ``docs/data/``)."""
    root = Path(root)
    if root.suffix == ".json" and root.is_file():
        written = plot_seeds(root, out_dir)
        if not written:
            raise NothingThere(f"no rows in {root}: a per-seed file holds {{'rows': [...]}} as seeds.json does")
    else:
        if not root.is_dir():
            raise NothingThere(f"no directory {root}: pass a run, sweep or experiment directory, or a per-seed JSON file")
        written = plot_fm_losses(root, out_dir)
        if not written:
            written = plot_rewards(root, out_dir) + plot_seeds(root, out_dir)
            levels = _efficiency_levels(root)
            if levels:
                written += plot_efficiency(root, levels, out_dir)
        if not written:
            raise NothingThere(f"no TensorBoard logs under {root} (logger=tensorboard writes them into each run directory)")
    for p in written:
        print(f"written {p}")
    return written
