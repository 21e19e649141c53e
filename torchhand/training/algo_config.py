"""Typed settings of the agents: what ``conf/algo/<name>.yaml`` holds, as frozen dataclasses.

A script builds an agent without Hydra from one of these (``make_agent(PPOConfig(epochs=4), env,
"state")``); the recipes turn the composed ``algo`` group into one, once, with :func:`algo_config`,
and the agents read nothing else. The losses, the value estimator, the optimizer and the target
update are factories (``functools.partial``): in the YAML files they are Hydra ``_target_`` nodes
with ``_partial_: true``, which :func:`algo_config` instantiates. The defaults here are the YAML
files' (``tests/test_algo_config.py`` holds the two equal).

Examples:
    >>> cfg = PPOConfig(epochs=4)
    >>> cfg.epochs, cfg.minibatch_size, cfg.loss.keywords["entropy_coeff"]
    (4, 512, 0.1)
    >>> TQCConfig().critic.out_features
    25
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.objectives import CrossQLoss, SACLoss, SoftUpdate, TQCLoss
from torchrl.objectives.value import GAE

from torchhand.errors import UserError
from torchhand.objectives import BoundedRatioPPOLoss


def _adam(**kwargs) -> Callable:
    # foreach: one fused update over all parameters, much faster on CPU
    return functools.partial(torch.optim.Adam, foreach=True, **kwargs)


@dataclass(frozen=True)
class CriticSettings:
    """The Q networks' shape: ``out_features`` outputs each (TQC's quantiles), and the batch
    renormalization of CrossQ (``{"momentum": ..., "warmup_steps": ...}``,
    :class:`~torchhand.models.CappedBatchRenorm1d`), or None."""

    out_features: int = 1
    batch_renorm: dict | None = None


@dataclass(frozen=True)
class PPOConfig:
    """PPO (``conf/algo/ppo.yaml``): ClipPPOLoss with GAE, ``epochs`` passes of shuffled minibatches per batch."""

    agent: ClassVar[str] = "ppo"
    name: str = "ppo"
    hidden_sizes: tuple[int, ...] = (256, 256)
    frames_per_batch: int = 4096
    minibatch_size: int = 512
    epochs: int = 10
    max_grad_norm: float = 0.5
    anneal_lr: bool = True
    compile: bool = False
    gae: Callable = functools.partial(GAE, gamma=0.99, lmbda=0.95, average_gae=False)
    loss: Callable = functools.partial(BoundedRatioPPOLoss, log_ratio_bound=20.0, clip_epsilon=0.2, entropy_coeff=0.1,
                                       critic_coeff=0.25, loss_critic_type="l2", normalize_advantage=True)
    optimizer: Callable = _adam(lr=3.0e-4, eps=1.0e-5)


@dataclass(frozen=True)
class SACConfig:
    """SAC (``conf/algo/sac.yaml``): twin Q networks, SoftUpdate targets, a uniform replay buffer
    (or hindsight relabelling: ``her`` = ``"future"``, ``"final"`` or ``"episode"``)."""

    agent: ClassVar[str] = "sac"
    name: str = "sac"
    hidden_sizes: tuple[int, ...] = (256, 256)
    frames_per_batch: int = 1024
    init_random_frames: int = 25600
    utd_ratio: float = 1.0
    batch_size: int = 256
    buffer_size: int = 10000
    gamma: float = 0.99
    her: str | None = None
    her_ratio: float = 0.8
    max_grad_norm: float | None = None
    compile: bool = True
    critic: CriticSettings = field(default_factory=CriticSettings)
    loss: Callable = functools.partial(SACLoss, num_qvalue_nets=2, loss_function="l2", alpha_init=1.0, delay_qvalue=True)
    target_update: Callable | None = functools.partial(SoftUpdate, eps=0.995)
    optimizer: Callable = _adam(lr=3.0e-4)


@dataclass(frozen=True)
class TQCConfig(SACConfig):
    """TQC (``conf/algo/tqc.yaml``): SAC with ``critic.out_features`` quantiles per critic, the top
    ``top_quantiles_to_drop_per_net`` of each dropped in the target."""

    agent: ClassVar[str] = "tqc"
    name: str = "tqc"
    utd_ratio: float = 0.25
    batch_size: int = 512
    buffer_size: int = 200000
    compile: bool = False
    critic: CriticSettings = field(default_factory=lambda: CriticSettings(out_features=25))
    loss: Callable = functools.partial(TQCLoss, num_qvalue_nets=2, top_quantiles_to_drop_per_net=2, alpha_init=1.0,
                                       delay_qvalue=True)


@dataclass(frozen=True)
class CrossQConfig(SACConfig):
    """CrossQ (``conf/algo/crossq.yaml``): SAC without target networks, its critics batch-renormalized."""

    agent: ClassVar[str] = "crossq"
    name: str = "crossq"
    utd_ratio: float = 0.25
    buffer_size: int = 200000
    compile: bool = False
    critic: CriticSettings = field(default_factory=lambda: CriticSettings(batch_renorm={"momentum": 0.01, "warmup_steps": 100000}))
    loss: Callable = functools.partial(CrossQLoss, num_qvalue_nets=2, loss_function="l2", alpha_init=1.0)
    target_update: Callable | None = None
    optimizer: Callable = _adam(lr=1.0e-3, betas=(0.5, 0.999))


AlgoConfig = PPOConfig | SACConfig
#: the agent kind (``algo.agent``, else ``algo.name``) -> its settings
CONFIGS: dict[str, type] = {c.agent: c for c in (PPOConfig, SACConfig, TQCConfig, CrossQConfig)}
_FACTORIES = ("gae", "loss", "optimizer", "target_update")


def agent_kind(algo) -> str:
    """Which agent an algo config trains: its ``agent`` key (``algo=ppo_tuned`` is a PPO agent with
    other hyperparameters), else its ``name``; a clear error for neither."""
    if isinstance(algo, (PPOConfig, SACConfig)):
        return algo.agent
    kind = algo.get("agent", algo.get("name"))
    if kind not in CONFIGS:
        raise ValueError(f"unknown algo {algo.get('name')!r}; choose one of: {', '.join(map(repr, CONFIGS))} (or a config "
                         f"in conf/algo/ whose agent: is one of them)")
    return kind


def algo_config(algo: DictConfig | AlgoConfig) -> AlgoConfig:
    """The typed settings of a composed ``algo`` group (a typed one is returned as it is).

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = algo_config(OmegaConf.create({"name": "ppo_fast", "agent": "ppo", "epochs": 3}))
        >>> type(cfg).__name__, cfg.name, cfg.epochs, cfg.frames_per_batch
        ('PPOConfig', 'ppo_fast', 3, 4096)
    """
    if isinstance(algo, (PPOConfig, SACConfig)):
        return algo
    from hydra.utils import instantiate  # the application layer's one Hydra call for the agents

    cls = CONFIGS[agent_kind(algo)]
    values = OmegaConf.to_container(algo, resolve=True)
    values.pop("agent", None)
    names = {f.name for f in dataclasses.fields(cls)}
    if values.get("her") and "her" not in names:
        raise UserError(f"algo.her={values['her']} with algo={values.get('name')}: hindsight relabelling needs a replay "
                        f"buffer; use algo=sac, algo=tqc or algo=crossq")
    unknown = sorted(set(values) - names)
    if unknown:
        raise UserError(f"algo: unknown keys {unknown} for a {cls.agent} agent; its keys are {sorted(names)}")
    for key in _FACTORIES:
        if key in values and values[key] is not None:
            values[key] = instantiate(algo[key])
    if "hidden_sizes" in values:
        values["hidden_sizes"] = tuple(values["hidden_sizes"])
    if values.get("critic") is not None:
        values["critic"] = CriticSettings(**values["critic"])
    return cls(**values)


def loss_option(loss: Callable, name: str):
    """An argument of a loss factory: the one it was given, else the loss class's default.

    Examples:
        >>> loss_option(TQCConfig().loss, "top_quantiles_to_drop_per_net")
        2
    """
    given = getattr(loss, "keywords", {})
    if name in given:
        return given[name]
    return inspect.signature(getattr(loss, "func", loss)).parameters[name].default
