"""The OpenGL backend MuJoCo renders offscreen with, chosen before mujoco is imported.

MuJoCo reads ``MUJOCO_GL`` once, when ``import mujoco`` runs, and defaults to GLFW, which needs a
display. On a headless Linux machine (a cluster node, a container, CI) every offscreen render
(``recipes.render``, ``eval.video=true``, :class:`torchhand.render.HandRenderer`) would then fail
unless the user had set the variable by hand before anything imported mujoco, which inside a
script that does ``import torchhand`` first is too late to fix from torchhand's render code. So the
package picks EGL (Mesa's software EGL works without a GPU or display) the moment it is imported,
and only where GLFW cannot work anyway: Linux, no ``DISPLAY`` or ``WAYLAND_DISPLAY``, the variable
unset, mujoco not yet imported. A user's own ``MUJOCO_GL`` (``osmesa``, ``glfw``) always wins.
"""

from __future__ import annotations

import os
import sys


def default_offscreen_backend(environ=None, platform: str | None = None, imported=None) -> str | None:
    """Set ``MUJOCO_GL=egl`` where GLFW cannot open a context; return what was set (or ``None``).

    Examples:
        >>> env = {}
        >>> default_offscreen_backend(env, "linux", imported={})
        'egl'
        >>> env
        {'MUJOCO_GL': 'egl'}
        >>> default_offscreen_backend({"DISPLAY": ":0"}, "linux", imported={}) is None  # a desktop: GLFW works
        True
        >>> default_offscreen_backend({"MUJOCO_GL": "osmesa"}, "linux", imported={}) is None  # the user's choice
        True
        >>> default_offscreen_backend({}, "darwin", imported={}) is None  # no EGL there; GLFW or CGL
        True
    """
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    imported = sys.modules if imported is None else imported
    if ("MUJOCO_GL" in environ or not platform.startswith("linux") or "mujoco" in imported
            or environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")):
        return None
    environ["MUJOCO_GL"] = "egl"
    return "egl"
