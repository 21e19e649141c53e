"""Fit a config's batch sizes, warm-up and checkpoint interval to its frame budget.

Any short run (a small ``total_frames`` on the command line) must still train, log losses and save
a checkpoint, so the sizes that a long run uses shrink to fit a short one. ``total_frames`` is
rounded up to a whole number of collector batches, so a resumed run ends at exactly the same count
(and ``stop_frames``, where a run stops early, likewise).
"""

from __future__ import annotations

import math

from omegaconf import DictConfig, OmegaConf


def fit_budget(cfg: DictConfig) -> tuple[DictConfig, list[str]]:
    """Return a copy of ``cfg`` fitted to ``cfg.total_frames`` and the list of what changed."""
    cfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    total = int(cfg.total_frames)
    if total < 1:
        raise ValueError(f"total_frames={cfg.total_frames} must be >= 1")
    notes: list[str] = []

    def shrink(node, key, value):
        value = int(value)
        if node[key] != value:
            notes.append(f"{key}: {node[key]} -> {value}")
            node[key] = value

    algo = cfg.algo
    # The collector steps every env of the batch together: batches are whole numbers of env steps.
    n_envs = int(cfg.env.get("num_envs") or 1) if cfg.env.backend != "gym" else 1
    if n_envs > 1:
        shrink(algo, "frames_per_batch", math.ceil(algo.frames_per_batch / n_envs) * n_envs)
    from torchhand.training.agents import agent_kind

    if agent_kind(algo) == "ppo":
        shrink(algo, "frames_per_batch", _whole(max(16, min(algo.frames_per_batch, total // 2 or 1)), n_envs))
        shrink(algo, "minibatch_size", min(algo.minibatch_size, algo.frames_per_batch))
    else:
        shrink(algo, "frames_per_batch", _whole(max(1, min(algo.frames_per_batch, total // 8 or 1)), n_envs))
        # The collector plays random actions for whole batches: keep the warm-up a whole number of them.
        warmup = min(algo.init_random_frames, total // 4)
        shrink(algo, "init_random_frames", math.ceil(warmup / algo.frames_per_batch) * algo.frames_per_batch if warmup else 0)
        shrink(algo, "batch_size", max(1, min(algo.batch_size, max(algo.init_random_frames, algo.frames_per_batch))))
        shrink(algo, "buffer_size", max(algo.buffer_size, algo.batch_size))
    fpb = algo.frames_per_batch
    rounded = math.ceil(total / fpb) * fpb
    if rounded != total:
        notes.append(f"total_frames: {total} -> {rounded} (a whole number of {fpb}-frame batches)")
        cfg.total_frames = rounded
    stop = cfg.get("stop_frames")
    if isinstance(stop, int) and not isinstance(stop, bool) and 1 <= stop <= total:  # (else refused by name later)
        stop_rounded = min(rounded, math.ceil(stop / fpb) * fpb)  # the collector stops on a batch's end
        if stop_rounded != stop:
            notes.append(f"stop_frames: {stop} -> {stop_rounded} (a whole number of {fpb}-frame batches)")
            cfg.stop_frames = stop_rounded
    every = max(fpb, min(int(cfg.checkpoint_every), max(fpb, rounded // 2)))
    every = math.ceil(every / fpb) * fpb
    if every != cfg.checkpoint_every:
        notes.append(f"checkpoint_every: {cfg.checkpoint_every} -> {every}")
        cfg.checkpoint_every = every
    return cfg, notes


def _whole(frames: int, n_envs: int) -> int:
    """``frames`` rounded up to a whole number of steps of ``n_envs`` envs."""
    return math.ceil(frames / n_envs) * n_envs
