"""gymnasium-robotics' MuJoCo helpers, corrected for MuJoCo >= 3.12: the one place torchhand works
around them.

gymnasium-robotics 1.4.2's joint helpers (``get_joint_qpos``, ``set_joint_qpos``,
``get_joint_qvel``, ``set_joint_qvel`` and ``robot_get_obs``, which calls them) compare
``model.jnt_type[i]`` (a numpy integer) with ``mujoco.mjtJoint`` members. MuJoCo 3.12 moved to
pybind11 3.1, whose enums no longer compare equal to numpy integers from the numpy side, so
``joint_type in (mjJNT_HINGE, mjJNT_SLIDE)`` is False and every hinge joint fails an assert on
the first reset. The helpers below are the same functions with the joint type turned into a
Python ``int`` before comparing; every other helper is gymnasium-robotics' own. They are given to
each torchhand gym env as its ``_utils`` (the attribute gymnasium-robotics' envs call the helpers
through), so nothing in the ``gymnasium_robotics`` package itself is patched.

One quirk is kept on purpose: upstream's ``get_joint_qvel`` reads 4 entries for a ball joint
(a ball joint has 3 velocities); the hand has none, and the behaviour stays upstream's.

Examples:
    >>> import mujoco
    >>> from torchhand.envs import hand_model
    >>> hand = hand_model("cube")
    >>> data = mujoco.MjData(hand.model)
    >>> JOINT_SAFE_UTILS.get_joint_qpos(hand.model, data, "object:joint").shape
    (7,)
    >>> JOINT_SAFE_UTILS.get_joint_qpos(hand.model, data, "robot0:FFJ0").shape
    (1,)
"""

from __future__ import annotations

import types

import mujoco
import numpy as np

from torchhand.envs.model import import_gymnasium_robotics

import_gymnasium_robotics()  # first, quietly: importing the package prints a notice about other envs
from gymnasium_robotics.utils import mujoco_utils  # noqa: E402

_FREE, _BALL = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
_ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def _joint(model, name: str) -> tuple[int, int]:
    joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if joint_id == -1:
        raise ValueError(f"Joint with name '{name}' is not part of the model!")
    joint_type = int(model.jnt_type[joint_id])
    if joint_type not in (_FREE, _BALL, *_ONE_DOF):
        raise ValueError(f"joint {name!r} has unknown type {joint_type}")
    return joint_id, joint_type


def _span(model, name: str, *, velocity: bool) -> slice:
    joint_id, joint_type = _joint(model, name)
    start = int(model.jnt_dofadr[joint_id] if velocity else model.jnt_qposadr[joint_id])
    if joint_type == _FREE:
        ndim = 6 if velocity else 7
    elif joint_type == _BALL:
        ndim = 4  # right for qpos; for qvel upstream's getter reads 4 too (see the module docstring)
    else:
        ndim = 1
    return slice(start, start + ndim)


def _set(array: np.ndarray, span: slice, name: str, value) -> None:
    value = np.array(value)
    ndim = span.stop - span.start
    if ndim > 1 and value.shape != (ndim,):
        raise ValueError(f"Value has incorrect shape {name}: {value}")
    array[span] = value


def get_joint_qpos(model, data, name):
    """The joint's qpos entries (a copy)."""
    return data.qpos[_span(model, name, velocity=False)].copy()


def get_joint_qvel(model, data, name):
    """The joint's qvel entries (a copy)."""
    return data.qvel[_span(model, name, velocity=True)].copy()


def set_joint_qpos(model, data, name, value):
    """Write the joint's qpos entries."""
    _set(data.qpos, _span(model, name, velocity=False), name, value)


def set_joint_qvel(model, data, name, value):
    """Write the joint's qvel entries (3 for a ball joint, as upstream's setter)."""
    joint_id, joint_type = _joint(model, name)
    start = int(model.jnt_dofadr[joint_id])
    ndim = 6 if joint_type == _FREE else 3 if joint_type == _BALL else 1
    _set(data.qvel, slice(start, start + ndim), name, value)


def robot_get_obs(model, data, joint_names):
    """Positions and velocities of every ``robot*`` joint, as upstream's ``robot_get_obs``."""
    if data.qpos is not None and joint_names:
        names = [n for n in joint_names if n.startswith("robot")]
        return (
            np.squeeze(np.array([get_joint_qpos(model, data, n) for n in names])),
            np.squeeze(np.array([get_joint_qvel(model, data, n) for n in names])),
        )
    return np.zeros(0), np.zeros(0)


#: gymnasium-robotics' ``mujoco_utils`` with the joint helpers above in place of its own.
JOINT_SAFE_UTILS = types.SimpleNamespace(**{
    **{k: v for k, v in vars(mujoco_utils).items() if not k.startswith("__")},
    "get_joint_qpos": get_joint_qpos, "get_joint_qvel": get_joint_qvel, "set_joint_qpos": set_joint_qpos,
    "set_joint_qvel": set_joint_qvel, "robot_get_obs": robot_get_obs,
})

__all__ = ["JOINT_SAFE_UTILS", "get_joint_qpos", "get_joint_qvel", "robot_get_obs", "set_joint_qpos", "set_joint_qvel"]
