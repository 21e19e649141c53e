"""Mutation score per module: mutmut plants one small bug at a time in the pure, fast modules and
runs the tests that cover the mutated function; a mutant the tests do not notice "survived".

    python benchmarks/mutation_score.py            # mutate, test, then the table
    python benchmarks/mutation_score.py --report   # the table of the last run only (mutants/ kept)

Which modules and which tests: ``[tool.mutmut]`` in pyproject.toml. mutmut works in a copy of the
tree (``mutants/``, git-ignored); the source is never touched. Prints a table per module and
writes ``benchmarks/results/mutation_score.json`` with every survivor's diff, for docs/testing.md.
mutmut (not cosmic-ray): it forks one warm interpreter per mutant instead of re-importing torch
for each, which is what makes ~1,000 mutants fit in minutes on two cores.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "mutation_score.json"
#: mutmut's statuses that mean "the tests noticed" and "they did not"
KILLED = {"killed", "timeout", "segfault"}
SURVIVED = {"survived"}


def mutmut(*args: str, check: bool = True) -> str:
    out = subprocess.run([sys.executable, "-m", "mutmut", *args], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    if check and out.returncode != 0:
        raise SystemExit(f"mutmut {' '.join(args)} failed:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return out.stdout


def module_of(mutant: str) -> str:
    """``torchhand.tasks.rewards.x_dropped__mutmut_1`` -> ``torchhand/tasks/rewards.py``
    (methods are ``...module.xǁClassǁmethod__mutmut_N``)."""
    dotted = re.split(r"\.xǁ|\.x_", mutant, maxsplit=1)[0]
    path = ROOT / Path(*dotted.split("."))
    return str((path / "__init__.py" if path.is_dir() else path.with_suffix(".py")).relative_to(ROOT))


def results() -> dict[str, str]:
    statuses = {}
    for line in mutmut("results", "--all", "true").splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and "__mutmut_" in name:
            statuses[name] = status.strip()
    return statuses


def diff_of(mutant: str) -> str:
    lines = mutmut("show", mutant, check=False).splitlines()
    return "\n".join(line for line in lines if line[:1] in "+-" and not line.startswith(("+++", "---")))


def main() -> None:
    from torchhand.atomic import write_json_atomic

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--report", action="store_true", help="only tabulate the last run")
    parser.add_argument("--max-children", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    if not args.report:
        # a fresh copy every time: mutmut 3.10 retests mutants whose tests changed but keeps its
        # cached verdicts when other files change (configs, data), so a reused copy can be stale
        shutil.rmtree(ROOT / "mutants", ignore_errors=True)
        subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(args.max_children)], cwd=ROOT,
                       env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}, check=False,
                       stdout=subprocess.DEVNULL)
    statuses = results()
    if not statuses:
        raise SystemExit("no mutmut results: run without --report first")
    per_module: dict[str, Counter] = defaultdict(Counter)
    survivors: dict[str, list[dict]] = defaultdict(list)
    for name, status in statuses.items():
        module = module_of(name)
        per_module[module][status] += 1
        if status in SURVIVED:
            survivors[module].append({"mutant": name, "diff": diff_of(name)})
    rows = []
    for module in sorted(per_module):
        c = per_module[module]
        killed, survived = sum(c[s] for s in KILLED), sum(c[s] for s in SURVIVED)
        tested = killed + survived
        rows.append({"module": module, "mutants": sum(c.values()), "killed": killed, "survived": survived,
                     "not_tested": sum(c.values()) - tested, "score": killed / tested if tested else float("nan")})
    print("| module | mutants | killed | survived | not covered | score |\n|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['module']} | {r['mutants']} | {r['killed']} | {r['survived']} | {r['not_tested']} | {r['score']:.1%} |")
    total_k, total_s = sum(r["killed"] for r in rows), sum(r["survived"] for r in rows)
    print(f"| **all** | {sum(r['mutants'] for r in rows)} | {total_k} | {total_s} | "
          f"{sum(r['not_tested'] for r in rows)} | {total_k / max(1, total_k + total_s):.1%} |")
    write_json_atomic(OUT, {"machine": {"cpu_count": os.cpu_count(), "python": platform.python_version()},
                            "tool": mutmut("--version").strip(), "modules": rows, "survivors": survivors})
    print(f"\nwritten {OUT.relative_to(ROOT)} ({total_s} survivors, each with its diff)")


if __name__ == "__main__":
    main()
