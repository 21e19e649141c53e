"""``recipes.collect``: record transitions of a random policy or a trained checkpoint to disk.

The application side of :mod:`torchhand.data.collect`: it builds the env (``make_env``) or loads
the policy with the env it was trained for (``load_policy``), then calls :func:`~torchhand.data.collect`.
"""

from __future__ import annotations

import time
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from torchhand.data.collect import collect
from torchhand.data.transitions import TransitionWriter, size_on_disk
from torchhand.envs.constants import OBJECTS, check_choice
from torchhand.make import make_env
from torchhand.training.policy import load_policy
from torchhand.transforms import state_layout_of


def collect_from_cfg(cfg: DictConfig) -> dict:
    """``recipes.collect``: record ``cfg.frames`` transitions per object of ``cfg.objects``."""
    objects = list(cfg.objects) if not isinstance(cfg.objects, str) else [cfg.objects]
    for obj in objects:
        check_choice("object", obj, OBJECTS)
    if int(cfg.frames) < 1:
        raise ValueError(f"frames={cfg.frames} must be >= 1 (transitions per object)")
    out = Path(cfg.out)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(1)  # the rollout pool has the cores; the policy is one small MLP
    started = time.perf_counter()
    writer = None
    task = cfg.task
    for i, obj in enumerate(objects):
        seed = int(cfg.seed) + 1000 * i
        if cfg.policy == "random":
            env = make_env(task, obj, synergy=cfg.synergy, num_envs=cfg.num_envs, seed=seed, touch=cfg.get("touch", "continuous"))
            policy = None
        else:
            env, policy, payload = load_policy(cfg.policy, object=obj, seed=seed, batched=True)
            task = payload["meta"]["task"]
        if writer is None:
            touch = cfg.get("touch", "continuous") if cfg.policy == "random" else OmegaConf.create(payload["meta"]["config"]).env.get("touch", "continuous")
            info = {"policy": str(cfg.policy), "seed": int(cfg.seed), "touch": touch, "config": OmegaConf.to_yaml(cfg)}
            writer = TransitionWriter(out, state_layout_of(env), tasks=[task], chunk_size=cfg.chunk_size, info=info)
        elif task not in writer.meta["tasks"]:
            writer.meta["tasks"].append(task)
        collect(env, policy, writer, frames=int(cfg.frames), object=obj, task=task,
                frames_per_batch=int(cfg.frames_per_batch), progress=cfg.progress)
        writer.flush()  # one object's rows never wait in memory while the next one collects
        env.close()
    writer.close()
    elapsed = time.perf_counter() - started
    n = writer.meta["num_transitions"]
    size = size_on_disk(out)
    summary = {
        "dataset": str(out),
        "transitions": n,
        "per_object": writer.meta["transitions_per_object"],
        "bytes": size,
        "mb_per_million": size / max(n, 1) * 1e6 / 2**20,
        "seconds": elapsed,
    }
    print(
        f"\n{n} transitions in {writer.meta['num_chunks']} chunks at {out} ({size / 2**20:.1f} MiB on disk, "
        f"{summary['mb_per_million']:.0f} MiB per million transitions), {elapsed:.0f} s"
        f"\nper object: {summary['per_object']}\ntrain a forward model: python -m recipes.train_fm dataset={out}"
    )
    return summary
