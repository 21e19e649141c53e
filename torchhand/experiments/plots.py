"""Plots read from TensorBoard logs: reward curves with mean ± std bands over seeds, the curriculum
as coloured periods, forward-model loss curves. PNG files, matplotlib (Agg: no display needed).

Runs are grouped by their path with the ``seed<k>`` part removed, so a sweep, an experiment or a
single run directory all plot the same way.
"""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path

import numpy as np

REWARD_TAGS = ("train/episode_reward", "train/reward")
FM_TAGS = ("fm/train_loss", "fm/val_loss")
_SEED = re.compile(r"^seed\d+$")
_PERIOD = re.compile(r"^p(\d+)_(\w+)$")
OBJECT_COLOURS = {"cube": "#4c72b0", "egg": "#dd8452", "pen": "#55a868"}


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
        fig.tight_layout()
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / (name.replace("/", "__") + ".png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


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
    fig.tight_layout()
    out_dir = Path(out_dir) if out_dir else root / "plots"
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "fm_loss.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def plot_experiment(root: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Every plot that fits what is under ``root`` (a run, a sweep or an experiment directory)."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"no directory {root}: pass a run, sweep or experiment directory")
    written = plot_fm_losses(root, out_dir)
    if not written:
        written = plot_rewards(root, out_dir)
    if not written:
        raise FileNotFoundError(f"no TensorBoard logs under {root} (logger=tensorboard writes them into each run directory)")
    for p in written:
        print(f"written {p}")
    return written
