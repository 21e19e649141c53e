"""Build the training and evaluation envs from a config, and describe their observation layout."""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field, fields, replace

from omegaconf import DictConfig, OmegaConf
from torchrl.envs import CatTensors, ClipTransform, VecNormV2

from torchhand import keys
from torchhand.envs.base import HandEnv
from torchhand.errors import UserError
from torchhand.make import make_env
from torchhand.training.representation import FM_CRITICS, FMSettings, fm_settings
from torchhand.transforms import ForwardModelEncoding, StableVecNorm, StateSelect, state_layout_of
from torchhand.transforms.walk import transforms_of

OBS_CLIP = 10.0
#: the warnings torchhand silences, as message patterns. TorchRL warns at first use that VecNormV2
#: (StableVecNorm too) on batched envs is experimental; reduce_batch_dims is what torchhand wants
#: there and its statistics are tested to load into an unbatched eval env.
KNOWN_WARNINGS = ("Support of (VecNormV2|StableVecNorm) for containers with non-empty batch-size",)


def ignore_known_warnings() -> None:
    """Silence :data:`KNOWN_WARNINGS` (done at import; a harness that resets the warning filters,
    like the tests' in-process recipe runner, calls it again)."""
    for message in KNOWN_WARNINGS:
        warnings.filterwarnings("ignore", message=message)


ignore_known_warnings()
FM_CRITIC_INPUTS = FM_CRITICS


def fm_source(cfg: DictConfig | FMSettings) -> str | None:
    """The forward model ``fm=on`` uses (its checkpoint path, or ``"default"``), or ``None`` for fm=off."""
    return fm_settings(cfg).source


def policy_keys(cfg: DictConfig | FMSettings, settings: EnvSettings | None = None) -> tuple[str, str]:
    """(actor input, critic input): ``state`` for both, or with ``fm=on`` the code (``latent``, or
    ``latent_state`` for ``fm.inputs=latent+state``) for the actor and, for the critic, the state or
    the actor's input (``fm.critic``; thesis Figure 3.2 and its future-work idea); with
    ``env.actor_obs`` (an asymmetric actor-critic) ``actor_state`` for the actor and the whole
    ``state`` for the critic. ``cfg``: a run's config (its ``env`` group read too) or its
    :class:`~torchhand.training.representation.FMSettings` with the run's ``settings``."""
    fm = fm_settings(cfg)
    if settings is None and isinstance(cfg, DictConfig) and "env" in cfg:
        settings = env_settings(cfg)
    if settings is None or settings.actor_obs is None:
        return fm.policy_keys
    if fm.enabled:
        raise UserError(f"env.actor_obs={list(settings.actor_obs)} with fm=on: the actor reads the forward model's code "
                        f"there; choose one (fm=off with env.actor_obs, or env.actor_obs=null with fm=on)")
    return keys.ACTOR_STATE, keys.STATE


