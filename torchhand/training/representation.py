"""What the policy sees with ``fm=on``: the forward model's code, frozen or trained (``fm.mode``),
alone or beside the state (``fm.inputs``).

- ``frozen`` (the default; the thesis's Figure 3.2): the env's :class:`ForwardModelEncoding`
  writes ``latent`` under ``no_grad``; the networks read it as an observation.
- ``finetune``: the encoder, started from the checkpoint, is the first module of the actor (and of
  the critic with ``fm.critic=latent``), trained by the RL loss alone.
- ``auxiliary``: the same, shared by actor and critic, trained by the RL loss plus the forward
  model's own loss on the run's transitions (:class:`~torchhand.objectives.ForwardModelAuxLoss`,
  weight ``fm.aux_coeff``): the thesis's outlook.
- ``self_predictive``: shared likewise, trained by the RL loss plus a BYOL/SPR-style latent
  prediction loss against a moving-average target encoder
  (:class:`~torchhand.objectives.SelfPredictiveLoss`).

In the trainable modes the env carries no encoding: the policy's encoder reads the named
observations of the checkpoint's layout itself (so a checkpoint holds the fine-tuned encoder in
its actor, and evaluation needs nothing else).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModule
from torch import nn

from torchhand import keys
from torchhand.errors import UserError
from torchhand.training.agents import AGENTS
from torchhand.transforms.forward_model import encode

FM_MODES = ("frozen", "finetune", "auxiliary", "self_predictive")
FM_INPUTS = ("latent", "latent+state")
FM_CRITICS = ("state", "latent")
TRAINABLE = ("finetune", "auxiliary", "self_predictive")
#: Modes whose encoder is shared by actor and critic unless fm.critic says otherwise.
SHARED = ("auxiliary", "self_predictive")


@dataclass(frozen=True)
class FMSettings:
    """The ``fm`` group, read from a run's config once (:func:`fm_settings`) or written by hand.

    The fields are the group's keys (``conf/fm/off.yaml`` and ``on.yaml``; the defaults are fm
    off's, and ``on.yaml`` differs only in ``enabled``) plus ``agent``, the kind of agent the run
    trains (``algo.agent``, else ``algo.name``; ``None``: not known), on which ``fm.critic``'s
    default depends. With fm on an unknown choice fails here, naming the choices; with fm off the
    other keys are not checked: nothing reads them.

    Examples:
        >>> fm = FMSettings(enabled=True, mode="auxiliary", inputs="latent+state")
        >>> fm.active_mode, fm.trainable, fm.critic_input, fm.source
        ('auxiliary', True, 'latent', 'default')
        >>> fm.policy_keys, fm.replace(agent="sac").policy_keys, FMSettings().policy_keys
        (('latent_state', 'latent_state'), ('latent_state', 'state'), ('state', 'state'))
    """

    enabled: bool = False
    checkpoint: str | None = None
    mode: str = "frozen"
    inputs: str = "latent"
    critic: str | None = None
    aux_coeff: float = 1.0
    target_tau: float = 0.01
    encoder_lr: float | None = None
    encoder_warmup: int = 0
    agent: str | None = None

    def __post_init__(self):
        if not self.enabled:
            return  # (old runs' configs load whatever their unused fm keys hold)
        if self.mode not in FM_MODES:
            raise UserError(f"fm.mode={self.mode!r}: choose one of {', '.join(FM_MODES)} (docs/representations.md)")
        if self.inputs not in FM_INPUTS:
            raise UserError(f"fm.inputs={self.inputs!r}: choose one of {', '.join(FM_INPUTS)} "
                            f"(the code alone, or beside the state)")
        if self.critic is not None and self.critic not in FM_CRITICS:
            raise UserError(f"fm.critic={self.critic!r}: choose 'state' (the critic sees the state) or 'latent' "
                            f"(the code, as the policy)")

    @property
    def active_mode(self) -> str | None:
        """``mode``, or ``None`` with fm off."""
        return self.mode if self.enabled else None

    @property
    def trainable(self) -> bool:
        """Whether the encoder trains (finetune, auxiliary, self_predictive): the policy's first
        module then, and the env carries no frozen encoding."""
        return self.active_mode in TRAINABLE

    @property
    def source(self) -> str | None:
        """The forward model fm on uses (its checkpoint path, or ``"default"``), or ``None`` for fm off."""
        if not self.enabled:
            return None
        return self.checkpoint or "default"

    @property
    def critic_input(self) -> str:
        """What the critic reads: ``critic``, or where it is null the mode's own choice (the state
        for frozen and finetune, the shared encoder's code for auxiliary and self_predictive with PPO;
        the state for SAC, whose twin Q networks cannot share the actor's trainable encoder)."""
        if self.critic is not None:
            return self.critic
        shares = self.agent not in AGENTS or AGENTS[self.agent].critic_shares_encoder
        return "latent" if self.active_mode in SHARED and shares else "state"

    @property
    def actor_key(self) -> str:
        """The key the actor's network reads: ``state``, ``latent`` or ``latent_state``."""
        if not self.enabled:
            return keys.STATE
        return keys.LATENT if self.inputs == "latent" else keys.LATENT_STATE

    @property
    def policy_keys(self) -> tuple[str, str]:
        """(actor input, critic input): ``state`` for both, or with fm on :attr:`actor_key` for the
        actor and, for the critic, the state or the actor's input (:attr:`critic_input`; thesis
        Figure 3.2 and its future-work idea)."""
        if not self.enabled:
            return keys.STATE, keys.STATE
        return self.actor_key, self.actor_key if self.critic_input == "latent" else keys.STATE

    def replace(self, **changes) -> FMSettings:
        """A copy with ``changes`` (checked again)."""
        return replace(self, **changes)


