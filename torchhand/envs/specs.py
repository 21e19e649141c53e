"""The specs of a batched base env (native and warp backends): the hand's named observations,
the 20-D action in [-1, 1], the reward, the physics-restart flag and the done keys."""

from __future__ import annotations

import torch
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from torchhand import keys
from torchhand.envs.model import HandModel


def set_hand_specs(env: EnvBase, hand: HandModel) -> None:
    """Give ``env`` (batch ``env.batch_size`` on ``env.device``) the base env's specs for ``hand``."""
    shape, device = env.batch_size, env.device
    env.observation_spec = Composite(
        {k: Unbounded((*shape, w), dtype=torch.float32, device=device) for k, w in hand.observation_widths.items()},
        shape=shape, device=device,
    )
    env.action_spec = Bounded(-1.0, 1.0, shape=(*shape, hand.nu), dtype=torch.float32, device=device)
    env.reward_spec = Unbounded((*shape, 1), dtype=torch.float32, device=device)
    env.observation_spec[keys.SIM_RESET] = Categorical(2, (*shape, 1), dtype=torch.bool, device=device)
    env.done_spec = Composite(
        {k: Categorical(2, (*shape, 1), dtype=torch.bool, device=device) for k in (keys.DONE, keys.TERMINATED, keys.TRUNCATED)},
        shape=shape, device=device,
    )
