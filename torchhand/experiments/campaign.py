"""A campaign's per-seed file (``docs/data/*_campaign_seeds.json``): every seed of several runs of one
experiment, one row per run and policy, with the row statistics and the probability of improvement
between runs, recomputed from the seeds' values so that a reader can check every number.

A campaign gathers runs that were started one seed at a time over several sessions and machines, so
no single experiment report (``report.md``/``seeds.json``, one plan's jobs) holds them all. This module
adds a seed from its run's ``eval.json`` and recomputes everything derived from the per-seed values
with :mod:`torchhand.experiments.stats`::

    python -m torchhand.experiments.campaign docs/data/exp2_cube_paper_campaign_seeds.json explore/seed2
    python -m torchhand.experiments.campaign docs/data/exp2_cube_paper_campaign_seeds.json --check

The first reads ``experiments/exp2_cube/paper/explore/seed2/eval.json`` (``--root`` names another
directory), puts its trained and random means in the ``explore`` rows and rewrites the file
atomically. The second recomputes without writing and exits 1, listing what differs, if a stored
number does not follow from the per-seed values.

The file: ``experiment``, ``budget``, ``rows`` (each ``run``, ``object``, ``policy`` ``trained`` or
``random``, ``seeds``, ``metric_per_seed`` and the derived ``metric_mean``, ``metric_seed_std``,
``metric_iqm``, ``metric_iqm_ci``), ``probability_of_improvement`` (each ``x``, ``y``: two runs'
trained rows, and the derived value, ``ci``, ``n_x``, ``n_y``) and ``sources`` (per ``RUN/seedN``,
where its value came from).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

from torchhand.atomic import write_text_atomic
from torchhand.errors import UserError
from torchhand.experiments.report import _interval
from torchhand.experiments.stats import probability_of_improvement, probability_of_improvement_ci, seed_summary

# eval.json stores the means as computed; the campaign file keeps six decimals (the per-seed values
# are means over 200-1000 episodes, whose standard error is orders of magnitude above 1e-6)
DECIMALS = 6
# what --check tolerates between a stored and a recomputed number: JSON round-trips floats exactly,
# so anything above rounding noise is a number that does not follow from the seeds
TOLERANCE = 1e-9

_SPEC = re.compile(r"^(?P<run>[^/]+)/seed(?P<seed>\d+)$")


class CampaignError(UserError):
    """A seed spec, run or eval.json the campaign file cannot take; the message says what to fix."""


def parse_spec(spec: str) -> tuple[str, int]:
    """``"explore/seed2"`` -> ``("explore", 2)``.

    Examples:
        >>> parse_spec("rotate_z_shaped/seed3")
        ('rotate_z_shaped', 3)
    """
    m = _SPEC.match(spec)
    if m is None:
        raise CampaignError(f"{spec!r} is not RUN/seedN: name a run of the campaign and a seed, e.g. explore/seed2")
    return m["run"], int(m["seed"])


def row_stats(values: list[float]) -> dict:
    """The derived fields of a row from its per-seed values."""
    s = seed_summary(values)
    return {"metric_mean": s["mean"], "metric_seed_std": s["std"], "metric_iqm": s["iqm"],
            "metric_iqm_ci": _interval(s["iqm_ci_low"], s["iqm_ci_high"])}


def improvement_stats(x: list[float], y: list[float]) -> dict:
    """The derived fields of a probability-of-improvement entry (run x's seeds against run y's)."""
    low, high = probability_of_improvement_ci(x, y)
    return {"probability_of_improvement": probability_of_improvement(x, y),
            "ci": _interval(low, high), "n_x": len(x), "n_y": len(y)}


def recompute(doc: dict) -> dict:
    """Every derived number of ``doc`` from its per-seed values (in place; returns ``doc``)."""
    trained = {}
    for row in doc["rows"]:
        if len(row["seeds"]) != len(row["metric_per_seed"]):
            raise CampaignError(f"row {row['run']}/{row['policy']}: {len(row['seeds'])} seeds but "
                                f"{len(row['metric_per_seed'])} values; each seed needs one value")
        row.update(row_stats(row["metric_per_seed"]))
        if row["policy"] == "trained":
            trained[row["run"]] = row["metric_per_seed"]
    for entry in doc.get("probability_of_improvement", []):
        missing = [r for r in (entry["x"], entry["y"]) if r not in trained]
        if missing:
            raise CampaignError(f"probability of improvement {entry['x']} vs {entry['y']}: no trained row for "
                                f"{missing}; runs with one: {sorted(trained)}")
        entry.update(improvement_stats(trained[entry["x"]], trained[entry["y"]]))
    return doc


def add_seed(doc: dict, run: str, seed: int, eval_path: str | Path) -> dict:
    """Put seed ``seed`` of ``run`` from its ``eval.json`` in every row of that run (the trained and
    the random policy; a seed already there is replaced), record the source, and recompute."""
    rows = [r for r in doc["rows"] if r["run"] == run]
    if not rows:
        raise CampaignError(f"no run {run!r} in the campaign file; its runs: {sorted({r['run'] for r in doc['rows']})}")
    eval_path = Path(eval_path)
    if not eval_path.is_file():
        raise CampaignError(f"no evaluation at {eval_path}: evaluate the run first (recipes.experiment evaluates "
                            "each run it finishes; recipes.evaluate checkpoint=... evaluates one), or pass --root")
    ev = json.loads(eval_path.read_text())
    prov, results = ev.get("provenance", {}), ev.get("results", {})
    for row in rows:
        if row["object"] not in results or row["policy"] not in results[row["object"]]:
            raise CampaignError(f"{eval_path} has no {row['policy']} result for the {row['object']} "
                                f"(it has {sorted(results)}): is it the evaluation of {run}, seed {seed}?")
        value = round(float(results[row["object"]][row["policy"]]["metric"]["mean"]), DECIMALS)
        if not math.isfinite(value):
            raise CampaignError(f"{eval_path}: the {row['policy']} metric is {value}, not a number a row can hold")
        per_seed = dict(zip(row["seeds"], row["metric_per_seed"]))
        per_seed[seed] = value
        row["seeds"] = sorted(per_seed)
        row["metric_per_seed"] = [per_seed[s] for s in row["seeds"]]
    trained = results[rows[0]["object"]].get("trained", {})
    doc.setdefault("sources", {})[f"{run}/seed{seed}"] = {
        "eval.json": str(eval_path), "frames": ev.get("frames"), "episodes": trained.get("episodes"),
        "commit": prov.get("commit"), "threads": prov.get("torch_threads"), "cpu": prov.get("cpu")}
    return recompute(doc)


def differences(stored: dict, recomputed: dict) -> list[str]:
    """Where ``stored``'s derived numbers are not those recomputed from its per-seed values."""
    out = []

    def compare(where, a, b):
        if isinstance(a, list) or isinstance(b, list):
            if a is None or b is None or len(a) != len(b):
                out.append(f"{where}: stored {a}, recomputed {b}")
            else:
                for i, (u, v) in enumerate(zip(a, b)):
                    compare(f"{where}[{i}]", u, v)
        elif (a is None) != (b is None) or (a is not None and abs(float(a) - float(b)) > TOLERANCE):
            out.append(f"{where}: stored {a}, recomputed {b}")

    for s, r in zip(stored["rows"], recomputed["rows"]):
        for key in ("metric_mean", "metric_seed_std", "metric_iqm", "metric_iqm_ci"):
            compare(f"{s['run']}/{s['policy']} {key}", s.get(key), r[key])
    for s, r in zip(stored.get("probability_of_improvement", []), recomputed.get("probability_of_improvement", [])):
        for key in ("probability_of_improvement", "ci", "n_x", "n_y"):
            compare(f"PoI {s['x']} vs {s['y']} {key}", s.get(key), r[key])
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m torchhand.experiments.campaign", description=__doc__.split("\n\n")[0])
    parser.add_argument("file", type=Path, help="the campaign's per-seed JSON, e.g. docs/data/exp2_cube_paper_campaign_seeds.json")
    parser.add_argument("seeds", nargs="*", help="RUN/seedN to add from RUN's eval.json, e.g. explore/seed2")
    parser.add_argument("--root", type=Path, help="where the runs are (default experiments/<experiment>/<budget>)")
    parser.add_argument("--check", action="store_true", help="recompute without writing; exit 1 if a stored number differs")
    args = parser.parse_args(argv)
    if not args.file.is_file():
        parser.error(f"no campaign file at {args.file}")
    stored = json.loads(args.file.read_text())
    root = args.root or Path("experiments") / stored["experiment"] / stored["budget"]
    doc = json.loads(args.file.read_text())
    try:
        if args.check and args.seeds:
            raise CampaignError("--check recomputes what is in the file; add seeds without it")
        for spec in args.seeds:
            run, seed = parse_spec(spec)
            add_seed(doc, run, seed, root / run / f"seed{seed}" / "eval.json")  # recomputes
        if not args.seeds:
            recompute(doc)
    except CampaignError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.check:
        diff = differences(stored, doc)
        for line in diff:
            print(line)
        print(f"{args.file}: " + (f"{len(diff)} number(s) do not follow from the per-seed values" if diff
                                  else "every derived number follows from the per-seed values"))
        return 1 if diff else 0
    write_text_atomic(args.file, json.dumps(doc, indent=1) + "\n")
    for row in doc["rows"]:
        ci = row["metric_iqm_ci"]
        print(f"{row['run']:>20s} {row['policy']:7s} seeds {row['seeds']}  {row['metric_mean']:.4g} ± "
              f"{row['metric_seed_std']:.2g}  IQM {row['metric_iqm']:.4g} {ci}")
    for e in doc.get("probability_of_improvement", []):
        print(f"PoI {e['x']} vs {e['y']}: {e['probability_of_improvement']:.3g} {e['ci']} ({e['n_x']} x {e['n_y']} seeds)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
