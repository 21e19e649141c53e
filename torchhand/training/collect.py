"""``recipes.collect``: record transitions of a random policy or a trained checkpoint to disk.

The application side of :mod:`torchhand.data.collect`: it builds the env (``make_env``) or loads
the policy with the env it was trained for (``load_policy``), then calls :func:`~torchhand.data.collect`.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from torchhand.data.collect import collect
from torchhand.data.transitions import TransitionWriter, read_meta, size_on_disk
from torchhand.envs.constants import OBJECTS, check_choice
from torchhand.errors import UserError, named
from torchhand.make import make_env
from torchhand.training.interrupt import GracefulStop, Interrupted
from torchhand.training.policy import load_policy
from torchhand.training.schema import COLLECT_RULES, validate
from torchhand.transforms import state_layout_of


def collect_from_cfg(cfg: DictConfig) -> dict:
    """``recipes.collect``: ``cfg.frames`` transitions per object of ``cfg.objects``, in ``cfg.out``.

    The same command again completes a dataset that a kill or Ctrl-C cut short: an object that
    already holds ``frames`` transitions of the task is skipped, a partial one gets the rest (from
    fresh episodes: the seed moves on with the rows already there, so no episode is recorded twice).
    To record more, raise ``frames``. A dataset recorded by another policy, touch mode or synergy
    is refused (its rows would not be one source); write those to a directory of their own and
    train on both (``recipes.train_fm dataset=[A,B]``). SIGINT or SIGTERM keeps what was recorded
    up to the batch in progress and exits with 128 + the signal.
    """
    validate(cfg, COLLECT_RULES)
    objects = list(cfg.objects) if not isinstance(cfg.objects, str) else [cfg.objects]
    with named("objects", objects):
        if not objects:
            raise UserError("name at least one object, e.g. objects=[cube,egg,pen]")
        for obj in objects:
            check_choice("object", obj, OBJECTS)
        if len(set(objects)) < len(objects):  # frames is per object: a second copy would double one object's count
            raise UserError("an object is named twice; frames is the count per object: raise it to record more")
    out = Path(cfg.out)
    source = {"policy": _source_name(cfg.policy)}
    if cfg.policy == "random":
        source.update(touch=cfg.get("touch", "continuous"), synergy=str(cfg.synergy))
    have = _recorded(out, source)
    torch.set_num_threads(1)  # the rollout pool has the cores; the policy is one small MLP
    started = time.perf_counter()
    with GracefulStop() as stop:
        writer = _record(cfg, objects, out, source, have, stop)
    if stop.requested:
        counts = writer.meta["transitions_per_task"] if writer is not None else have
        print(f"\n{signal.Signals(stop.signum).name}: stopped; {out} holds {counts}. The same command completes it.",
              flush=True)
        raise Interrupted(128 + stop.signum)
    if writer is None:  # every object was complete already
        meta = read_meta(out)
        writer = TransitionWriter(out, meta["layout"], tasks=meta["tasks"], chunk_size=cfg.chunk_size)
    writer.close()
    elapsed = time.perf_counter() - started
    n = writer.meta["num_transitions"]
    size = size_on_disk(out)
    summary = {
        "dataset": str(out),
        "transitions": n,
        "per_object": writer.meta["transitions_per_object"],
        "per_task": writer.meta["transitions_per_task"],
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


def _record(cfg: DictConfig, objects: list[str], out: Path, source: dict, have: dict,
            stop: GracefulStop) -> TransitionWriter | None:
    """Record what each object lacks of ``cfg.frames``; the writer (``None``: nothing was missing)."""
    writer, task, frames = None, cfg.task, int(cfg.frames)
    for i, obj in enumerate(objects):
        seed = int(cfg.seed) + 1000 * i
        env = policy = payload = None
        if cfg.policy != "random":  # the checkpoint's own task: its counts are the ones to complete
            env, policy, payload = load_policy(cfg.policy, object=obj, seed=seed, batched=True, key="policy")
            task = payload["meta"]["task"]
        done = have.get(task, {}).get(obj, 0)
        if done >= frames:
            if env is not None:
                env.close()
            print(f"{obj}: {out} already holds {done} {task} transitions (frames={frames}); skipped", flush=True)
            continue
        # fresh episodes for the rest: the env's seed moves on with the rows already there
        if env is None:
            env = make_env(task, obj, synergy=cfg.synergy, num_envs=cfg.num_envs, seed=seed + done,
                           touch=cfg.get("touch", "continuous"))
        elif done:
            env.set_seed(seed + done)
        if done:
            print(f"{obj}: {out} holds {done} of {frames} {task} transitions; recording the other {frames - done}", flush=True)
        if writer is None:
            touch = source.get("touch") or OmegaConf.create(payload["meta"]["config"]).env.get("touch", "continuous")
            info = {"policy": source["policy"], "seed": int(cfg.seed), "touch": touch, "synergy": source.get("synergy"),
                    "config": OmegaConf.to_yaml(cfg)}
            writer = TransitionWriter(out, state_layout_of(env), tasks=[task], chunk_size=cfg.chunk_size, info=info)
        elif task not in writer.meta["tasks"]:
            writer.meta["tasks"].append(task)
        # The random actions (and a policy's sampling) come from torch's generator: seeded per object and
        # moved on with the rows already there, as the env's seed is, so a completion repeats no actions.
        torch.manual_seed(seed + done)
        collect(env, policy, writer, frames=frames - done, object=obj, task=task,
                frames_per_batch=int(cfg.frames_per_batch), progress=cfg.progress, should_stop=lambda: stop.requested)
        writer.flush()  # one object's rows never wait in memory while the next one collects (nor a Ctrl-C's)
        env.close()
        if stop.requested:
            break
    return writer


def _recorded(out: Path, source: dict) -> dict[str, dict[str, int]]:
    """The transitions ``out`` already holds, per task and object (none for a new directory); a
    dataset recorded from another source than ``source`` (policy, touch, synergy) is refused."""
    if not (out / "meta.json").is_file():
        return {}
    meta = read_meta(out)
    info = meta.get("info", {})
    theirs = {k: info.get(k) for k in source}
    theirs["policy"] = _source_name(theirs["policy"]) if theirs["policy"] is not None else None
    if "synergy" in source and theirs["synergy"] is None and info.get("config"):  # datasets written before "synergy" was recorded
        theirs["synergy"] = OmegaConf.create(info["config"]).get("synergy")
    differ = {k: (theirs[k], v) for k, v in source.items() if theirs[k] is not None and str(theirs[k]) != str(v)}
    if differ:
        what = ", ".join(f"{k}={a} (this command: {b})" for k, (a, b) in differ.items())
        raise UserError(f"out={out} holds transitions recorded with {what}: one dataset is one source; "
                        f"pass another out= and train on both with recipes.train_fm dataset=[{out},<new out>]")
    # The chunks are the truth, not meta.json's counts: a kill between a chunk's rename and the
    # metadata's update leaves one chunk uncounted there (the writer recounts them all, and records it).
    return TransitionWriter(out, meta["layout"], tasks=meta["tasks"]).meta["transitions_per_task"]


def _source_name(policy) -> str:
    """``random``, a ``zoo:<name>``, or a checkpoint's absolute path (one checkpoint, however spelled);
    any other label as it is.

    Examples:
        >>> _source_name("training (ppo)"), _source_name("zoo:lift-cube")
        ('training (ppo)', 'zoo:lift-cube')
        >>> _source_name("runs/a/../a/last.pt") == _source_name("runs/a/last.pt")
        True
    """
    policy = str(policy)
    if policy == "random" or policy.startswith("zoo:") or not (policy.endswith(".pt") or "/" in policy):
        return policy  # a name, or another writer's label ("training (ppo)" of recipes.train collect=true)
    return str(Path(policy).expanduser().resolve())
