"""torchhand: TorchRL components for tactile in-hand manipulation with the Shadow Dexterous Hand."""

from torchhand.envs import make_base_env
from torchhand.envs.make import make_env

__version__ = "0.1.0"
__all__ = ["make_base_env", "make_env"]
