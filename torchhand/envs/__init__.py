"""Shadow Hand environments: the physics and the base env with named observations, no task.

``make_env`` (the base env with a task and the standard transforms) is :mod:`torchhand.make`,
above this package: ``from torchhand import make_env``.
"""

from torchhand.envs import mujoco_log  # noqa: F401  (MuJoCo's warnings into logging, not MUJOCO_LOG.TXT)
from torchhand.envs.base import HandEnv, follow_env_seed, make_base_env, reset_mask, set_seed
from torchhand.envs.model import HandModel, hand_model
from torchhand.envs.reset import ResetOptions

__all__ = ["HandEnv", "HandModel", "ResetOptions", "hand_model", "follow_env_seed", "make_base_env", "reset_mask", "set_seed"]
