"""Build the training and evaluation envs from a config, and describe their observation layout."""

from __future__ import annotations

import warnings
from pathlib import Path

from omegaconf import DictConfig, OmegaConf
from torchrl.envs import ClipTransform, VecNormV2

from torchhand import keys
from torchhand.envs.base import HandEnv
from torchhand.envs.make import make_env
from torchhand.transforms import StateConcat

OBS_CLIP = 10.0
# TorchRL warns at first use that VecNormV2 on batched envs is experimental; reduce_batch_dims is
# what torchhand wants there and its statistics are tested to load into an unbatched eval env.
warnings.filterwarnings("ignore", message="Support of VecNormV2 for containers with non-empty batch-size")
#: Where the forward-model issue ships the default model for ``fm=on``.
DEFAULT_FM_CHECKPOINT = Path(__file__).resolve().parents[1] / "models" / "default_fm" / "forward_model.pt"


def check_fm(cfg: DictConfig) -> None:
    """``fm=on`` needs a forward-model checkpoint; say which one is missing and how to get one."""
    if not cfg.fm.enabled:
        return
    path = Path(cfg.fm.checkpoint) if cfg.fm.checkpoint else DEFAULT_FM_CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(
            f"fm=on needs a forward-model checkpoint, and there is none at {path}. "
            f"Train one (record transitions with `python -m recipes.collect`, then `python -m recipes.train_fm "
            f"dataset=PATH`; both arrive with the forward-model pipeline and are not in this version) and pass "
            f"fm.checkpoint=PATH, or train on the raw state with fm=off."
        )
    raise NotImplementedError(
        f"fm=on: found {path}, but the ForwardModelEncoding transform is not in this version of torchhand; use fm=off"
    )


def env_from_cfg(cfg: DictConfig, *, object: str | None = None, seed: int | None = None, batched: bool = True) -> HandEnv:
    """``make_env`` with the config's task, object, synergy and env options, plus obs normalization.

    ``batched=True`` (training) steps ``env.num_envs`` hands at once on the native backend;
    ``batched=False`` (evaluation) builds one unbatched hand.
    """
    check_fm(cfg)
    options = OmegaConf.to_container(cfg.task.options, resolve=True)
    num_envs = cfg.env.get("num_envs", None) if batched and cfg.env.backend == "native" else None
    env = make_env(
        cfg.task.name,
        object or cfg.object.name,
        synergy=cfg.synergy.name,
        num_synergies=cfg.synergy.num_synergies,
        control=cfg.env.control,
        max_delta=cfg.env.max_delta,
        backend=cfg.env.backend,
        touch=cfg.env.touch,
        num_envs=num_envs,
        num_threads=cfg.env.get("num_threads", None),
        seed=seed,
        **options,
    )
    if cfg.env.obs_norm:
        # Running mean/std of the state, floored at 0.01 and clipped to +-10 (as SB3's VecNormalize):
        # touch sensors are zero most of the time, and a first contact must not blow up the input.
        env.append_transform(VecNormV2(in_keys=[keys.STATE], decay=0.9999, eps=1e-2, reduce_batch_dims=True))
        env.append_transform(ClipTransform(in_keys=[keys.STATE], low=-OBS_CLIP, high=OBS_CLIP))
    return env


def obs_norm_of(env: HandEnv) -> VecNormV2 | None:
    for t in env.transform:
        if isinstance(t, VecNormV2):
            return t
    return None


def layout(env: HandEnv, task: str) -> dict:
    """What a checkpoint records about the env so that loading it elsewhere can be checked."""
    concat = next(t for t in env.transform if isinstance(t, StateConcat))
    spec = env.observation_spec
    return {
        "task": task,
        "action_dim": int(env.action_spec.shape[-1]),
        "obs_key": keys.STATE,
        "obs_layout": [[str(k), int(spec[k].shape[-1])] for k in concat.in_keys],
    }
