"""GoalRelative: the rotation still to do, object to goal, as observations a policy can use."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from torchhand import keys
from torchhand.geometry import AXES, canonical, quat_conj, quat_mul, twist_angle


def goal_relative(object_quat: torch.Tensor, goal_quat: torch.Tensor, axis: str) -> tuple[torch.Tensor, torch.Tensor]:
    """``(relative quaternion, [sin, cos] of the error about axis)`` of orientations [..., 4].

    The relative quaternion is ``goal * conj(object)``: the world-frame rotation that takes the
    object to the goal, with ``w >= 0`` (the shorter way round). The error is its twist about
    ``axis``: positive means the goal lies counter-clockwise about the axis.

    Examples:
        >>> from torchhand.geometry import quat_from_axis_angle
        >>> obj = quat_from_axis_angle("z", torch.tensor(0.5))
        >>> rel, err = goal_relative(obj, quat_from_axis_angle("z", torch.tensor(1.5)), "z")
        >>> [round(v, 4) for v in err.tolist()]  # one radian to go, counter-clockwise
        [0.8415, 0.5403]
    """
    rel = canonical(quat_mul(goal_quat, quat_conj(object_quat)))
    angle = twist_angle(rel, axis)
    return rel, torch.stack((angle.sin(), angle.cos()), dim=-1)


class GoalRelative(Transform):
    """Policy sees ``goal_rel_quat`` [4] (the rotation from the object to the goal, world frame) and
    ``goal_error`` [2] (sin and cos of the signed error about ``axis``); env receives nothing new
    (observation-only, no state: both are functions of the step's object pose and goal).

    The rotate task observes its goal as an absolute orientation (``goal_quat``), which leaves the
    policy to compose it with the object's own orientation: the relative rotation is what every
    system that learns goal-conditioned in-hand rotation gives its policy (OpenAI's Dactyl and
    robogym's ``RelativeGoalWrapper``, IsaacGymEnvs' ShadowHand, MuJoCo Playground's reorient task).
    Any task that writes ``goal_quat`` works with it; put it after the task and before
    :class:`~torchhand.transforms.StateConcat` with these keys in its layout (``make_env(...,
    goal_obs="relative")`` does).

    Examples:
        >>> from torchhand.envs import make_base_env
        >>> from torchhand.tasks import RotateTask
        >>> env = make_base_env("cube", max_steps=1000, seed=0)
        >>> _ = env.append_transform(RotateTask(env.hand, axis="z"))
        >>> _ = env.append_transform(GoalRelative("z"))  # after the task, which writes goal_quat
        >>> td = env.reset()
        >>> td["goal_rel_quat"].shape, td["goal_error"].shape
        (torch.Size([4]), torch.Size([2]))
    """

    def __init__(self, axis: str = "z", *, object_key: str = keys.OBJECT_POSE, goal_key: str = keys.GOAL_QUAT,
                 out_keys: tuple[str, str] = (keys.GOAL_REL_QUAT, keys.GOAL_ERROR)):
        if axis not in AXES:
            raise ValueError(f"GoalRelative: unknown axis {axis!r}; choose one of: {', '.join(map(repr, AXES))}")
        super().__init__(in_keys=[object_key, goal_key], out_keys=list(out_keys))
        self.axis = axis

    def _write(self, td: TensorDictBase) -> TensorDictBase:
        object_key, goal_key = self.in_keys
        rel, err = goal_relative(td.get(object_key)[..., 3:], td.get(goal_key), self.axis)
        td.set(self.out_keys[0], rel)
        td.set(self.out_keys[1], err)
        return td

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._write(next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._write(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # outside an env (a replay buffer's transform, a module): the same two keys from the stored
        # step, as TorchRL's multi-key transforms (CatTensors) do; Transform.forward would go key by key
        return self._write(tensordict)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        goal_key = self.in_keys[1]
        if goal_key not in observation_spec.keys(True):
            raise ValueError(f"GoalRelative: the env observes no {goal_key!r}; put it after a goal-conditioned task "
                             f"(rotate), which writes the goal")
        shape, device = observation_spec.shape, observation_spec.device
        observation_spec[self.out_keys[0]] = Unbounded(shape=(*shape, 4), device=device)
        observation_spec[self.out_keys[1]] = Unbounded(shape=(*shape, 2), device=device)
        return observation_spec
