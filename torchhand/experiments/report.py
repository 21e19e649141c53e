"""Experiment reports: cross-object tables in the thesis's layout, as Markdown and CSV, and the
statistics over seeds a reviewer asks for.

Each cell of the thesis-layout tables is the mean over seeds of the per-seed episode means, ± the
mean over seeds of the per-seed episode standard deviations (the thesis: "averaged among all
episodes and then averaged again between the 4 different models"); the spread of the per-seed
means is in the CSV (``*_seed_std``). The "over seeds" table lists every seed's value, mean ± std
over seeds, the interquartile mean with its 95 % bootstrap CI (:mod:`torchhand.experiments.stats`)
and, for the pairs ``plan.compare`` names, the probability of improvement; ``seeds.json`` holds
the same numbers.
"""

from __future__ import annotations

import csv
import io
import json
import math
import statistics
from collections import defaultdict
from pathlib import Path

from omegaconf import DictConfig

from torchhand.atomic import write_json_atomic, write_text_atomic
from torchhand.experiments.stats import probability_of_improvement, probability_of_improvement_ci, seed_summary
from torchhand.training.evaluate import METRIC_NAMES
from torchhand.training.summarize import markdown_table

QUANTITIES = ("metric", "episode_reward", "episode_length")


def job_rows(jobs) -> list[dict]:
    """One row per (job, evaluated object, policy) from the jobs' ``eval.json`` files."""
    rows = []
    for job in jobs:
        path = job.dir / "eval.json"
        if not path.is_file():
            continue
        data = json.loads(path.read_text())
        for obj, res in data.get("results", {}).items():
            for policy in ("trained", "random"):
                if policy not in res:
                    continue
                row = {"run": job.run, "label": job.label, "period": job.period, "seed": job.seed, "trained_on": job.object,
                       "object": obj, "policy": policy, "task": data.get("task"), "frames": data.get("frames")}
                for q in QUANTITIES:
                    row[f"{q}_mean"] = res[policy][q]["mean"]
                    row[f"{q}_std"] = res[policy][q]["std"]
                rows.append(row)
    return rows


def aggregate(rows: list[dict]) -> list[dict]:
    """Rows grouped over seeds: means of the episode means and stds, and the std of the seed means."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["run"], r["label"], r["period"], r["trained_on"], r["object"], r["policy"], r["task"])].append(r)
    out = []
    for (run, label, period, trained_on, obj, policy, task), members in groups.items():
        row = {"run": run, "label": label, "period": period, "trained_on": trained_on, "object": obj, "policy": policy,
               "task": task, "seeds": len(members), "frames": members[0]["frames"]}
        for q in QUANTITIES:
            means = [m[f"{q}_mean"] for m in members]
            row[f"{q}_mean"] = statistics.fmean(means)
            row[f"{q}_std"] = statistics.fmean(m[f"{q}_std"] for m in members)
            row[f"{q}_seed_std"] = statistics.pstdev(means) if len(means) > 1 else 0.0
        ordered = sorted(members, key=lambda m: m["seed"])
        summary = seed_summary([m["metric_mean"] for m in ordered])
        row["seed_list"] = " ".join(str(m["seed"]) for m in ordered)
        row["metric_per_seed"] = " ".join(f"{v:.6g}" for v in summary["seeds"])
        row["metric_iqm"], row["metric_iqm_ci_low"], row["metric_iqm_ci_high"] = (
            summary["iqm"], summary["iqm_ci_low"], summary["iqm_ci_high"])
        out.append(row)
    return out


def _interval(low: float, high: float) -> list[float] | None:
    """A CI for JSON: ``None`` (``null``) where there is none (one seed), since NaN is not JSON
    (RFC 8259): ``jq``, JavaScript's ``JSON.parse`` and strict parsers refuse it."""
    return None if math.isnan(low) or math.isnan(high) else [low, high]


