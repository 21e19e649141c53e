"""End-to-end training throughput: PPO and SAC on lift/egg, collection and update time apart.

Runs ``torchhand.training.train`` in-process (logging and progress bar off, no evaluation episodes
beyond one) and reports frames/s over the training loop.

    python benchmarks/train_throughput.py [--ppo-frames 8192] [--sac-frames 6000] [--out benchmarks/results/train_throughput.json]

``--backend warp`` runs the batched rows on the MuJoCo Warp backend instead (``env=warp_gpu`` with
``--num-envs`` hands, the env and the learner on ``--device``; the collector.sync=false rows, which
need worker processes of the native backend, are left out):

    python benchmarks/train_throughput.py --backend warp --device cuda --num-envs 4096 --ppo-frames 1310720 --sac-frames 0 --no-gym
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from torchhand.atomic import write_json_atomic
from torchhand.training import train

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def measure(algo: str, frames: int, extra: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as run_dir, initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(
            "config",
            overrides=[f"algo={algo}", "task=lift", "object=egg", f"total_frames={frames}", "logger=none", "progress=false",
                       "eval_episodes=1", f"run_dir={run_dir}", f"checkpoint_every={frames}", *extra],
        )
        out = train(cfg)
    loop = out["perf/collect_total_s"] + out["perf/update_total_s"]
    return {
        "algo": algo,
        "frames": out["perf/frames_trained"],
        "frames_per_s": out["perf/frames_trained"] / loop,
        "collect_s": out["perf/collect_total_s"],
        "update_s": out["perf/update_total_s"],
        "collect_frames_per_s": out["perf/frames_trained"] / out["perf/collect_total_s"],
        "overrides": extra,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ppo-frames", type=int, default=16384)
    parser.add_argument("--sac-frames", type=int, default=4096, help="0 skips the SAC rows")
    parser.add_argument("--num-envs", type=int, default=32)
    parser.add_argument("--no-gym", action="store_true", help="skip the gym-backend rows (the slow ones)")
    parser.add_argument("--no-compile", action="store_true", help="skip the algo.compile=true rows")
    parser.add_argument("--no-async", action="store_true", help="skip the collector.sync=false rows (PPO, obs_norm off)")
    parser.add_argument("--backend", choices=["native", "warp"], default="native", help="the batched rows' backend")
    parser.add_argument("--device", default="cuda", help="--backend warp: where the env and the learner run (cuda or cpu)")
    parser.add_argument("--out", default="benchmarks/results/train_throughput.json")
    args = parser.parse_args()
    gym, native = ["env.backend=gym"], ["env.backend=native", f"env.num_envs={args.num_envs}"]
    label = f"native x{args.num_envs}"
    if args.backend == "warp":
        native, label, args.no_async = ["env=warp_gpu", f"env.num_envs={args.num_envs}", f"device={args.device}"], f"warp x{args.num_envs} {args.device}", True
    # SAC's warm-up of random actions would inflate the rate: keep it to one batch.
    sac = ["algo.init_random_frames=1024"]
    # compile time is counted: it is paid inside the first update (perf/update_total_s)
    compiled = [] if args.no_compile else [["algo.compile=true"]]
    rows = []
    for algo, frames, extra in (("ppo", args.ppo_frames, []), ("sac", args.sac_frames, sac)):
        if frames <= 0:  # --sac-frames 0: the PPO rows only
            continue
        if not args.no_gym:
            rows.append({"backend": "gym", "compile": False, **measure(algo, frames, gym + extra)})
        for c in [[], *compiled]:
            rows.append({"backend": label, "compile": bool(c), **measure(algo, frames, native + extra + c)})
    if not args.no_async:
        # collection overlapped with the update (collector.sync=false: a worker process keeps
        # stepping the hands while this one updates). It needs env.obs_norm=false, so its yardstick
        # is a synchronous run of that same config: e2e/collect is the overlapped run's frames/s over
        # the synchronous run's collect-only rate (in the overlapped run "collect s" is only the
        # time the learner waited for a batch). The learner takes one torch thread, so the worker's
        # rollout threads keep the cores while it updates.
        base = {"backend": label, "compile": False, "collector": "sync",
                **measure("ppo", args.ppo_frames, native + ["env.obs_norm=false"])}
        over = {"backend": label, "compile": False, "collector": "async",
                **measure("ppo", args.ppo_frames, native + ["env.obs_norm=false", "collector.sync=false", "torch_threads=1"])}
        over["wait_s"] = over["collect_s"]
        over["collect_frames_per_s"] = base["collect_frames_per_s"]
        over["speedup_over_sync"] = over["frames_per_s"] / base["frames_per_s"]
        rows += [base, over]
    print(f"\nlift/egg, same config but the backend, {os.cpu_count()} cores\n")
    print(f"{'algo':<5} {'backend':<11} {'compile':<8} {'collector':<9} {'frames':>7} {'frames/s':>9} {'collect s':>10} {'update s':>9} "
          f"{'collect-only fps':>17} {'e2e/collect':>12}")
    print("-" * 106)
    for r in rows:
        r["end_to_end_over_collect_only"] = r["frames_per_s"] / r["collect_frames_per_s"]
        print(f"{r['algo']:<5} {r['backend']:<11} {str(r['compile']):<8} {r.get('collector', 'sync'):<9} {r['frames']:>7} {r['frames_per_s']:>9.0f} {r['collect_s']:>10.1f} "
              f"{r['update_s']:>9.1f} {r['collect_frames_per_s']:>17.0f} {r['end_to_end_over_collect_only']:>11.2f}x")
    for algo in ("ppo", "sac"):
        g = [r for r in rows if r["algo"] == algo and r["backend"] == "gym"]
        n = [r for r in rows if r["algo"] == algo and r["backend"] != "gym" and not r["compile"] and "collector" not in r]
        if g and n:
            print(f"{algo}: {n[0]['backend']} / gym = {n[0]['frames_per_s'] / g[0]['frames_per_s']:.2f}x")
    for r in rows:
        if "speedup_over_sync" in r:
            print(f"ppo, obs_norm off: collector.sync=false / sync = {r['speedup_over_sync']:.2f}x end to end")
    result = {
        "benchmark": "train_throughput",
        "task": "lift",
        "object": "egg",
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": {"processor": platform.processor() or platform.machine(), "torch": torch.__version__, "cpus": os.cpu_count()},
        "rows": rows,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out, result)  # a killed run never leaves half a file
    print(f"\nwritten {out}")


if __name__ == "__main__":
    main()
