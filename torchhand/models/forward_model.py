"""The thesis's Forward Model (section 3.5, Figure 3.9, section 4.4) as tensordict modules.

An encoder maps the state s_t to a latent code through a ``tanh`` bottleneck of size d (5, 10, 20
or 40 in the thesis); a decoder maps [latent, a_t] to the next touch (92) and the next object pose
(7). ReLU elsewhere. Built as a ``TensorDictSequential`` of two ``TensorDictModule``s, so the
encoder can be pulled out on its own (``encoder_of``) for the policy's input.

Two decoder heads, one per loss (:mod:`torchhand.objectives`):

- ``"thesis"``: linear outputs read directly as the next touch and pose, for eqs. (3.8)-(3.10).
- ``"contact"``: per sensor a contact logit (``pred_contact``) and the log of the reading where it
  touches (``pred_log_touch``); ``pred_touch`` is ``exp(pred_log_touch)`` where the contact
  probability exceeds 1/2 and 0 elsewhere. The position is predicted in units of the training
  data's spread (``pos_loc``, ``pos_scale``) and the quaternion is normalized.

torchhand additions, the same for both heads: the encoder standardizes its input with the training
set's mean and spread (``state_loc``, ``state_scale``, stored in the checkpoint), because the state
mixes quantities whose scales differ by orders of magnitude (forces, metres, rad/s). The thesis's
layer widths survive only in a figure that did not reach the text; torchhand uses encoder 256-128
and decoder 128-256 by default, configurable.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import MLP

from torchhand import keys
from torchhand.checkpoint_io import load_checkpoint, save_checkpoint

TOUCH_DIM = 92
POSE_DIM = 7
HEADS = ("thesis", "contact")
FM_CHECKPOINT_KIND = "forward_model"


class _Bottleneck(nn.Module):
    def __init__(self, in_dim: int, latent_dim: int, hidden: Sequence[int]):
        super().__init__()
        self.net = MLP(in_features=in_dim, out_features=latent_dim, num_cells=list(hidden), activation_class=nn.ReLU)
        self.register_buffer("state_loc", torch.zeros(in_dim))
        self.register_buffer("state_scale", torch.ones(in_dim))

    @property
    def in_dim(self) -> int:
        return self.state_loc.shape[-1]

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        # tanh keeps the code in [-1, 1], the range of the actions it is concatenated with (4.4).
        return torch.tanh(self.net((state - self.state_loc) / self.state_scale))


class _ThesisDecoder(nn.Module):
    def __init__(self, latent_dim: int, action_dim: int, hidden: Sequence[int], touch_dim: int, pose_dim: int):
        super().__init__()
        self.touch_dim = touch_dim
        self.net = MLP(in_features=latent_dim + action_dim, out_features=touch_dim + pose_dim, num_cells=list(hidden), activation_class=nn.ReLU)

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(torch.cat([latent, action], dim=-1))
        return out[..., : self.touch_dim], out[..., self.touch_dim :]


class _ContactDecoder(nn.Module):
    def __init__(self, latent_dim: int, action_dim: int, hidden: Sequence[int], touch_dim: int, pose_dim: int):
        super().__init__()
        self.touch_dim = touch_dim
        self.net = MLP(in_features=latent_dim + action_dim, out_features=2 * touch_dim + pose_dim, num_cells=list(hidden), activation_class=nn.ReLU)
        self.register_buffer("pos_loc", torch.zeros(3))
        self.register_buffer("pos_scale", torch.ones(3))

    def forward(self, latent: torch.Tensor, action: torch.Tensor):
        out = self.net(torch.cat([latent, action], dim=-1))
        n = self.touch_dim
        logits, log_touch, pose = out[..., :n], out[..., n : 2 * n], out[..., 2 * n :]
        touch = torch.where(logits > 0, log_touch.clamp(max=20.0).exp(), torch.zeros_like(log_touch))
        position = self.pos_loc + self.pos_scale * pose[..., :3]
        quat = torch.nn.functional.normalize(pose[..., 3:], dim=-1)
        return touch, torch.cat([position, quat], dim=-1), logits, log_touch


def make_forward_model(
    state_dim: int,
    action_dim: int,
    latent_dim: int = 40,
    *,
    head: str = "thesis",
    encoder_hidden: Sequence[int] = (256, 128),
    decoder_hidden: Sequence[int] = (128, 256),
    state_key: str = keys.STATE,
    touch_dim: int = TOUCH_DIM,
    pose_dim: int = POSE_DIM,
) -> TensorDictSequential:
    """The forward model: ``state`` -> ``latent``; [``latent``, ``action``] -> ``pred_touch``, ``pred_pose``
    (and, for ``head="contact"``, ``pred_contact`` and ``pred_log_touch``).

    Examples:
        >>> from tensordict import TensorDict
        >>> fm = make_forward_model(245, 20, latent_dim=10)
        >>> td = fm(TensorDict({"state": torch.zeros(4, 245), "action": torch.zeros(4, 20)}, batch_size=[4]))
        >>> td["latent"].shape, td["pred_touch"].shape, td["pred_pose"].shape
        (torch.Size([4, 10]), torch.Size([4, 92]), torch.Size([4, 7]))
        >>> encoder_of(fm).out_keys
        ['latent']
        >>> make_forward_model(245, 20, head="contact").out_keys
        ['latent', 'pred_touch', 'pred_pose', 'pred_contact', 'pred_log_touch']
    """
    if latent_dim < 1:
        raise ValueError(f"latent_dim={latent_dim} must be >= 1 (the thesis used 5, 10, 20, 40)")
    if head not in HEADS:
        raise ValueError(f"unknown forward-model head {head!r}; choose one of: {', '.join(HEADS)}")
    encoder = TensorDictModule(_Bottleneck(state_dim, latent_dim, encoder_hidden), in_keys=[state_key], out_keys=[keys.LATENT])
    if head == "thesis":
        decoder = TensorDictModule(
            _ThesisDecoder(latent_dim, action_dim, decoder_hidden, touch_dim, pose_dim),
            in_keys=[keys.LATENT, keys.ACTION],
            out_keys=[keys.PRED_TOUCH, keys.PRED_POSE],
        )
    else:
        decoder = TensorDictModule(
            _ContactDecoder(latent_dim, action_dim, decoder_hidden, touch_dim, pose_dim),
            in_keys=[keys.LATENT, keys.ACTION],
            out_keys=[keys.PRED_TOUCH, keys.PRED_POSE, keys.PRED_CONTACT, keys.PRED_LOG_TOUCH],
        )
    return TensorDictSequential(encoder, decoder)


def encoder_of(forward_model: TensorDictSequential) -> TensorDictSequential:
    """The encoder alone (``state`` -> ``latent``), sharing the forward model's weights."""
    return forward_model.select_subsequence(out_keys=[keys.LATENT])