def seed_table(agg: list[dict], compare: list[tuple[str, str]] = ()) -> tuple[str, dict]:
    """Markdown: a row per (run, object, policy) with every seed's key metric, mean ± std over seeds,
    IQM [95 % CI]; then P(improvement) for each ``(run, baseline)`` pair of ``compare``. Returns the
    table and the same numbers as a dict (``seeds.json``)."""
    rows, data = [], {"rows": [], "improvement": []}
    for r in sorted(agg, key=lambda r: (r["run"], r["object"], r["policy"] != "trained", r["period"] or 0)):
        seeds = [float(v) for v in r["metric_per_seed"].split()]
        ci = "—" if r["seeds"] < 2 else f"[{r['metric_iqm_ci_low']:.3g}, {r['metric_iqm_ci_high']:.3g}]"
        label = r["run"] if r["label"] == r["run"] else f"{r['run']} {r['label']}"
        rows.append([label, r["object"], r["policy"], int(r["seeds"]), ", ".join(f"{v:.3g}" for v in seeds),
                     f"{statistics.fmean(seeds):.3g} ± {statistics.pstdev(seeds) if len(seeds) > 1 else 0:.2g}",
                     f"{r['metric_iqm']:.3g} {ci}"])
        data["rows"].append({"run": r["run"], "label": r["label"], "object": r["object"], "policy": r["policy"],
                             "task": r["task"], "frames": r["frames"], "seeds": [int(s) for s in r["seed_list"].split()],
                             "metric_per_seed": seeds, "metric_mean": statistics.fmean(seeds),
                             "metric_seed_std": statistics.pstdev(seeds) if len(seeds) > 1 else 0.0,
                             "metric_iqm": r["metric_iqm"],
                             "metric_iqm_ci": _interval(r["metric_iqm_ci_low"], r["metric_iqm_ci_high"])})
    text = markdown_table(["run", "object", "policy", "seeds", "key metric per seed", "mean ± std over seeds",
                           "IQM [95 % CI]"], rows)
    pairs = []
    for run, baseline in compare:
        for mine in (r for r in agg if r["run"] == run and r["policy"] == "trained"):
            other = next((r for r in agg if r["run"] == baseline and r["policy"] == "trained" and r["object"] == mine["object"]), None)
            if other is None:
                continue
            x, y = ([float(v) for v in row["metric_per_seed"].split()] for row in (mine, other))
            p, (lo, hi) = probability_of_improvement(x, y), probability_of_improvement_ci(x, y)
            ci = "—" if min(len(x), len(y)) < 2 else f"[{lo:.2f}, {hi:.2f}]"
            pairs.append([f"{run} > {baseline}", mine["object"], f"{len(x)} vs {len(y)}", f"{p:.2f} {ci}"])
            data["improvement"].append({"run": run, "baseline": baseline, "object": mine["object"], "p": p, "ci": _interval(lo, hi)})
    if pairs:
        text += "\n\nprobability of improvement (a seed of the first beats a seed of the second; ties half)\n\n"
        text += markdown_table(["pair", "object", "seeds", "P(improvement) [95 % CI]"], pairs)
    return text, data


def _cell(row: dict | None, q: str) -> str:
    if row is None:
        return "—"
    return f"{row[f'{q}_mean']:.4g} ± {row[f'{q}_std']:.3g}"


def tables(agg: list[dict], curriculum: bool) -> str:
    """Markdown: per task (run) a table of rows (runs or curriculum periods) x evaluated objects."""
    objects = sorted({r["object"] for r in agg})
    parts = []
    by_run: dict[str, list[dict]] = defaultdict(list)
    for r in agg:
        by_run[r["run"] if curriculum else "all"].append(r)
    for run, members in by_run.items():
        index = {(r["label"], r["object"], r["policy"]): r for r in members}
        labels = list(dict.fromkeys(r["label"] for r in sorted(members, key=lambda r: (r["period"] or 0, r["label"]))))
        for q in QUANTITIES:
            task = members[0]["task"]
            title = {"metric": f"key metric ({METRIC_NAMES.get(task, 'metric')})" if curriculum else "key metric",
                     "episode_reward": "episode reward", "episode_length": "episode length"}[q]
            if not curriculum:
                # Table 4.4's layout: one row per run (each its own task), trained beside random
                body = [[label, *(_cell(index.get((label, o, p)), q) for o in objects for p in ("trained", "random"))]
                        for label in labels]
                parts.append(markdown_table([title, *(f"{o} {p}" for o in objects for p in ("trained", "random"))], body))
                continue
            body = [[label, *(_cell(index.get((label, o, "trained")), q) for o in objects)] for label in labels]
            body.append(["random policy", *(_cell(index.get((labels[0], o, "random")), q) for o in objects)])
            if len(labels) > 1:
                # Table 4.10: the average over every period's model, per object
                avg = []
                for o in objects:
                    vals = [index[(lab, o, "trained")][f"{q}_mean"] for lab in labels if (lab, o, "trained") in index]
                    avg.append(f"{statistics.fmean(vals):.3g}" if vals else "—")
                body.append(["average over periods", *avg])
            header = [f"{run}: {title}" if curriculum else title, *objects]
            parts.append(markdown_table(header, body))
    return "\n\n".join(parts)


