"""Collect a sweep's evaluations into one table (Markdown and CSV)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import yaml

from torchhand.atomic import write_text_atomic
from torchhand.errors import NothingThere


def collect(sweep_dir: str | Path) -> list[dict]:
    """One row per (run, evaluated object) found under ``sweep_dir``."""
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise NothingThere(f"no sweep directory {sweep_dir}: pass the directory Hydra printed for the multirun")
    rows = []
    for path in sorted(sweep_dir.rglob("eval.json")):
        run = path.parent
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as err:  # a run killed while writing it (older versions), or edited by hand
            raise NothingThere(f"{path} is not valid JSON ({err}); re-evaluate that run or remove the file") from None
        overrides_file = run / ".hydra" / "overrides.yaml"
        overrides = yaml.safe_load(overrides_file.read_text()) if overrides_file.is_file() else []
        for object, res in data.get("results", {}).items():
            row = {"run": str(run.relative_to(sweep_dir)), "overrides": " ".join(overrides or []), "task": data.get("task"),
                   "object": object, "frames": data.get("frames")}
            for policy in ("trained", "random"):
                if policy in res:
                    row[f"{policy}_metric_mean"] = res[policy]["metric"]["mean"]
                    row[f"{policy}_metric_std"] = res[policy]["metric"]["std"]
                    row[f"{policy}_reward_mean"] = res[policy]["episode_reward"]["mean"]
            rows.append(row)
    if not rows:
        raise NothingThere(f"no eval.json under {sweep_dir}: have the runs finished?")
    return rows


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A Markdown table.

    Examples:
        >>> print(markdown_table(["a", "b"], [[1, "x"]]))
        | a | b |
        |---|---|
        | 1 | x |
    """
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def to_markdown(rows: list[dict]) -> str:
    nan = float("nan")
    return markdown_table(
        ["run", "task", "object", "frames", "trained metric", "random metric", "trained reward"],
        [
            [r["overrides"] or r["run"], r["task"], r["object"], r["frames"],
             f"{r.get('trained_metric_mean', nan):.3g} ± {r.get('trained_metric_std', nan):.3g}",
             f"{r.get('random_metric_mean', nan):.3g} ± {r.get('random_metric_std', nan):.3g}",
             f"{r.get('trained_reward_mean', nan):.3g}"]
            for r in rows
        ],
    )


def _config(overrides: str) -> str:
    """A run's overrides without its seed: the runs of one config across seeds share it.

    Examples:
        >>> _config("task=lift seed=1 algo=ppo")
        'task=lift algo=ppo'
    """
    return " ".join(o for o in overrides.split() if not o.startswith("seed="))


def across_seeds(rows: list[dict]) -> list[dict]:
    """One row per config (the overrides less ``seed=``), task, object and frame count: every seed's
    trained metric, their mean ± std (population), IQM with its 95 % bootstrap CI
    (:func:`torchhand.experiments.stats.seed_summary`), and the random policy's mean beside it.

    Examples:
        >>> rows = [{"overrides": f"task=lift seed={s}", "task": "lift", "object": "egg", "frames": 10,
        ...          "trained_metric_mean": v, "random_metric_mean": 0.1} for s, v in [(0, 0.5), (1, 0.7)]]
        >>> (row,) = across_seeds(rows)
        >>> row["config"], row["n"], round(row["mean"], 3), round(row["std"], 3), row["seeds"]
        ('task=lift', 2, 0.6, 0.1, [0.5, 0.7])
    """
    from torchhand.experiments.stats import seed_summary

    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if "trained_metric_mean" in r:
            groups.setdefault((_config(r["overrides"]), r["task"], r["object"], r["frames"]), []).append(r)
    out = []
    for (config, task, object, frames), members in groups.items():
        summary = seed_summary([m["trained_metric_mean"] for m in members])
        randoms = [m["random_metric_mean"] for m in members if "random_metric_mean" in m]
        out.append({"config": config, "task": task, "object": object, "frames": frames, **summary,
                    "random_mean": sum(randoms) / len(randoms) if randoms else float("nan")})
    return out


def seeds_markdown(groups: list[dict]) -> str:
    return markdown_table(
        ["config", "task", "object", "frames", "seeds", "trained metric per seed", "mean ± std", "IQM [95% CI]",
         "random (mean)"],
        [[g["config"] or "(defaults)", g["task"], g["object"], g["frames"], g["n"], ", ".join(f"{v:.3g}" for v in g["seeds"]),
          f"{g['mean']:.3g} ± {g['std']:.3g}", f"{g['iqm']:.3g} [{g['iqm_ci_low']:.3g}, {g['iqm_ci_high']:.3g}]",
          f"{g['random_mean']:.3g}"] for g in groups],
    )


def summarize(sweep_dir: str | Path) -> list[dict]:
    """Print the tables (one row per run; one per config across its seeds) and write ``summary.md``
    and ``summary.csv`` into ``sweep_dir`` (atomically)."""
    sweep_dir = Path(sweep_dir)
    rows = collect(sweep_dir)
    table = to_markdown(rows) + "\n\nAcross seeds (a config's runs that differ only in `seed=`):\n\n" + seeds_markdown(
        across_seeds(rows))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=sorted({k for r in rows for k in r}))
    writer.writeheader()
    writer.writerows(rows)
    for name, text in (("summary.md", table + "\n"), ("summary.csv", buf.getvalue())):
        write_text_atomic(sweep_dir / name, text)
    print(table)
    return rows
