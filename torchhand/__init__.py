"""torchhand: TorchRL components for tactile in-hand manipulation with the Shadow Dexterous Hand.

``import torchhand`` (and so ``import torchhand.geometry`` or any other core module, which runs
this file first) loads the core only: the names of the application layer here, ``load_policy``
and ``LoadedPolicy`` (torchhand.training.policy), are imported when first used (PEP 562), so a
core import never pulls in the training layer, Hydra or OmegaConf.
"""

from torchhand.gl import default_offscreen_backend

default_offscreen_backend()  # before anything below imports mujoco: offscreen rendering on headless Linux

from torchhand import _compat
from torchhand.envs import make_base_env
from torchhand.make import make_env

_compat.install()

__version__ = "0.1.0"
__all__ = ["LoadedPolicy", "load_policy", "make_base_env", "make_env"]

#: names of the application layer this package offers, by the module that defines them
_LAZY = {"LoadedPolicy": ("torchhand.training.policy", "LoadedPolicy"),
         "load_policy": ("torchhand.training.policy", "load")}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        value = getattr(importlib.import_module(module), attribute)
        globals()[name] = value  # once: later lookups find it without this hook
        return value
    raise AttributeError(f"module 'torchhand' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_LAZY])
