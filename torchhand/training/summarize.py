"""Collect a sweep's evaluations into one table (Markdown and CSV)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import yaml

from torchhand.atomic import write_text_atomic


def collect(sweep_dir: str | Path) -> list[dict]:
    """One row per (run, evaluated object) found under ``sweep_dir``."""
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"no sweep directory {sweep_dir}: pass the directory Hydra printed for the multirun")
    rows = []
    for path in sorted(sweep_dir.rglob("eval.json")):
        run = path.parent
        data = json.loads(path.read_text())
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
        raise FileNotFoundError(f"no eval.json under {sweep_dir}: have the runs finished?")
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


def summarize(sweep_dir: str | Path) -> list[dict]:
    """Print the table and write ``summary.md`` and ``summary.csv`` into ``sweep_dir`` (atomically)."""
    sweep_dir = Path(sweep_dir)
    rows = collect(sweep_dir)
    table = to_markdown(rows)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=sorted({k for r in rows for k in r}))
    writer.writeheader()
    writer.writerows(rows)
    for name, text in (("summary.md", table + "\n"), ("summary.csv", buf.getvalue())):
        write_text_atomic(sweep_dir / name, text)
    print(table)
    return rows
