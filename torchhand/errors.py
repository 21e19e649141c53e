"""The one kind of error that means "what you passed is wrong": :class:`UserError`.

Every ``recipes.*`` and ``torchhand-*`` command turns a :class:`UserError` into one line on stderr
(``<command>: <message>``) and exit status 2, never a traceback; any other exception is a bug and
keeps its traceback. Library callers get the exception itself. The subclasses stay
:class:`ValueError` (or :class:`FileNotFoundError`), so ``except ValueError`` in existing code still
catches them. A message names the key or the path that was wrong and says how to fix it.
"""

from __future__ import annotations

import contextlib


class UserError(ValueError):
    """Bad input (a config value, a path, a name): the message says what was wrong and the fix."""


class CheckpointNotFound(UserError, FileNotFoundError):
    """No file at a checkpoint path (or no ``last.pt`` to resume)."""


class DatasetNotFound(UserError, FileNotFoundError):
    """No transition dataset (no directory, or no ``meta.json`` in it) at a dataset path."""


class NothingThere(UserError, FileNotFoundError):
    """A directory or file a command was pointed at is missing, or holds nothing it can read."""


class NotACheckpoint(UserError):
    """A file that is not a torchhand checkpoint: not a torch file, truncated, or another layout."""


def with_key(key: str, value, err: UserError) -> UserError:
    """``err`` with ``key=value: `` in front of its message (the command-line spelling of the input
    that caused it), of the same class.

    Examples:
        >>> print(with_key("init_from", "zoo:nope", UserError("no zoo policy 'nope'")))
        init_from=zoo:nope: no zoo policy 'nope'
    """
    prefix = f"{key}={value}: "
    message = str(err)
    return err if message.startswith(prefix) else type(err)(prefix + message)


@contextlib.contextmanager
def named(key: str, value):
    """Put ``key=value: `` in front of a :class:`UserError` raised inside: the override that brought
    the bad value (a path, a zoo name), so the message names what to change.

    Examples:
        >>> with named("checkpoint", "zoo:nope"):
        ...     raise UserError("no zoo policy 'nope'")
        Traceback (most recent call last):
          ...
        torchhand.errors.UserError: checkpoint=zoo:nope: no zoo policy 'nope'
    """
    try:
        yield
    except UserError as err:
        raise with_key(key, value, err) from None


__all__ = ["CheckpointNotFound", "DatasetNotFound", "NotACheckpoint", "NothingThere", "UserError", "named", "with_key"]
