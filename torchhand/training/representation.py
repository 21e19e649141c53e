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

from dataclasses import dataclass, field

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


def fm_mode(cfg: DictConfig) -> str | None:
    """The configured ``fm.mode`` (``None`` with fm off); an unknown one names the choices."""
    if not cfg.fm.enabled:
        return None
    mode = cfg.fm.get("mode", "frozen") or "frozen"
    if mode not in FM_MODES:
        raise UserError(f"fm.mode={mode!r}: choose one of {', '.join(FM_MODES)} (docs/representations.md)")
    return mode


def fm_inputs(cfg: DictConfig) -> str:
    inputs = cfg.fm.get("inputs", "latent") or "latent"
    if inputs not in FM_INPUTS:
        raise UserError(f"fm.inputs={inputs!r}: choose one of {', '.join(FM_INPUTS)} (the code alone, or beside the state)")
    return inputs


def fm_critic(cfg: DictConfig) -> str:
    """What the critic reads: ``fm.critic``, or where it is null the mode's own choice (the state
    for frozen and finetune, the shared encoder's code for auxiliary and self_predictive with PPO;
    the state for SAC, whose twin Q networks cannot share the actor's trainable encoder)."""
    critic = cfg.fm.get("critic", None)
    if critic is None:
        kind = None if cfg.get("algo") is None else cfg.algo.get("agent", cfg.algo.get("name"))
        shares = kind not in AGENTS or AGENTS[kind].critic_shares_encoder
        return "latent" if fm_mode(cfg) in SHARED and shares else "state"
    if critic not in FM_CRITICS:
        raise UserError(f"fm.critic={critic!r}: choose 'state' (the critic sees the state) or 'latent' (the code, as the policy)")
    return critic


def check_fm(cfg: DictConfig) -> None:
    """Every ``fm`` choice known (called before anything is built)."""
    if cfg.fm.enabled:
        fm_mode(cfg), fm_inputs(cfg), fm_critic(cfg)


def actor_key(cfg: DictConfig) -> str:
    """The key the actor's network reads: ``state``, ``latent`` or ``latent_state``."""
    if not cfg.fm.enabled:
        return keys.STATE
    return keys.LATENT if fm_inputs(cfg) == "latent" else keys.LATENT_STATE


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


def make_representation(cfg: DictConfig, env) -> Representation | None:
    """The trainable encoder of ``fm.mode`` (finetune, auxiliary, self_predictive) for ``env``, its
    weights from ``fm.checkpoint`` (or the shipped model); ``None`` for fm off or frozen."""
    from torchhand.models.forward_model import load_forward_model
    from torchhand.objectives.representation import ForwardModelAuxLoss, SelfPredictiveLoss
    from torchhand.training.envs import fm_source
    from torchhand.transforms import ForwardModelEncoding
    from torchhand.transforms.forward_model import resolve_fm_path

    mode = fm_mode(cfg)
    if mode not in TRAINABLE:
        return None
    source = fm_source(cfg)
    append = [k for k in (keys.GOAL_QUAT,) if k in env.observation_spec.keys()]
    # a frozen twin, never appended: its checks (the env observes the layout) and metadata
    encoding = ForwardModelEncoding(source, append_keys=append)
    encoding.check_layout(env.observation_spec)
    fm, meta = load_forward_model(resolve_fm_path(source))  # a fresh copy: these weights train
    fm.requires_grad_(True)
    bottleneck = fm[0].module
    layout = encoding.layout
    code = TensorDictModule(_Code(bottleneck, len(layout)), in_keys=[k for k, _ in layout] + append, out_keys=[keys.LATENT])
    width = encoding.latent_dim + sum(int(env.observation_spec[k].shape[-1]) for k in append)
    prefix = [code]
    if fm_inputs(cfg) == "latent+state":
        prefix.append(TensorDictModule(_Cat(), in_keys=[keys.LATENT, keys.STATE], out_keys=[keys.LATENT_STATE]))
        width += int(env.observation_spec[keys.STATE].shape[-1])
    aux = None
    coeff = float(cfg.fm.get("aux_coeff", 1.0))
    if mode == "auxiliary":
        decoder = fm[1].module
        trained_with = meta.get("config") or {}
        trained_with = OmegaConf.create(trained_with) if isinstance(trained_with, str) else trained_with  # (YAML text)
        aux = ForwardModelAuxLoss(fm, layout, loss=meta.get("loss", "thesis"), beta=float(trained_with.get("beta", 10.0)),
                                  pos_scale=decoder.pos_scale.clone() if hasattr(decoder, "pos_scale") else 0.01, coeff=coeff)
    elif mode == "self_predictive":
        aux = SelfPredictiveLoss(bottleneck, layout, latent_dim=encoding.latent_dim, action_dim=int(meta["hparams"]["action_dim"]),
                                 coeff=coeff, tau=float(cfg.fm.get("target_tau", 0.01)))
    return Representation(mode=mode, key=actor_key(cfg), prefix=prefix, width=width, shared_with_critic=fm_critic(cfg) == "latent",
                          layout=layout, fm_id=encoding.meta.get("id", "module"), aux=aux, bottleneck=bottleneck,
                          lr=None if cfg.fm.get("encoder_lr") is None else float(cfg.fm.encoder_lr),
                          warmup_frames=cfg.fm.get("encoder_warmup", 0) or 0)


__all__ = ["FM_CRITICS", "FM_INPUTS", "FM_MODES", "Representation", "actor_key", "check_fm", "fm_critic", "fm_inputs",
           "fm_mode", "make_representation"]
