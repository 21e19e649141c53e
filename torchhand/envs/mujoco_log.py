"""MuJoCo's warnings into Python's ``logging``: counted, rate-limited, never a file in the cwd.

Without a handler, MuJoCo prints each warning and appends it to ``MUJOCO_LOG.TXT`` in the working
directory (a diverged run once left 18 MB there). torchhand installs one handler when
``torchhand.envs`` is imported: each warning goes to the ``torchhand.mujoco`` logger, the first
``FIRST`` of each kind in full, then one line every ``EVERY`` occurrences with the count so far.
"""

from __future__ import annotations

import logging
import re
import threading
from collections import Counter

import mujoco

LOGGER = logging.getLogger("torchhand.mujoco")
FIRST = 5
EVERY = 1000
_counts: Counter = Counter()
_lock = threading.Lock()  # the native backend's rollout threads may warn at once


def _kind(message: str) -> str:
    """The warning without its numbers (``... at DOF 12. The simulation is unstable. Time = 0.4``)."""
    return re.sub(r"[-+]?\d[\d.e+-]*", "#", message).strip()


def _handler(message: str) -> None:
    kind = _kind(message)
    with _lock:
        _counts[kind] += 1
        n = _counts[kind]
    if n <= FIRST:
        LOGGER.warning("MuJoCo warning: %s", message.strip())
    elif n % EVERY == 0:
        LOGGER.warning("MuJoCo warning (%d times so far): %s", n, message.strip())


def counts() -> dict[str, int]:
    """How often each kind of MuJoCo warning was raised in this process."""
    with _lock:
        return dict(_counts)


def install() -> None:
    """Route MuJoCo's warnings through :data:`LOGGER` (idempotent)."""
    mujoco.set_mju_user_warning(_handler)


install()