def fm_settings(cfg: DictConfig | FMSettings) -> FMSettings:
    """A run's config as :class:`FMSettings` (the one place that reads its ``fm`` group, and the
    algo's agent kind for ``fm.critic``); typed settings are returned as they are. Keys an older
    run's config lacks take the defaults."""
    if isinstance(cfg, FMSettings):
        return cfg
    fm, algo, default = cfg.get("fm") or {}, cfg.get("algo"), FMSettings()
    lr = fm.get("encoder_lr")
    return FMSettings(
        enabled=bool(fm.get("enabled", False)),
        checkpoint=str(fm.get("checkpoint")) if fm.get("checkpoint") else None,
        mode=fm.get("mode") or default.mode,
        inputs=fm.get("inputs") or default.inputs,
        critic=fm.get("critic"),
        aux_coeff=float(fm.get("aux_coeff", default.aux_coeff)),
        target_tau=float(fm.get("target_tau", default.target_tau)),
        encoder_lr=None if lr is None else float(lr),
        # not cast: Representation refuses a non-integer with the key's name
        encoder_warmup=fm.get("encoder_warmup") or 0,
        agent=None if algo is None else algo.get("agent", algo.get("name")),
    )


def fm_mode(cfg: DictConfig | FMSettings) -> str | None:
    """The configured ``fm.mode`` (``None`` with fm off); an unknown one names the choices."""
    return fm_settings(cfg).active_mode


def fm_inputs(cfg: DictConfig | FMSettings) -> str:
    return fm_settings(cfg).inputs


def fm_critic(cfg: DictConfig | FMSettings) -> str:
    """What the critic reads (:attr:`FMSettings.critic_input`)."""
    return fm_settings(cfg).critic_input


def check_fm(cfg: DictConfig | FMSettings) -> None:
    """Every ``fm`` choice known (called before anything is built): :func:`fm_settings` checks them."""
    fm_settings(cfg)


def actor_key(cfg: DictConfig | FMSettings) -> str:
    """The key the actor's network reads: ``state``, ``latent`` or ``latent_state``."""
    return fm_settings(cfg).actor_key


class _Cat(nn.Module):
    def forward(self, *tensors: torch.Tensor) -> torch.Tensor:
        return torch.cat(tensors, dim=-1)


class _Code(nn.Module):
    """``[layout observations..., appended observations...] -> [code, appended]``: the trainable
    form of :class:`ForwardModelEncoding` (the same concatenation, with gradients)."""

    def __init__(self, bottleneck: nn.Module, n_layout: int):
        super().__init__()
        self.bottleneck, self.n_layout = bottleneck, n_layout

    def forward(self, *obs: torch.Tensor) -> torch.Tensor:
        return encode(self.bottleneck, obs[: self.n_layout], obs[self.n_layout :])


