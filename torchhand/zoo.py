"""Trained policies that ship with torchhand (application layer: loading a policy builds its env): ``available()``, ``load(name)``, ``checkpoint=zoo:<name>``.

Each entry is ``torchhand/models/zoo/<name>.pt``: the actor and the observation normalization of a
training run (no critic, no optimizer: under 1 MB), with the run's metadata and resolved config,
read with ``weights_only=True``. ``metrics.json`` holds each entry's evaluation, ``PROVENANCE.md``
the command, commit, seed and frames that made it and how to recompute its numbers.

Examples:
    >>> "lift-cube" in available()
    True
    >>> zoo = load("lift-cube", num_envs=2)
    >>> zoo.meta["task"], zoo.meta["object"], zoo.meta["zoo"]["name"]
    ('lift', 'cube', 'lift-cube')
    >>> zoo.env.rollout(5, zoo.policy)["next", "off_palm"].shape
    torch.Size([2, 5, 1])
"""

from __future__ import annotations

import json
from pathlib import Path

from torchhand.atomic import locked, write_json_atomic
from torchhand.checkpoint_io import ZOO_DIR, ZOO_PREFIX, eval_path, load_checkpoint, run_dir_of, save_checkpoint
from torchhand.checkpoint_io import zoo_available as available
from torchhand.checkpoint_io import zoo_path as path
from torchhand.errors import UserError
from torchhand.training.evaluate import METRIC_NAMES
from torchhand.training.policy import EVAL_SEED_OFFSET, LoadedPolicy, load_policy


def metrics() -> dict:
    """Every entry's recorded evaluation (``metrics.json``)."""
    return json.loads((ZOO_DIR / "metrics.json").read_text())


def load(name: str, *, object: str | None = None, seed: int = 0, num_envs: int | None = None,
         episodes: int | None = None):
    """Zoo entry ``name`` ready to act: a :class:`~torchhand.training.policy.LoadedPolicy` with
    ``.policy`` (deterministic unless an exploration type is set, as torchhand evaluates),
    ``.env`` (the env it was trained for: its task, synergy, control and frozen observation
    normalization, on ``object`` if given, ``num_envs`` hands, or a batch sized for evaluating
    ``episodes`` episodes) and ``.meta`` (task, object, synergy, frames, config, ``zoo``).

    ``policy, meta = load(name)`` (what this returned before) still unpacks, with a warning.
    """
    env, policy, payload = load_policy(f"{ZOO_PREFIX}{name.removeprefix(ZOO_PREFIX)}", object=object, seed=seed,
                                       episodes=episodes, num_envs=num_envs)
    return LoadedPolicy(policy=policy, env=env, meta=payload["meta"], payload=payload)


def export(checkpoint: str | Path, name: str, *, evaluation: dict, out_dir: str | Path = ZOO_DIR) -> Path:
    """Write the actor and obs normalization of ``checkpoint`` as zoo entry ``name`` and record
    ``evaluation`` (what ``metrics()`` returns for it) in ``metrics.json``."""
    payload = load_checkpoint(checkpoint)
    modules = {k: v for k, v in payload["modules"].items() if k in ("actor", "obs_norm")}
    meta = {**payload["meta"], "zoo": {"name": name, "source": str(checkpoint)}}
    out_dir = Path(out_dir)
    file = save_checkpoint(out_dir / f"{name}.pt", {"meta": meta, "modules": modules})
    with locked(out_dir / "metrics.json"):  # two exports at once: both entries kept
        table = json.loads((out_dir / "metrics.json").read_text()) if (out_dir / "metrics.json").is_file() else {}
        table[name] = evaluation
        write_json_atomic(out_dir / "metrics.json", table)
    return file


def evaluation_of_run(checkpoint: str | Path, *, seed: int | None = None) -> dict:
    """The evaluation a run recorded for its checkpoint, as ``metrics.json`` keeps it: the run's
    ``eval.json`` for ``last.pt``, ``eval_<name>.json`` for another checkpoint (what
    ``recipes.evaluate checkpoint=...`` writes; ``eval.json`` where it records this checkpoint's frames)."""
    payload = load_checkpoint(checkpoint)
    meta = payload["meta"]
    run_seed = _run_seed(meta) if seed is None else seed
    data, file = _evaluation_file(checkpoint, int(meta["frames"]), run_seed)
    res = data["results"].get(meta["object"])
    if res is None or "random" not in res:
        raise UserError(f"{file} has no evaluation of {checkpoint} on {meta['object']}, the object it was trained on, "
                        f"beside the random policy (it has {sorted(data['results'])}): run "
                        f"{_evaluate_command(checkpoint, run_seed)} first")
    # the episodes' seed as the file records it (before 2026-12-25 it did not: a run's own
    # evaluation, at the run's seed + EVAL_SEED_OFFSET, was the only kind exported)
    env_seed = int(data.get("env_seed", run_seed + EVAL_SEED_OFFSET))
    return {"task": meta["task"], "object": meta["object"], "metric": METRIC_NAMES[meta["task"]],
            "episodes": res["trained"]["episodes"], "trained": res["trained"], "random": res["random"],
            "frames": data["frames"], "seed": run_seed, "eval_seed": env_seed,
            "algo": meta["algo"], "synergy": meta["synergy"]}


def _evaluation_file(checkpoint, frames: int, run_seed: int) -> tuple[dict, Path]:
    # a policy's numbers must be its own: frames_N.pt exported with eval.json's (the last policy's)
    # numbers would ship a metric the file does not earn
    own, run_eval = eval_path(checkpoint), run_dir_of(checkpoint) / "eval.json"
    for file in dict.fromkeys((own, run_eval)):
        if file.is_file():
            data = json.loads(file.read_text())
            if int(data.get("frames", -1)) == frames:
                return data, file
    raise UserError(f"no evaluation of {checkpoint} ({frames} frames) in {own} or {run_eval}: run "
                    f"{_evaluate_command(checkpoint, run_seed)} first")


def _evaluate_command(checkpoint, run_seed: int) -> str:
    """recipes.evaluate on the episodes of the run's own final evaluation (its seed + EVAL_SEED_OFFSET)."""
    return f"python -m recipes.evaluate checkpoint={checkpoint} episodes=1000 seed={run_seed + EVAL_SEED_OFFSET}"


def _run_seed(meta: dict) -> int:
    from omegaconf import OmegaConf

    return int(OmegaConf.create(meta["config"]).seed)


def main(argv: list[str] | None = None) -> None:
    """``python -m torchhand.zoo export CHECKPOINT NAME``: ship a run's policy with its recorded evaluation."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 3 or args[0] != "export":
        raise SystemExit("usage: python -m torchhand.zoo export CHECKPOINT NAME   (the checkpoint's own evaluation gives the "
                         "metrics: the run's eval.json for last.pt, eval_<name>.json beside it for another)")
    _, checkpoint, name = args
    print(export(checkpoint, name, evaluation=evaluation_of_run(checkpoint)))


__all__ = ["ZOO_DIR", "available", "evaluation_of_run", "export", "load", "metrics", "path"]


if __name__ == "__main__":
    main()
