"""StateSelect: some entries of ``state`` as the actor's input (an asymmetric actor-critic)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import NestedKey
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import Transform

from torchhand import keys


class StateSelect(Transform):
    """Policy sees ``actor_state``: the entries ``entries`` of ``state`` (laid out as ``layout``,
    :func:`~torchhand.transforms.state_layout_of`), in the order given; env receives nothing new
    (observation-only, no state of its own: a function of the step's ``state``).

    Dactyl's and Isaac Gym's Shadow Hand policies see less than their value functions: the critic
    reads privileged state (the object's velocity, raw touch, the goal), the policy what a robot
    could measure. With torchhand's envs the critic keeps the whole ``state`` and the actor reads
    this selection (``env.actor_obs=[touch,touch_prev,joint_pos,joint_vel,goal_quat]`` in
    ``recipes.train``: a policy without the object's pose and velocity). Put it after the state's
    normalization so that both read the same scale (``recipes.train`` does).

    Examples:
        >>> from torchhand import make_env
        >>> from torchhand.transforms import state_layout_of
        >>> env = make_env("rotate", "cube", seed=0)
        >>> _ = env.append_transform(StateSelect(state_layout_of(env), ["touch", "joint_pos", "goal_quat"]))
        >>> td = env.reset()
        >>> td["actor_state"].shape, td["state"].shape
        (torch.Size([120]), torch.Size([249]))
    """

    def __init__(self, layout: Sequence[tuple[str, int]], entries: Sequence[str], *, in_key: NestedKey = keys.STATE,
                 out_key: NestedKey = keys.ACTOR_STATE):
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        entries, names = [str(e) for e in entries], [str(n) for n, _ in layout]
        unknown = [e for e in entries if e not in names]
        if not entries or unknown or len(set(entries)) < len(entries):
            what = "name at least one" if not entries else (f"{unknown} are not in it" if unknown else "an entry is named twice")
            raise ValueError(f"actor_obs={entries}: entries of the state, each once; {what} (the state holds {names})")
        offsets, start = {}, 0
        for name, width in layout:
            offsets[str(name)] = range(start, start + int(width))
            start += int(width)
        self.entries, self.width = entries, start
        self.register_buffer("index", torch.tensor([i for e in entries for i in offsets[e]], dtype=torch.long))

    def _apply_transform(self, state: torch.Tensor) -> torch.Tensor:
        if state.shape[-1] != self.width:
            raise ValueError(f"StateSelect: the state has {state.shape[-1]} entries, its layout {self.width}")
        return state.index_select(-1, self.index.to(state.device))

    def _reset(self, tensordict, tensordict_reset):
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        src = observation_spec[self.in_keys[0]]
        if src.shape[-1] != self.width:
            raise ValueError(f"StateSelect: the env's {self.in_keys[0]!r} has {src.shape[-1]} entries, the layout "
                             f"{self.width}: pass the layout of this env's state (state_layout_of(env))")
        shape = (*src.shape[:-1], int(self.index.numel()))
        if isinstance(src, Bounded):  # the clipped state: keep its bounds, entry for entry
            index = self.index.to(src.device)
            spec = Bounded(low=src.space.low.index_select(-1, index), high=src.space.high.index_select(-1, index),
                           shape=shape, dtype=src.dtype, device=src.device)
        else:
            spec = Unbounded(shape=shape, dtype=src.dtype, device=src.device)
        observation_spec[self.out_keys[0]] = spec
        return observation_spec
