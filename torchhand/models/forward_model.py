"""The thesis's Forward Model (section 3.5, Figure 3.9, section 4.4) as tensordict modules.

An encoder maps the state s_t to a latent code through a ``tanh`` bottleneck of size d (5, 10, 20
or 40 in the thesis); a decoder maps [latent, a_t] to the next touch (92) and the next object pose
(7). ReLU elsewhere. Built as a ``TensorDictSequential`` of two ``TensorDictModule``s, so the
encoder can be pulled out on its own (``encoder_of``) for the policy's input.

The thesis gives its layer widths only in a figure that did not survive the text; torchhand uses
encoder 256-128 and decoder 128-256 by default, configurable.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import MLP

from torchhand import keys

TOUCH_DIM = 92
POSE_DIM = 7


class _Bottleneck(nn.Module):
    def __init__(self, in_dim: int, latent_dim: int, hidden: Sequence[int]):
        super().__init__()
        self.net = MLP(in_features=in_dim, out_features=latent_dim, num_cells=list(hidden), activation_class=nn.ReLU)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        # tanh keeps the code in [-1, 1], the range of the actions it is concatenated with (4.4).
        return torch.tanh(self.net(state))


class _Decoder(nn.Module):
    def __init__(self, latent_dim: int, action_dim: int, hidden: Sequence[int], touch_dim: int, pose_dim: int):
        super().__init__()
        self.touch_dim = touch_dim
        self.net = MLP(in_features=latent_dim + action_dim, out_features=touch_dim + pose_dim, num_cells=list(hidden), activation_class=nn.ReLU)

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(torch.cat([latent, action], dim=-1))
        return out[..., : self.touch_dim], out[..., self.touch_dim :]


def make_forward_model(
    state_dim: int,
    action_dim: int,
    latent_dim: int = 40,
    *,
    encoder_hidden: Sequence[int] = (256, 128),
    decoder_hidden: Sequence[int] = (128, 256),
    state_key: str = keys.STATE,
    touch_dim: int = TOUCH_DIM,
    pose_dim: int = POSE_DIM,
) -> TensorDictSequential:
    """The forward model: ``state`` -> ``latent``; [``latent``, ``action``] -> ``pred_touch``, ``pred_pose``.

    Examples:
        >>> from tensordict import TensorDict
        >>> fm = make_forward_model(245, 20, latent_dim=10)
        >>> td = fm(TensorDict({"state": torch.zeros(4, 245), "action": torch.zeros(4, 20)}, batch_size=[4]))
        >>> td["latent"].shape, td["pred_touch"].shape, td["pred_pose"].shape
        (torch.Size([4, 10]), torch.Size([4, 92]), torch.Size([4, 7]))
        >>> encoder_of(fm).out_keys
        ['latent']
    """
    if latent_dim < 1:
        raise ValueError(f"latent_dim={latent_dim} must be >= 1 (the thesis used 5, 10, 20, 40)")
    encoder = TensorDictModule(_Bottleneck(state_dim, latent_dim, encoder_hidden), in_keys=[state_key], out_keys=[keys.LATENT])
    decoder = TensorDictModule(
        _Decoder(latent_dim, action_dim, decoder_hidden, touch_dim, pose_dim),
        in_keys=[keys.LATENT, keys.ACTION],
        out_keys=[keys.PRED_TOUCH, keys.PRED_POSE],
    )
    return TensorDictSequential(encoder, decoder)


def encoder_of(forward_model: TensorDictSequential) -> TensorDictSequential:
    """The encoder alone (``state`` -> ``latent``), sharing the forward model's weights."""
    return forward_model.select_subsequence(out_keys=[keys.LATENT])