def set_normalization(forward_model: TensorDictSequential, *, state_loc=None, state_scale=None, pos_loc=None, pos_scale=None) -> None:
    """Set the encoder's input standardization and (contact head) the position units."""
    encoder, decoder = forward_model[0].module, forward_model[1].module
    if state_loc is not None:
        encoder.state_loc.copy_(state_loc)
    if state_scale is not None:
        encoder.state_scale.copy_(state_scale)
    if isinstance(decoder, _ContactDecoder):
        if pos_loc is not None:
            decoder.pos_loc.copy_(pos_loc)
        if pos_scale is not None:
            decoder.pos_scale.copy_(pos_scale)


def save_forward_model(path: str | Path, forward_model: TensorDictSequential, meta: dict) -> Path:
    """Write a forward-model checkpoint atomically; ``meta`` must hold the ``hparams`` that
    :func:`make_forward_model` needs and the ``layout`` of the state it was trained on."""
    for field in ("hparams", "layout"):
        if field not in meta:
            raise ValueError(f"forward-model meta needs {field!r}")
    return save_checkpoint(path, {"meta": {"kind": FM_CHECKPOINT_KIND, **meta}, "modules": {"forward_model": forward_model.state_dict()}})


def load_forward_model(path: str | Path) -> tuple[TensorDictSequential, dict]:
    """A forward model and its metadata from a checkpoint written by :func:`save_forward_model`
    (read with ``weights_only=True``). ``meta["id"]`` is a digest of the file, to tell models apart."""
    payload = load_checkpoint(path)
    meta = payload["meta"]
    if meta.get("kind") != FM_CHECKPOINT_KIND or "forward_model" not in payload["modules"]:
        raise ValueError(
            f"{path} is not a forward-model checkpoint (it looks like a {meta.get('algo', 'controller')!r} "
            f"checkpoint); pass a forward_model.pt written by recipes.train_fm"
        )
    fm = make_forward_model(**meta["hparams"])
    fm.load_state_dict(payload["modules"]["forward_model"])
    meta = dict(meta)
    meta["id"] = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]
    return fm, meta