def read_report_csv(path: Path) -> list[dict]:
    """Aggregated rows written by :func:`write_report` (numbers parsed back)."""
    rows = []
    with open(path) as f:
        for r in csv.DictReader(f):
            for k, v in r.items():
                if k.endswith(("_mean", "_std")) or k in ("seeds", "frames"):
                    r[k] = float(v)
            r["period"] = int(r["period"]) if r.get("period") not in (None, "", "None") else None
            rows.append(r)
    return rows


def comparison(agg: list[dict], other: list[dict], names: tuple[str, str]) -> str:
    """Tables 4.7-4.10: per task, each period's model on each object, ``other`` (e.g. the raw
    controller) beside ``agg`` (e.g. the forward model); then the averages over periods."""
    objects = sorted({r["object"] for r in agg})
    parts = []
    for run in dict.fromkeys(r["run"] for r in agg):
        mine = {(r["label"], r["object"]): r for r in agg if r["run"] == run and r["policy"] == "trained"}
        theirs = {(r["label"], r["object"]): r for r in other if r["run"] == run and r["policy"] == "trained"}
        labels = list(dict.fromkeys(r["label"] for r in sorted((r for r in agg if r["run"] == run), key=lambda r: r["period"] or 0)))
        header = [f"{run}: key metric", *(f"{o} {n}" for o in objects for n in names)]
        body = [[label, *(_cell(src.get((label, o)), "metric") for o in objects for src in (theirs, mine))] for label in labels]
        avg = []
        for o in objects:
            for src in (theirs, mine):
                vals = [src[(lab, o)]["metric_mean"] for lab in labels if (lab, o) in src]
                avg.append(f"{statistics.fmean(vals):.3g}" if vals else "—")
        body.append(["average over periods (Table 4.10)", *avg])
        parts.append(markdown_table(header, body))
    return "\n\n".join(parts)


def write_report(cfg: DictConfig, jobs, root: str | Path) -> list[dict]:
    """``report.md`` and ``report.csv`` in ``root`` (atomic), from the jobs' evaluations."""
    root = Path(root)
    agg = aggregate(job_rows(jobs))
    if not agg:
        raise FileNotFoundError(f"no evaluations under {root}: have the runs finished?")
    curriculum = cfg.plan.kind == "curriculum"
    seeds = max(r["seeds"] for r in agg)
    head = (f"# {cfg.plan.name} ({cfg.budget} budget, {seeds} seed(s))\n\n"
            f"{cfg.plan.get('description', '')}\n\nmean ± std over episodes, averaged over seeds; "
            f"columns: the object evaluated on.\n\n")
    if not curriculum:
        # rows are runs: label the first column with the run name
        for r in agg:
            r["label"] = r["run"]
    text = head + tables(agg, curriculum) + "\n"
    compare = [tuple(pair) for pair in cfg.plan.get("compare", [])]
    over_seeds, seed_data = seed_table(agg, compare)
    text += ("\n## Over seeds\n\nthe key metric of each seed (its mean over the evaluation episodes), the "
             "interquartile mean over seeds with a 95 % percentile-bootstrap CI (scipy.stats)\n\n" + over_seeds + "\n")
    levels = cfg.plan.get("efficiency")
    if levels:
        from torchhand.experiments.efficiency import WINDOW, efficiency_table

        tasks = {r["run"]: r["task"] for r in agg}  # what each run's eval.json says it trained
        table, seed_data["efficiency"] = efficiency_table(jobs, dict(levels), tasks)
        if table:
            text += (f"\n## Sample efficiency\n\nframes until the training curve (`train/<metric>`, the stochastic "
                     f"policy, trailing mean of {WINDOW} batches) first reaches the level\n\n" + table + "\n")
    write_json_atomic(root / "seeds.json", {"experiment": cfg.plan.name, "budget": cfg.budget, **seed_data})
    other = cfg.plan.get("compare_with")
    if other:
        other_csv = Path(cfg.experiment_dir) / other / cfg.budget / "report.csv"
        if other_csv.is_file():
            text += (f"\n## Beside {other}\n\nthe same periods and objects, {other} (without the forward model) "
                     f"beside this experiment (with it)\n\n" + comparison(agg, read_report_csv(other_csv), (other.split("_")[0], "fm")) + "\n")
        else:
            text += f"\n(no comparison: {other_csv} does not exist; run {other} at budget={cfg.budget} for it)\n"
    write_text_atomic(root / "report.md", text)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(agg[0]))
    writer.writeheader()
    writer.writerows(agg)
    write_text_atomic(root / "report.csv", buf.getvalue())
    print((root / "report.md").read_text())
    return agg
