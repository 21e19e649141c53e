"""Names from the gymnasium-robotics Shadow Hand assets: objects, actuators, joints, sensors.

Only names live here; counts, ranges and addresses are read from the MuJoCo model
(see :mod:`torchhand.envs.model`) so nothing depends on a magic width.
"""

from __future__ import annotations

from torchhand.errors import UserError

#: torchhand object name -> the gymnasium-robotics id stem (``HandManipulate<stem>_...``).
OBJECTS: dict[str, str] = {"cube": "Block", "egg": "Egg", "pen": "Pen"}

#: touch mode -> (gymnasium-robotics id suffix, its ``touch_get_obs`` argument).
TOUCH_MODES: dict[str, tuple[str, str]] = {
    "continuous": ("ContinuousTouchSensors", "sensordata"),
    "boolean": ("BooleanTouchSensors", "boolean"),
    # gymnasium-robotics has no registered "log" id; the continuous env computes it on request.
    "log": ("ContinuousTouchSensors", "log"),
}

#: ``"warp"`` needs the optional MuJoCo Warp install (``pip install torchhand[warp]``)
BACKENDS = ("native", "gym", "warp")

HAND_PREFIX = "robot0:"
TOUCH_SENSOR_PREFIX = "robot0:TS_"
OBJECT_JOINT = "object:joint"
OBJECT_SITE = "object:center"
OBJECT_GEOM = "object"

#: The wrist actuators (gymnasium-robotics' 0-based names; Shadow calls them WR2 and WR1).
WRIST_ACTUATORS = ("robot0:A_WRJ1", "robot0:A_WRJ0")

#: Palm touch sensors for the lift task (thesis Figure 3.8): the eight palm pads and the
#: front of the little-finger metacarpal, which is part of the palm surface.
PALM_SENSORS = (
    "robot0:TS_palm_b0",
    "robot0:TS_palm_bl",
    "robot0:TS_palm_bm",
    "robot0:TS_palm_br",
    "robot0:TS_palm_fl",
    "robot0:TS_palm_fm",
    "robot0:TS_palm_fr",
    "robot0:TS_palm_b1",
    "robot0:TS_lfmetacarpal_front",
)


def check_choice(kind: str, value: str, choices) -> str:
    """Return ``value`` if it is one of ``choices``, else raise a ``UserError`` (a ``ValueError``) naming them.

    Examples:
        >>> check_choice("object", "egg", OBJECTS)
        'egg'
        >>> check_choice("object", "ball", OBJECTS)
        Traceback (most recent call last):
        ...
        torchhand.errors.UserError: unknown object 'ball'; choose one of: 'cube', 'egg', 'pen'
    """
    if value not in choices:
        options = ", ".join(repr(c) for c in choices)
        raise UserError(f"unknown {kind} {value!r}; choose one of: {options}")
    return value
