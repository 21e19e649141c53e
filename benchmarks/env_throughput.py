"""Env throughput: steps/s of the raw gymnasium-robotics env, make_base_env and make_env per task.

Random policy, one process, one thread, all measured in one run so the ratios are side by side.

    python benchmarks/env_throughput.py [--steps 2000] [--object egg] [--out benchmarks/results/env_throughput.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch

from torchhand import make_base_env, make_env
from torchhand.envs.gym_backend import gym_id
from torchhand.envs.model import import_gymnasium_robotics
from torchhand.tasks import TASKS


def time_raw_gym(object: str, steps: int) -> float:
    import gymnasium as gym

    import_gymnasium_robotics()
    env = gym.make(gym_id(object, "continuous"))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(steps, 20))
    start = time.perf_counter()
    for i, a in enumerate(actions):
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated or (i + 1) % 100 == 0:  # same 100-step episodes as torchhand's
            env.reset()
    return steps / (time.perf_counter() - start)


def time_torchrl(env, steps: int) -> float:
    env.rollout(10, break_when_any_done=False)  # warm-up: specs, first reset
    start = time.perf_counter()
    env.rollout(steps, break_when_any_done=False)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--object", default="egg")
    parser.add_argument("--out", default="benchmarks/results/env_throughput.json")
    args = parser.parse_args()
    torch.set_num_threads(1)

    rows = [("gymnasium-robotics env.step (raw)", time_raw_gym(args.object, args.steps))]
    rows.append(("make_base_env (gym backend)", time_torchrl(make_base_env(args.object, seed=0), args.steps)))
    for task in sorted(TASKS):
        env = make_env(task, args.object, seed=0, max_steps=100)
        rows.append((f"make_env({task!r}) adhoc + delta", time_torchrl(env, args.steps)))
    raw = rows[0][1]
    print(f"\nobject={args.object}  steps={args.steps}  random policy, 1 thread\n")
    print(f"{'configuration':<40} {'steps/s':>9} {'vs raw gym':>11}")
    print("-" * 62)
    for name, rate in rows:
        print(f"{name:<40} {rate:>9.0f} {rate / raw:>10.2f}x")
    result = {
        "benchmark": "env_throughput",
        "object": args.object,
        "steps": args.steps,
        "machine": {"processor": platform.processor() or platform.machine(), "python": platform.python_version(), "torch": torch.__version__},
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "rows": [{"configuration": name, "steps_per_s": round(rate, 1), "ratio_to_raw_gym": round(rate / raw, 3)} for name, rate in rows],
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=2))
    tmp.replace(out)  # atomic: a killed run never leaves half a file
    print(f"\nwritten {out}")


if __name__ == "__main__":
    main()
