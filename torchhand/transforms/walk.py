"""Finding transforms in a stack that user code may have built in any shape."""

from __future__ import annotations


def transforms_of(env) -> list:
    """Every transform of ``env`` and of the TransformedEnvs it wraps, outermost first: a single
    transform or a Compose, at any depth (``TransformedEnv(TransformedEnv(base, a), b)`` included).

    Examples:
        >>> from torchhand import make_env
        >>> from torchhand.transforms import StateConcat
        >>> any(isinstance(t, StateConcat) for t in transforms_of(make_env("lift", "cube")))
        True
    """
    found = []
    while env is not None and hasattr(env, "transform"):
        t = env.transform
        found += list(t) if hasattr(t, "__iter__") else [t]
        env = getattr(env, "base_env", None)
    return found


__all__ = ["transforms_of"]
