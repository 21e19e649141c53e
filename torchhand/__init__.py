"""torchhand: TorchRL components for tactile in-hand manipulation with the Shadow Dexterous Hand."""

from torchhand.gl import default_offscreen_backend

default_offscreen_backend()  # before anything below imports mujoco: offscreen rendering on headless Linux

from torchhand import _compat
from torchhand.envs import make_base_env
from torchhand.make import make_env
from torchhand.training.policy import LoadedPolicy
from torchhand.training.policy import load as load_policy

_compat.install()

__version__ = "0.1.0"
__all__ = ["LoadedPolicy", "load_policy", "make_base_env", "make_env"]