@dataclass(frozen=True)
class EnvSettings:
    """Everything the training and evaluation envs are built from, read from a run's config once
    (:func:`env_settings`) or written by hand: :meth:`make` builds the env without Hydra.

    The fields are the ``env`` group's keys (``conf/env/default.yaml``, same defaults) plus the
    task, object and synergy, ``options`` (the task's, ``task.options``), ``train_options`` (the
    training MDP's only, ``task.train_options`` without its ``schedule``, which the loop applies),
    ``fm`` (the frozen forward model's source, ``None`` without one or with a trainable encoder)
    and ``fm_latent_state`` (the frozen code beside the normalized state).

    Examples:
        >>> env = EnvSettings("lift", "egg", num_envs=2).make(seed=0)
        >>> env.batch_size, env.observation_spec["state"].shape
        (torch.Size([2]), torch.Size([2, 245]))
    """

    task: str
    object: str
    synergy: str = "adhoc"
    num_synergies: int | None = None
    control: str = "delta"
    max_delta: float = 0.1
    backend: str = "native"
    touch: str = "continuous"
    touch_threshold: float = 0.0
    prev_action: bool = False
    joint_history: int = 1
    num_envs: int | None = 32
    num_threads: int | None = None
    device: str = "cpu"
    obs_norm: bool = True
    obs_norm_decay: float = 0.9999
    options: dict = field(default_factory=dict)
    train_options: dict = field(default_factory=dict)
    fm: str | None = None
    fm_latent_state: bool = False
    #: the entries of ``state`` the actor alone reads (``actor_state``; the critic keeps the whole
    #: state); ``None``: actor and critic read the same input
    actor_obs: tuple[str, ...] | None = None

    def make(self, *, object: str | None = None, seed: int | None = None, batched: bool = True,
             num_envs: int | None = None, training: bool = False) -> HandEnv:
        """``make_env`` with these settings, plus obs normalization.

        ``batched=True`` (training, evaluation) steps ``num_envs`` hands at once on the native and
        warp backends (the argument overrides the field; 1 builds one unbatched hand);
        ``batched=False`` (videos) builds one unbatched hand. ``training=True`` (the env the policy
        trains on) also applies ``train_options``: settings of the training MDP that the thesis's
        evaluation must not see (rotate's ``goal_timeout``). Every evaluation builds the env
        without them.
        """
        options = dict(self.options)
        if training:
            options.update(self.train_options)
        if not batched or self.backend == "gym":
            num_envs = None
        elif num_envs is None:
            num_envs = self.num_envs
        num_envs = num_envs if num_envs and num_envs > 1 else None
        try:
            env = make_env(
                self.task,
                object or self.object,
                synergy=self.synergy,
                num_synergies=self.num_synergies,
                control=self.control,
                max_delta=self.max_delta,
                backend=self.backend,
                touch=self.touch,
                touch_threshold=float(self.touch_threshold),
                prev_action=bool(self.prev_action),
                joint_history=int(self.joint_history),
                num_envs=num_envs,
                num_threads=self.num_threads,
                device=self.device,  # the warp backend's physics device (conf/env/warp_gpu.yaml)
                seed=seed,
                fm=self.fm,
                **options,
            )
        except (ValueError, TypeError) as err:  # a value of the config that make_env refuses
            raise self._config_error(err, training) from None
        if self.obs_norm:
            # Running mean/std of the state, floored at 0.01 and clipped to +-10 (as SB3's VecNormalize):
            # touch sensors are zero most of the time, and a first contact must not blow up the input.
            # StableVecNorm, not VecNormV2: VecNormV2's variance of a near-constant entry can round
            # below zero and make the whole batch's state NaN (transforms/obs_norm.py).
            # obs_norm_decay: the moving average forgets at 0.9999 per frame (VecNormV2 weighs a step of
            # n hands 1 - decay**n): ~10,000 frames of memory, ~313 steps of 32 hands.
            # A policy that settles into one behaviour shrinks the variances it sees, so a small
            # deviation then saturates the clipped input: rotate's second stage on the egg collapsed so
            # at ~350k frames twice (docs/tasks.md). 1.0 weighs every step the same.
            env.append_transform(StableVecNorm(in_keys=[keys.STATE], decay=self.obs_norm_decay, eps=1e-2,
                                               reduce_batch_dims=True))
            env.append_transform(ClipTransform(in_keys=[keys.STATE], low=-OBS_CLIP, high=OBS_CLIP))
        if self.actor_obs is not None:  # after the normalization: the actor's entries on the critic's scale
            try:
                env.append_transform(StateSelect(state_layout_of(env), self.actor_obs))
            except ValueError as err:
                raise self._config_error(err, training) from None
        if self.fm is not None and self.fm_latent_state:
            # last: the state beside the frozen code is the one the networks would otherwise see (normalized)
            env.append_transform(CatTensors(in_keys=[keys.LATENT, keys.STATE], out_key=keys.LATENT_STATE, del_keys=False))
        return env

    def _config_error(self, err: Exception, training: bool) -> Exception:
        """``make_env``'s refusal of a value this config gave, as a :class:`~torchhand.errors.UserError`
        that names the config key (``task.options.<name>``, ``task.train_options.<name>`` or
        ``env.<name>``): its messages start ``<name>=<value>:``. Any other error is returned as it
        was: one that names no option of the config is a bug, and keeps its traceback.

        Examples:
            >>> s = EnvSettings("rotate", "cube", options={"axis": "z"}, train_options={"goal_timeout": -3})
            >>> print(s._config_error(ValueError("goal_timeout=-3: a positive number of steps"), training=True))
            task.train_options.goal_timeout=-3: a positive number of steps
            >>> type(s._config_error(ValueError("math domain error"), training=True)).__name__
            'ValueError'
        """
        message = str(err)
        if message.startswith("make_env("):  # unknown options: make_env's message lists every option there is
            return UserError(f"task.options: {message}")
        match = _OPTION_MESSAGE.match(message)
        name = match and match.group(1)  # the option (``weights`` of ``weights.drop=...``)
        if training and name in self.train_options:
            key = f"task.train_options.{name}"
        elif name in self.options:
            key = f"task.options.{name}"
        elif name in _ENV_KEYS:
            key = f"env.{name}"
        else:
            return err
        return UserError(f"{key}{message[len(name):]}")

    def eval_hands(self, episodes: int | None) -> int:
        """Hands an evaluation of ``episodes`` episodes steps at once: at most :attr:`num_envs`, and
        1 (one unbatched hand) for the gym backend or where no episode count is given.

        Examples:
            >>> EnvSettings("lift", "egg", num_envs=32).eval_hands(200), EnvSettings("lift", "egg").eval_hands(5)
            (32, 5)
        """
        if episodes is None or self.backend == "gym":
            return 1
        return max(1, min(int(episodes), int(self.num_envs or 1)))

    def replace(self, **changes) -> EnvSettings:
        """A copy with ``changes`` (e.g. another object or batch size)."""
        return replace(self, **changes)


