"""Env throughput: steps/s of a random policy on every backend, against the raw loops, in one run.

Rows: the gymnasium-robotics env stepped directly; raw ``mujoco.rollout`` of a batch of hands on a
persistent thread pool (the physics limit); ``make_base_env`` on the gym and native backends; and
``make_env`` for each task on both. Ratios are side by side from the same run.

    python benchmarks/env_throughput.py [--steps 2000] [--num-envs 32] [--object egg]

``--backend warp`` measures the MuJoCo Warp backend instead, against the number of hands: for each
``num_envs`` the raw MuJoCo Warp step (20 substeps of every world, no env), ``make_base_env`` and
``make_env('lift')`` on warp, and the native backend's ``make_base_env`` beside it on this machine's
cores; the device (GPU name or CPU), the versions and the first call's compile/cache-load time are
recorded with the table (docs/scaling.md):

    python benchmarks/env_throughput.py --backend warp --device cuda   # 256 ... 8192 hands
    python benchmarks/env_throughput.py --backend warp --device cpu    # Warp's CPU device: 4, 16, 64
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


def _sync(device: str) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize()


def time_batched(env, batch_steps: int, device: str = "cpu") -> float:
    """Hand-steps/s of ``batch_steps`` steps of the whole batch under a random policy, after a reset
    and a warm-up, the reset itself not timed (the settle costs 10 env steps per episode on either
    backend: ~10 % more at 100-step episodes)."""
    td = env.reset()
    td = env.rollout(2, auto_reset=False, tensordict=td, break_when_any_done=False)[..., -1]["next"]  # kernels (or CUDA graphs) ready
    _sync(device)
    start = time.perf_counter()
    env.rollout(batch_steps, auto_reset=False, tensordict=td, break_when_any_done=False)
    _sync(device)
    return batch_steps * max(1, env.batch_size.numel()) / (time.perf_counter() - start)


def time_warp_raw(env, batch_steps: int, device: str) -> float:
    """The MuJoCo Warp physics alone: random controls written into the worlds, 20 substeps of all of them."""
    base = env.base_env
    ctrl, n = base._tensors["ctrl"], base.num_envs
    low, high = base._ctrl_low.to(ctrl.dtype), base._ctrl_high.to(ctrl.dtype)
    generator = torch.Generator(device=ctrl.device).manual_seed(0)
    base._substeps(base._data, N_SUBSTEPS)  # warm-up (on CUDA: captures the graph)
    _sync(device)
    start = time.perf_counter()
    for _ in range(batch_steps):
        ctrl.copy_(low + (high - low) * torch.rand(ctrl.shape, generator=generator, device=ctrl.device))
        base._substeps(base._data, N_SUBSTEPS)
    _sync(device)
    return batch_steps * n / (time.perf_counter() - start)


def warp_sweep(args) -> None:
    """The warp backend against ``num_envs``, the native backend beside it: table and JSON."""
    import mujoco_warp
    import warp as wp

    device, obj = args.device, args.object
    counts = args.warp_num_envs or ([256, 512, 1024, 2048, 4096, 8192] if device.startswith("cuda") else [4, 16, 64])
    batch_steps = args.batch_steps or (50 if device.startswith("cuda") else 5)
    threads = os.cpu_count() or 1
    if device.startswith("cuda"):
        device_name = torch.cuda.get_device_name(torch.device(device))
    else:
        device_name = f"CPU: {platform.processor() or platform.machine()}, {threads} cores (Warp's CPU device)"
    rows, compile_s = [], None
    for n in counts:
        started = time.perf_counter()
        env = make_base_env(obj, backend="warp", num_envs=n, device=device, seed=0)
        env.reset()
        first = time.perf_counter() - started
        if compile_s is None:
            compile_s = round(first, 1)  # build + first reset: the kernels compiled or loaded from the cache
        row = {"num_envs": n, "warp_raw": time_warp_raw(env, batch_steps, device), "warp_base_env": time_batched(env, batch_steps, device)}
        env.close()
        lift = make_env("lift", obj, backend="warp", num_envs=n, device=device, seed=0, max_steps=100)
        row["warp_make_env_lift"] = time_batched(lift, batch_steps, device)
        lift.close()
        if not args.no_native:
            native = make_base_env(obj, num_envs=n, seed=0)
            row["native_base_env"] = time_batched(native, batch_steps)
            native.close()
        rows.append(row)
        print(f"  num_envs={n}: " + ", ".join(f"{k} {v:.0f}" for k, v in row.items() if k != "num_envs"), flush=True)
    print(f"\nobject={obj}  random policy  warp device: {device_name}  native: {threads} rollout threads"
          f"  first build + reset {compile_s} s (kernel compile or cache load)\n")
    print(f"{'num_envs':>8} {'warp raw':>10} {'warp base':>10} {'warp lift':>10} {'native base':>12} {'warp/native':>12}   (hand-steps/s)")
    print("-" * 70)
    for r in rows:
        nat = r.get("native_base_env")
        nat_text = "-" if nat is None else f"{nat:.0f}"
        ratio = "-" if nat is None else f"{r['warp_base_env'] / nat:.2f}x"
        print(f"{r['num_envs']:>8} {r['warp_raw']:>10.0f} {r['warp_base_env']:>10.0f} {r['warp_make_env_lift']:>10.0f} "
              f"{nat_text:>12} {ratio:>12}")
    result = {
        "benchmark": "env_throughput_warp",
        "object": obj,
        "device": device,
        "device_name": device_name,
        "batch_steps_per_row": batch_steps,
        "first_build_and_reset_s": compile_s,
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": {"processor": platform.processor() or platform.machine(), "cpus": threads, "torch": torch.__version__,
                    "mujoco": mujoco.__version__, "mujoco_warp": mujoco_warp.__version__, "warp": wp.__version__},
        "unit": "hand-steps/s (one hand-step: 20 substeps of 2 ms)",
        "rows": [{k: (round(v, 1) if isinstance(v, float) else v) for k, v in r.items()} for r in rows],
    }
    out = Path(args.out or f"benchmarks/results/env_throughput_warp_{torch.device(device).type}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out, result)
    print(f"written {out}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000, help="env steps per row (all hands together)")
    parser.add_argument("--num-envs", type=int, default=32)
    parser.add_argument("--object", default="egg")
    parser.add_argument("--out", default=None, help="default: benchmarks/results/env_throughput.json "
                        "(--backend warp: env_throughput_warp_<cpu|cuda>.json)")
    parser.add_argument("--backend", choices=["native", "warp"], default="native",
                        help="native: every backend and task at --num-envs (the default table); warp: the warp backend against num_envs")
    parser.add_argument("--device", default="cuda", help="--backend warp: cuda or cpu")
    parser.add_argument("--warp-num-envs", type=int, nargs="+", default=None,
                        help="--backend warp: the hand counts (default 256 ... 8192 on cuda, 4 16 64 on cpu)")
    parser.add_argument("--batch-steps", type=int, default=None, help="--backend warp: steps of the whole batch per row (default 50 on cuda, 5 on cpu)")
    parser.add_argument("--no-native", action="store_true", help="--backend warp: skip the native rows beside")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.backend == "warp":
        warp_sweep(args)
        return
    args.out = args.out or "benchmarks/results/env_throughput.json"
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
