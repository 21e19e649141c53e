"""Env throughput: steps/s of a random policy on every backend, against the raw loops, in one run.

Rows: the gymnasium-robotics env stepped directly; raw ``mujoco.rollout`` of a batch of hands on a
persistent thread pool (the physics limit); ``make_base_env`` on the gym and native backends; and
``make_env`` for each task on both. Ratios are side by side from the same run.

    python benchmarks/env_throughput.py [--steps 2000] [--num-envs 32] [--object egg]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import mujoco
import numpy as np
import torch
from mujoco import rollout

from torchhand import make_base_env, make_env
from torchhand.atomic import write_json_atomic
from torchhand.envs import hand_model
from torchhand.envs.gym_backend import gym_id
from torchhand.envs.model import N_SUBSTEPS, import_gymnasium_robotics
from torchhand.tasks import TASKS


def stock_gym_env(object: str):
    """gymnasium-robotics' own env through ``gym.make`` (its wrappers included), with only its joint
    helpers replaced by torchhand's corrected ones: on MuJoCo >= 3.12 the stock helpers fail on the
    first reset (torchhand/envs/gym_compat.py). Nothing else of the stock env changes."""
    import dataclasses

    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    from torchhand.envs.gym_compat import JOINT_SAFE_UTILS

    import_gymnasium_robotics()
    spec = gym.spec(gym_id(object, "continuous"))

    class Stock(load_env_creator(spec.entry_point)):
        def _initialize_simulation(self):
            self._utils = JOINT_SAFE_UTILS
            super()._initialize_simulation()

    return gym.make(dataclasses.replace(spec, entry_point=Stock))


def time_raw_gym(object: str, steps: int) -> float:
    env = stock_gym_env(object)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps, 20))
    start = time.perf_counter()
    for i, a in enumerate(actions):
        env.step(a)
        if (i + 1) % 100 == 0:  # the same 100-step episodes as torchhand's
            env.reset()
    return steps / (time.perf_counter() - start)


def time_raw_rollout(object: str, num_envs: int, steps: int, nthread: int) -> float:
    """The physics alone: uniform random controls held 20 substeps, all hands in one call per step."""
    hand = hand_model(object)
    model = hand.model
    pool = rollout.Rollout(nthread=nthread)
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    env = make_base_env(object, num_envs=num_envs, seed=0)
    env.reset()
    state = env.base_env.state.copy()  # settled starts, as the envs use
    rng = np.random.default_rng(0)
    n_calls = max(1, steps // num_envs)
    start = time.perf_counter()
    for _ in range(n_calls):
        ctrl = hand.to_angles(rng.uniform(-1, 1, size=(num_envs, hand.nu)))
        out, _ = pool.rollout(model, datas, state, np.repeat(ctrl[:, None], N_SUBSTEPS, axis=1), nstep=N_SUBSTEPS)
        state = out[:, -1].copy()
    return n_calls * num_envs / (time.perf_counter() - start)


def time_torchrl(env, steps: int) -> float:
    per_call = max(1, env.batch_size.numel())
    env.rollout(3, break_when_any_done=False)  # warm-up: specs, first reset
    n = max(1, steps // per_call)
    start = time.perf_counter()
    env.rollout(n, break_when_any_done=False)
    return n * per_call / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000, help="env steps per row (all hands together)")
    parser.add_argument("--num-envs", type=int, default=32)
    parser.add_argument("--object", default="egg")
    parser.add_argument("--out", default="benchmarks/results/env_throughput.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    n, obj, steps = args.num_envs, args.object, args.steps
    threads = os.cpu_count() or 1

    rows = [("gymnasium-robotics env.step (1 env, raw)", time_raw_gym(obj, steps))]
    rows.append((f"mujoco.rollout ({n} hands, {threads} threads, raw)", time_raw_rollout(obj, n, steps * 2, threads)))
    rows.append(("make_base_env gym", time_torchrl(make_base_env(obj, backend="gym", seed=0), steps)))
    rows.append((f"make_base_env native x{n}", time_torchrl(make_base_env(obj, num_envs=n, seed=0), steps * 2)))
    for task in sorted(TASKS):
        rows.append((f"make_env({task!r}) gym", time_torchrl(make_env(task, obj, backend="gym", seed=0, max_steps=100), steps)))
        rows.append((f"make_env({task!r}) native x{n}", time_torchrl(make_env(task, obj, num_envs=n, seed=0, max_steps=100), steps * 2)))
    # the cost of the forward-model encoder the policy sees with fm=on
    rows.append((f"make_env('lift', fm='default') native x{n}", time_torchrl(make_env("lift", obj, num_envs=n, seed=0, max_steps=100, fm="default"), steps * 2)))
    gym_rate, raw_rate = rows[0][1], rows[1][1]
    print(f"\nobject={obj}  random policy  torch threads=1  rollout threads={threads}\n")
    print(f"{'configuration':<46} {'steps/s':>8} {'vs raw gym':>11} {'vs raw rollout':>15}")
    print("-" * 83)
    for name, rate in rows:
        print(f"{name:<46} {rate:>8.0f} {rate / gym_rate:>10.2f}x {rate / raw_rate:>14.0%}")
    by_name = dict(rows)
    native, gym = by_name[f"make_base_env native x{n}"], by_name["make_base_env gym"]
    print(f"\nnative / gym base env: {native / gym:.2f}x   native / raw rollout: {native / raw_rate:.0%}")
    fm_ratio = by_name[f"make_env('lift', fm='default') native x{n}"] / by_name[f"make_env('lift') native x{n}"]
    print(f"lift with the forward-model encoder / without: {fm_ratio:.2f}x")
    result = {
        "benchmark": "env_throughput",
        "object": obj,
        "num_envs": n,
        "rollout_threads": threads,
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": {"processor": platform.processor() or platform.machine(), "cpus": threads, "torch": torch.__version__, "mujoco": mujoco.__version__},
        "rows": [{"configuration": k, "steps_per_s": round(v, 1), "ratio_to_raw_gym": round(v / gym_rate, 3), "ratio_to_raw_rollout": round(v / raw_rate, 3)} for k, v in rows],
        "native_over_gym_base": round(native / gym, 3),
        "native_over_raw_rollout": round(native / raw_rate, 3),
        "fm_encoding_over_plain_lift": round(fm_ratio, 3),
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out, result)  # a killed run never leaves half a file
    print(f"written {out}")


if __name__ == "__main__":
    main()