#: a refusal that names the option it refused: ``name=value: why``
_OPTION_MESSAGE = re.compile(r"([A-Za-z_]\w*)(\.\w+)*=")
#: the settings that come from the ``env`` group under the same names
_ENV_KEYS = frozenset(f.name for f in fields(EnvSettings)) - {"task", "object", "synergy", "num_synergies", "options",
                                                              "train_options", "fm", "fm_latent_state"}


def env_settings(cfg: DictConfig) -> EnvSettings:
    """A run's config as :class:`EnvSettings` (the one place that reads its env, task, object,
    synergy and fm groups for the env)."""
    if isinstance(cfg, EnvSettings):
        return cfg
    fm_group = fm_settings(cfg)
    # a trainable encoder is the policy's first module (training/representation.py), not the env's
    fm = None if fm_group.trainable else fm_group.source
    train_options = cfg.task.get("train_options", None)
    train_options = {} if not train_options else OmegaConf.to_container(train_options, resolve=True)
    train_options.pop("schedule", None)  # not an env option: the training loop's TaskSchedule hook applies it
    env = cfg.env
    return EnvSettings(
        task=cfg.task.name,
        object=cfg.object.name,
        synergy=cfg.synergy.name,
        num_synergies=cfg.synergy.num_synergies,
        control=env.control,
        max_delta=env.max_delta,
        backend=env.backend,
        touch=env.touch,
        touch_threshold=float(env.get("touch_threshold", 0.0) or 0.0),
        prev_action=bool(env.get("prev_action", False)),
        joint_history=int(env.get("joint_history", 1)),
        num_envs=env.get("num_envs", None),
        num_threads=env.get("num_threads", None),
        device=env.get("device", "cpu"),
        obs_norm=bool(env.obs_norm),
        obs_norm_decay=float(env.get("obs_norm_decay", 0.9999)),
        options=OmegaConf.to_container(cfg.task.options, resolve=True),
        train_options=train_options,
        fm=fm,
        fm_latent_state=fm is not None and fm_group.inputs == "latent+state",
        actor_obs=_entries(env.get("actor_obs")),
    )


def _entries(value) -> tuple[str, ...] | None:
    """``env.actor_obs`` as a tuple of names (one name given alone too), or ``None``."""
    if value is None:
        return None
    return (str(value),) if isinstance(value, str) else tuple(str(e) for e in value)


def env_from_cfg(
    cfg: DictConfig | EnvSettings, *, object: str | None = None, seed: int | None = None, batched: bool = True,
    num_envs: int | None = None, training: bool = False,
) -> HandEnv:
    """``make_env`` with the config's task, object, synergy and env options, plus obs
    normalization: :func:`env_settings` then :meth:`EnvSettings.make` (its arguments)."""
    return env_settings(cfg).make(object=object, seed=seed, batched=batched, num_envs=num_envs, training=training)


def obs_norm_of(env: HandEnv) -> VecNormV2 | None:
    for t in env.transform:
        if isinstance(t, VecNormV2):
            return t
    return None


def layout(env: HandEnv, task: str, representation=None) -> dict:
    """What a checkpoint records about the env so that loading it elsewhere can be checked.

    ``fm`` is the digest of the forward model whose code the policy sees (``None`` without one):
    a policy trained on one model's code means nothing on another's. With a trainable encoder
    (``representation``, fm.mode finetune/auxiliary/self_predictive) the env has none: the
    digest is of the checkpoint the encoder started from, and ``fm_mode`` says it trained.
    """
    encoding = next((t for t in env.transform if isinstance(t, ForwardModelEncoding)), None)
    fm_id = None if encoding is None else encoding.meta.get("id", "module")
    obs_key = keys.STATE if encoding is None else keys.LATENT
    if keys.LATENT_STATE in env.observation_spec.keys():
        obs_key = keys.LATENT_STATE
    if representation is not None:
        fm_id, obs_key = representation.fm_id, representation.key
    out = {
        "task": task,
        "action_dim": int(env.action_spec.shape[-1]),
        "obs_key": obs_key,
        "obs_layout": [[k, w] for k, w in state_layout_of(env)],
        "fm": fm_id,
        "actor_obs": next((list(t.entries) for t in transforms_of(env) if isinstance(t, StateSelect)), None),
    }
    if keys.ACTOR_STATE in env.observation_spec.keys():
        out["obs_key"] = keys.ACTOR_STATE
    if representation is not None:
        out["fm_mode"] = representation.mode
    return out
