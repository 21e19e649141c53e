"""Names that moved when the core stopped importing the application layer, kept with a warning.

``torchhand.envs.make_env`` is now :func:`torchhand.make_env` (``make_env`` composes tasks and
transforms, which sit above ``envs``), and ``torchhand.data.collect_from_cfg`` is
:func:`torchhand.training.collect.collect_from_cfg` (it loads policies, which is training's). The
old packages cannot re-export them without importing upwards, so the top-level package, which sits
above both layers, sets the old names on them here.
"""

from __future__ import annotations

import functools
import warnings


def _moved(function, old: str, new: str):
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        warnings.warn(f"{old} moved: use {new} (the old name will be removed)", FutureWarning, stacklevel=2)
        return function(*args, **kwargs)

    return wrapper


def _moved_lazily(module: str, name: str, old: str, new: str):
    """:func:`_moved` for a function of the application layer: imported at the first call, so
    that installing the old name does not load that layer with the core."""

    def wrapper(*args, **kwargs):
        import importlib

        warnings.warn(f"{old} moved: use {new} (the old name will be removed)", FutureWarning, stacklevel=2)
        return getattr(importlib.import_module(module), name)(*args, **kwargs)

    wrapper.__name__ = wrapper.__qualname__ = name
    wrapper.__doc__ = f"Moved: use {new}."
    wrapper.__wrapped_path__ = f"{module}.{name}"
    return wrapper


def install() -> None:
    import torchhand.data
    import torchhand.envs
    from torchhand.make import make_env

    torchhand.envs.make_env = _moved(make_env, "torchhand.envs.make_env", "torchhand.make_env")
    torchhand.data.collect_from_cfg = _moved_lazily("torchhand.training.collect", "collect_from_cfg",
                                                    "torchhand.data.collect_from_cfg",
                                                    "torchhand.training.collect.collect_from_cfg")
