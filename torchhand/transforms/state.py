"""StateConcat: the thesis's state vector s_t (eq. 3.3) as one observation."""

from __future__ import annotations

from collections.abc import Sequence

from tensordict import NestedKey, TensorDictBase
from torchrl.data import Composite
from torchrl.envs import CatTensors

from torchhand import keys
from torchhand.transforms.walk import transforms_of

#: Eq. (3.3): touch now and one step back, object pose and velocity, joint angles and velocities.
DEFAULT_LAYOUT: tuple[str, ...] = (
    keys.TOUCH,
    keys.TOUCH_PREV,
    keys.OBJECT_POSE,
    keys.OBJECT_VEL,
    keys.JOINT_POS,
    keys.JOINT_VEL,
)


class StateConcat(CatTensors):
    """Policy sees ``state`` (the entries of ``in_keys`` concatenated in that order); env receives
    nothing new (observation-only).

    ``touch_prev`` is filled here: the touch reading of the previous step (at reset, the reset's
    own reading). The named inputs stay in the tensordict beside ``state``.

    With the default layout the state has 92 + 92 + 7 + 6 + 24 + 24 = 245 entries where the thesis
    counts 238: MuJoCo's object angular velocity is 3-D (the thesis counted 4), and the hand has
    24 joints of which 20 are actuated (the thesis counted 20). Pass ``in_keys`` with
    ``actuator_pos`` instead of ``joint_pos`` for the thesis's 20 joint angles. For the rotate task
    ``make_env`` appends ``goal_quat``.

    Examples:
        >>> from torchhand.envs import make_base_env
        >>> env = make_base_env("cube", seed=0)
        >>> _ = env.append_transform(StateConcat())
        >>> env.reset()["state"].shape
        torch.Size([245])
    """

    def __init__(self, in_keys: Sequence[NestedKey] = DEFAULT_LAYOUT, out_key: NestedKey = keys.STATE):
        in_keys = list(in_keys)
        if len(set(in_keys)) != len(in_keys):
            raise ValueError(f"StateConcat: in_keys {in_keys} repeat an entry; list each observation once")
        super().__init__(in_keys=in_keys, out_key=out_key, del_keys=False, sort=False)

    @property
    def _keeps_prev_touch(self) -> bool:
        return keys.TOUCH_PREV in self.in_keys

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self._keeps_prev_touch:
            next_tensordict.set(keys.TOUCH_PREV, tensordict.get(keys.TOUCH).clone())
        return super()._step(tensordict, next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        if self._keeps_prev_touch:
            tensordict_reset.set(keys.TOUCH_PREV, tensordict_reset.get(keys.TOUCH).clone())
        return super()._reset(tensordict, tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if self._keeps_prev_touch:
            observation_spec[keys.TOUCH_PREV] = observation_spec[keys.TOUCH].clone()
        missing = [k for k in self.in_keys if k not in observation_spec.keys(True)]
        if missing:
            raise ValueError(
                f"StateConcat: the env has no {missing}; its observations are "
                f"{sorted(map(str, observation_spec.keys(True, True)))}"
            )
        return super().transform_observation_spec(observation_spec)


def state_layout_of(env) -> list[tuple[str, int]]:
    """``[(key, width), ...]`` of the ``state`` that ``env``'s :class:`StateConcat` builds.

    Examples:
        >>> from torchhand import make_env
        >>> state_layout_of(make_env("lift", "cube"))[:2]
        [('touch', 92), ('touch_prev', 92)]
    """
    concat = next((t for t in transforms_of(env) if isinstance(t, StateConcat)), None)
    if concat is None:
        raise ValueError("this env has no StateConcat transform: build it with torchhand.make_env or append StateConcat()")
    spec = env.observation_spec
    return [(str(k), int(spec[k].shape[-1])) for k in concat.in_keys]