@dataclass
class Representation:
    """A trainable encoder and what goes with it: ``prefix`` (the modules the actor runs before
    its head: the encoder, then for ``fm.inputs=latent+state`` the concatenation), ``width`` (what
    the head reads), ``shared_with_critic``, and ``aux`` (the representation loss, or ``None``).

    ``lr`` (``fm.encoder_lr``; ``None``: the agent's) and ``warmup_frames`` (``fm.encoder_warmup``;
    0: none) give the encoder and its loss their own learning rate, ramped in linearly from 0 over
    the first ``warmup_frames`` frames: a pretrained encoder is not torn up by the large, noisy
    gradients a fresh RL head sends back at the start. With both at their defaults the agent's
    optimizer holds one parameter group, as it always did (old checkpoints load)."""

    mode: str
    key: str
    prefix: list
    width: int
    shared_with_critic: bool
    layout: list
    fm_id: str
    aux: nn.Module | None = None
    bottleneck: nn.Module | None = field(default=None, repr=False)
    lr: float | None = None
    warmup_frames: int = 0

    def __post_init__(self):
        if self.lr is not None and not self.lr > 0:
            raise UserError(f"fm.encoder_lr={self.lr}: a learning rate > 0, or null for the agent's")
        if isinstance(self.warmup_frames, bool) or not isinstance(self.warmup_frames, int) or self.warmup_frames < 0:
            raise UserError(f"fm.encoder_warmup={self.warmup_frames!r}: frames (an integer >= 0; 0: no warm-up)")

    @property
    def own_lr(self) -> bool:
        """Whether the encoder has a learning rate of its own (a second parameter group)."""
        return self.lr is not None or self.warmup_frames > 0

    def lr_scale(self, frames: int | None) -> float:
        """The warm-up's factor on the encoder's learning rate after ``frames`` frames (1 without a
        warm-up, or where the frames are not known).

        Examples:
            >>> rep = Representation("finetune", "latent", [], 16, False, [], "fm", warmup_frames=1000)
            >>> rep.lr_scale(0), rep.lr_scale(250), rep.lr_scale(5000)
            (0.0, 0.25, 1.0)
        """
        if self.warmup_frames == 0 or frames is None:
            return 1.0
        return min(1.0, max(0, frames) / self.warmup_frames)

    def param_groups(self, params: list[nn.Parameter]) -> list:
        """``params`` (an agent's, encoder included) as an optimizer's groups: one list as before, or
        with :attr:`own_lr` the rest and then the encoder's parameters (the last group) with ``lr``
        (where set; else the optimizer's)."""
        if not self.own_lr:
            return params
        mine = {id(p) for p in self.parameters()}
        rest, encoder = [p for p in params if id(p) not in mine], [p for p in params if id(p) in mine]
        group = {"params": encoder, **({} if self.lr is None else {"lr": float(self.lr)})}
        return [{"params": rest}, group]

    def parameters(self) -> list[nn.Parameter]:
        """The encoder's and the representation loss's parameters, each once (in auxiliary mode the
        loss holds the encoder itself)."""
        out = list(self.bottleneck.parameters()) + ([] if self.aux is None else list(self.aux.parameters()))
        return list({id(p): p for p in out}.values())


def make_representation(cfg: DictConfig | FMSettings, env) -> Representation | None:
    """The trainable encoder of ``fm.mode`` (finetune, auxiliary, self_predictive) for ``env``, its
    weights from ``fm.checkpoint`` (or the shipped model); ``None`` for fm off or frozen. ``cfg``: a
    run's config or its :class:`FMSettings`."""
    from torchhand.models.forward_model import load_forward_model
    from torchhand.objectives.representation import ForwardModelAuxLoss, SelfPredictiveLoss
    from torchhand.transforms import ForwardModelEncoding
    from torchhand.transforms.forward_model import resolve_fm_path

    fm = fm_settings(cfg)
    if not fm.trainable:
        return None
    append = [k for k in (keys.GOAL_QUAT,) if k in env.observation_spec.keys()]
    # a frozen twin, never appended: its checks (the env observes the layout) and metadata
    encoding = ForwardModelEncoding(fm.source, append_keys=append)
    encoding.check_layout(env.observation_spec)
    fm_net, meta = load_forward_model(resolve_fm_path(fm.source))  # a fresh copy: these weights train
    fm_net.requires_grad_(True)
    bottleneck = fm_net[0].module
    layout = encoding.layout
    code = TensorDictModule(_Code(bottleneck, len(layout)), in_keys=[k for k, _ in layout] + append, out_keys=[keys.LATENT])
    width = encoding.latent_dim + sum(int(env.observation_spec[k].shape[-1]) for k in append)
    prefix = [code]
    if fm.inputs == "latent+state":
        prefix.append(TensorDictModule(_Cat(), in_keys=[keys.LATENT, keys.STATE], out_keys=[keys.LATENT_STATE]))
        width += int(env.observation_spec[keys.STATE].shape[-1])
    aux = None
    if fm.mode == "auxiliary":
        decoder = fm_net[1].module
        trained_with = meta.get("config") or {}
        trained_with = OmegaConf.create(trained_with) if isinstance(trained_with, str) else trained_with  # (YAML text)
        aux = ForwardModelAuxLoss(fm_net, layout, loss=meta.get("loss", "thesis"),
                                  beta=float(trained_with.get("beta", 10.0)),
                                  pos_scale=decoder.pos_scale.clone() if hasattr(decoder, "pos_scale") else 0.01,
                                  coeff=fm.aux_coeff)
    elif fm.mode == "self_predictive":
        aux = SelfPredictiveLoss(bottleneck, layout, latent_dim=encoding.latent_dim, action_dim=int(meta["hparams"]["action_dim"]),
                                 coeff=fm.aux_coeff, tau=fm.target_tau)
    return Representation(mode=fm.mode, key=fm.actor_key, prefix=prefix, width=width,
                          shared_with_critic=fm.critic_input == "latent", layout=layout, fm_id=encoding.meta.get("id", "module"), aux=aux, bottleneck=bottleneck,
                          lr=fm.encoder_lr, warmup_frames=fm.encoder_warmup)


__all__ = ["FM_CRITICS", "FM_INPUTS", "FM_MODES", "FMSettings", "Representation", "actor_key", "check_fm", "fm_critic",
           "fm_inputs", "fm_mode", "fm_settings", "make_representation"]
