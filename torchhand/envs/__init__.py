"""Shadow Hand environments: the base env with named observations and ``make_env``."""

from torchhand.envs import mujoco_log  # noqa: F401  (MuJoCo's warnings into logging, not MUJOCO_LOG.TXT)
from torchhand.envs.base import HandEnv, follow_env_seed, make_base_env, set_seed
from torchhand.envs.model import HandModel, hand_model
from torchhand.envs.reset import ResetOptions


def __getattr__(name):
    # make_env imports the tasks and transforms, which import torchhand.envs: load it lazily.
    if name == "make_env":
        from torchhand.envs.make import make_env

        return make_env
    raise AttributeError(name)

__all__ = ["HandEnv", "HandModel", "ResetOptions", "hand_model", "follow_env_seed", "make_base_env", "make_env", "set_seed"]
