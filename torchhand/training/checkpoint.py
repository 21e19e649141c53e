"""Checkpoints in training: the core's I/O (:mod:`torchhand.checkpoint_io`, re-exported here) and
the check that a resumed run continues the recipe it was trained with."""

from __future__ import annotations

from torchhand.checkpoint_io import (
    CHECKPOINT_VERSION,
    LAYOUT_FIELDS,
    ZOO_PREFIX,
    CheckpointMismatch,
    check_compatible,
    eval_path,
    is_zoo,
    load_checkpoint,
    load_replay,
    run_dir_of,
    save_checkpoint,
    save_replay,
)


def check_same_recipe(meta: dict, cfg, *, algo=None) -> None:
    """Raise :class:`CheckpointMismatch` when a resumed run would continue with another algorithm,
    action space, observation normalization, number of hands or reward weights than its checkpoint
    was trained with.

    ``cfg``: the run's :class:`~torchhand.training.EnvSettings` with ``algo`` (its algo's name or
    typed settings), as ``train`` passes them, or a run's config (its ``algo``, ``synergy``,
    ``env`` and ``task`` groups).

    A resume composes the config afresh from the files and the run's recorded overrides, so a
    default that changed since the run started (recipes.train's per-task recipe, conf/train.yaml)
    would otherwise change the run under it: sometimes loudly (another action size), sometimes not
    at all (the same networks with another entropy bonus, another reward weight). The message
    names the overrides that continue it as it was trained.
    """
    import yaml

    saved_cfg = yaml.safe_load(meta["config"]) if isinstance(meta.get("config"), str) else (meta.get("config") or {})
    saved_env = saved_cfg.get("env") or {}
    saved = {
        "algo": meta.get("algo"),
        "synergy": meta.get("synergy"),
        "env.obs_norm": saved_env.get("obs_norm"),
        "env.obs_norm_decay": saved_env.get("obs_norm_decay"),
        # the hands per batch: a recipe setting too (the explore study chose 16, ppo_tuned's 64)
        "env.num_envs": saved_env.get("num_envs"),
    }
    from torchhand.training.envs import EnvSettings

    if isinstance(cfg, EnvSettings):
        if algo is None:
            raise TypeError("check_same_recipe(meta, EnvSettings, algo=...): the run's algo (its name or AlgoConfig) is needed")
        now = {"algo": algo if isinstance(algo, str) else algo.name, "synergy": cfg.synergy,
               "env.obs_norm": cfg.obs_norm, "env.obs_norm_decay": cfg.obs_norm_decay, "env.num_envs": cfg.num_envs}
        now_weights = cfg.options.get("weights", {})
    else:  # a run's config
        now = {"algo": cfg.algo.name, "synergy": cfg.synergy.name, "env.obs_norm": cfg.env.get("obs_norm"),
               "env.obs_norm_decay": cfg.env.get("obs_norm_decay", 0.9999), "env.num_envs": cfg.env.get("num_envs")}
        now_weights = cfg.task.get("options", {}).get("weights", {})
    # the reward's weights: a resume that changed one would train another objective under the same run
    saved_weights = ((saved_cfg.get("task") or {}).get("options") or {}).get("weights") or {}
    for key, value in saved_weights.items():
        saved[f"task.options.weights.{key}"] = value
        now[f"task.options.weights.{key}"] = now_weights.get(key)
    diffs = [key for key, value in saved.items() if value is not None and value != now[key]]
    if diffs:
        was = " ".join(f"{key}={str(saved[key]).lower() if isinstance(saved[key], bool) else saved[key]}" for key in diffs)
        raise CheckpointMismatch(
            "the run to resume was trained with " + ", ".join(f"{key}={saved[key]!r}" for key in diffs)
            + "; this config gives " + ", ".join(f"{key}={now[key]!r}" for key in diffs)
            + " (a default may have changed since the run started: recipes.train's per-task recipe, "
            "conf/train.yaml, docs/configs.md). To continue it as it was trained, add to the command:\n  " + was
        )


__all__ = [
    "CHECKPOINT_VERSION", "LAYOUT_FIELDS", "ZOO_PREFIX", "CheckpointMismatch", "check_compatible", "check_same_recipe",
    "eval_path", "is_zoo", "load_checkpoint", "load_replay", "run_dir_of", "save_checkpoint", "save_replay",
]
