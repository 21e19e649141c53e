"""Named accessors over the Shadow Hand MjModel: addresses, ranges and derived constants.

Everything a backend, task or transform needs to know about the model is read here once, from the
MuJoCo model itself, so that no module hard-codes a width, an index or a range.
"""

from __future__ import annotations

import contextlib
import functools
import io
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from torchhand import keys
from torchhand.envs.constants import (
    HAND_PREFIX,
    OBJECT_GEOM,
    OBJECT_JOINT,
    OBJECT_SITE,
    OBJECTS,
    PALM_SENSORS,
    TOUCH_SENSOR_PREFIX,
    WRIST_ACTUATORS,
    check_choice,
)

#: gymnasium-robotics steps the physics 20 times (2 ms each) per env step.
N_SUBSTEPS = 20
#: Env steps of zero (rest) control that gymnasium-robotics runs at reset to let the object settle.
N_SETTLE_STEPS = 10
#: gymnasium-robotics retries a reset whose object centre ends below this height (m): it fell.
RESET_MIN_HEIGHT = 0.04
#: a joint speed (rad/s or m/s) no hand reaches unless the simulation has blown up: a step past it
#: counts as unstable, as NaN/Inf does, and restarts the hand (keys.SIM_RESET)
MAX_SPEED = 1e4


@functools.cache
def import_gymnasium_robotics():
    """Import gymnasium-robotics (registering its envs) without the notice it prints about the
    Adroit envs, which torchhand does not use."""
    import gymnasium as gym

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        import gymnasium_robotics
    gym.register_envs(gymnasium_robotics)
    return gymnasium_robotics


def asset_path(object: str) -> Path:
    """Path of the gymnasium-robotics touch-sensor MJCF file for ``object``."""
    gymnasium_robotics = import_gymnasium_robotics()
    check_choice("object", object, OBJECTS)
    stem = {"cube": "block", "egg": "egg", "pen": "pen"}[object]
    root = Path(gymnasium_robotics.__file__).parent / "envs" / "assets" / "hand"
    return root / f"manipulate_{stem}_touch_sensors.xml"


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, obj, i) or ""


@dataclass(frozen=True, eq=False)
class HandModel:
    """Indices and ranges of one Shadow Hand + object model, computed once from the MjModel.

    Attributes:
        actuator_names: the actuators in the model's (and the action's) order.
        ctrl_low, ctrl_high: actuator control ranges in radians.
        actuator_joint: for each actuator, the index of its joint among the hand joints.
        hand_joint_names: the hand joints (``robot0:*``) in model order.
        hand_qpos_adr, hand_dof_adr: their addresses in ``qpos`` / ``qvel``.
        object_qpos_adr, object_dof_adr: the object's free joint (7 qpos, 6 dofs).
        touch_names, touch_adr: touch sensors and their ``sensordata`` addresses.
        palm_index: positions of the palm sensors within the touch vector.
        wrist_index: positions of the wrist actuators within the action.
        object_site: site id of the object centre; object_rbound: bounding radius of its geom (m).
    """

    object: str
    model: mujoco.MjModel
    actuator_names: tuple[str, ...]
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray
    actuator_joint: np.ndarray
    hand_joint_names: tuple[str, ...]
    hand_qpos_adr: np.ndarray
    hand_dof_adr: np.ndarray
    object_qpos_adr: np.ndarray
    object_dof_adr: np.ndarray
    touch_names: tuple[str, ...]
    touch_adr: np.ndarray
    palm_index: np.ndarray
    wrist_index: np.ndarray
    object_site: int
    object_rbound: float

    @classmethod
    def from_model(cls, object: str, model: mujoco.MjModel) -> HandModel:
        jnt = mujoco.mjtObj.mjOBJ_JOINT
        joints = [_name(model, jnt, j) for j in range(model.njnt)]
        hand_joints = [j for j, n in enumerate(joints) if n.startswith(HAND_PREFIX)]
        act_names = tuple(_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(model.nu))
        if np.any(model.actuator_trntype != mujoco.mjtTrn.mjTRN_JOINT):
            raise ValueError("torchhand expects every Shadow Hand actuator to drive one joint")
        actuator_joint = np.array([hand_joints.index(model.actuator_trnid[a, 0]) for a in range(model.nu)])
        sensors = [_name(model, mujoco.mjtObj.mjOBJ_SENSOR, s) for s in range(model.nsensor)]
        touch = [s for s, n in enumerate(sensors) if n.startswith(TOUCH_SENSOR_PREFIX)]
        touch_names = tuple(sensors[s] for s in touch)
        obj_joint = model.joint(OBJECT_JOINT)
        qadr, dadr = int(obj_joint.qposadr[0]), int(obj_joint.dofadr[0])
        return cls(
            object=object,
            model=model,
            actuator_names=act_names,
            ctrl_low=model.actuator_ctrlrange[:, 0].copy(),
            ctrl_high=model.actuator_ctrlrange[:, 1].copy(),
            actuator_joint=actuator_joint,
            hand_joint_names=tuple(joints[j] for j in hand_joints),
            hand_qpos_adr=np.array([model.jnt_qposadr[j] for j in hand_joints]),
            hand_dof_adr=np.array([model.jnt_dofadr[j] for j in hand_joints]),
            object_qpos_adr=np.arange(qadr, qadr + 7),
            object_dof_adr=np.arange(dadr, dadr + 6),
            touch_names=touch_names,
            touch_adr=np.array([model.sensor_adr[s] for s in touch]),
            palm_index=np.array([touch_names.index(n) for n in PALM_SENSORS]),
            wrist_index=np.array([act_names.index(n) for n in WRIST_ACTUATORS]),
            object_site=model.site(OBJECT_SITE).id,
            object_rbound=float(model.geom_rbound[model.geom(OBJECT_GEOM).id]),
        )

    @property
    def nu(self) -> int:
        return int(self.model.nu)

    @property
    def n_touch(self) -> int:
        return len(self.touch_names)

    @property
    def n_joints(self) -> int:
        return len(self.hand_joint_names)

    @property
    def observation_widths(self) -> dict[str, int]:
        """Width of each base-env observation, in the order the backends write them."""
        return {
            keys.JOINT_POS: self.n_joints,
            keys.JOINT_VEL: self.n_joints,
            keys.OBJECT_VEL: 6,
            keys.OBJECT_POSE: 7,
            keys.TOUCH: self.n_touch,
            keys.ACTUATOR_POS: self.nu,
            keys.REST_CTRL: self.nu,
        }

    @property
    def ctrl_center(self) -> np.ndarray:
        return (self.ctrl_high + self.ctrl_low) / 2.0

    @property
    def ctrl_half_range(self) -> np.ndarray:
        return (self.ctrl_high - self.ctrl_low) / 2.0

    def to_action_units(self, angles: np.ndarray) -> np.ndarray:
        """Map actuator angles (rad) to action units, where [-1, 1] spans the control range."""
        return (np.asarray(angles) - self.ctrl_center) / self.ctrl_half_range

    def to_angles(self, action: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_action_units`."""
        return self.ctrl_center + np.asarray(action) * self.ctrl_half_range

    @functools.cached_property
    def rest_height(self) -> float:
        """Height (m) of the object centre resting on the palm after the reset settle.

        Derived from the physics: the object starts at its model pose, the hand holds its rest
        control (range centres) for the reset settle, and the centre height is read off.
        """
        data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, data)
        settle(self.model, data, self.ctrl_center)
        return float(data.site_xpos[self.object_site, 2])

    @property
    def drop_threshold(self) -> float:
        """How far (m) below :attr:`rest_height` the centre must fall to count as dropped.

        The object's own bounding radius: held by the hand the centre cannot sink that far below
        its resting height without the object leaving the palm (the palm supports it from below).
        """
        return self.object_rbound


class NonFiniteAction(ValueError):
    """A NaN or infinite action reached the base env; ``where`` names the key and the hands."""

    def __init__(self, where: str, message: str):
        super().__init__(message)
        self.where = where


def check_finite_action(action: np.ndarray, key: str = "action") -> None:
    """Refuse a NaN or infinite action before it reaches MuJoCo (which would turn every step of
    that hand into a physics restart and fill MUJOCO_LOG.TXT): a :class:`NonFiniteAction` (a
    ``ValueError``) naming the key and the hands (batch indices) that sent it. ``action`` is
    ``[num_envs, nu]`` or ``[nu]``. A :class:`~torchhand.envs.base.HandEnv` adds to the message
    whether the observations the policy was given were already non-finite.

    Examples:
        >>> check_finite_action(np.zeros((2, 3)))
        >>> check_finite_action(np.array([[0.0, 1.0], [np.nan, 0.0]]))
        Traceback (most recent call last):
        ...
        torchhand.envs.model.NonFiniteAction: non-finite 'action' from hand(s) [1] (batch indices) of 2: the policy produced NaN or Inf. Check the health scalars (train/grad_norm, train/entropy, loss/skipped_updates) and the observations it was given; a checkpoint with non-finite weights cannot be used.
    """
    rows = np.asarray(action).reshape(-1, np.shape(action)[-1])
    finite = np.isfinite(rows).all(-1)
    if not finite.all():
        where = f"non-finite {key!r} from hand(s) {np.flatnonzero(~finite).tolist()} (batch indices) of {len(rows)}"
        raise NonFiniteAction(where, (
            f"{where}: the policy produced NaN or Inf. Check the health scalars (train/grad_norm, train/entropy, "
            f"loss/skipped_updates) and the observations it was given; a checkpoint with non-finite weights cannot be used."
        ))


def non_finite_entries(observations: Mapping[str, np.ndarray]) -> list[str]:
    """``"'state' entries [197] in hand(s) [0, 1]"`` for each floating ``[..., d]`` observation
    with a NaN or Inf (the first 16 entries named).

    Examples:
        >>> non_finite_entries({"state": np.array([[0.0, np.nan], [0.0, np.inf]]), "touch": np.zeros((2, 3))})
        ["'state' entries [1] in hand(s) [0, 1]"]
    """
    found = []
    for name, value in observations.items():
        value = np.asarray(value)
        if not np.issubdtype(value.dtype, np.floating) or value.size == 0 or np.isfinite(value).all():
            continue
        bad = ~np.isfinite(value.reshape(-1, value.shape[-1] if value.ndim else 1))
        found.append(f"{name!r} entries {np.flatnonzero(bad.any(0)).tolist()[:16]} in hand(s) {np.flatnonzero(bad.any(-1)).tolist()}")
    return found


def settle(model: mujoco.MjModel, data: mujoco.MjData, ctrl: np.ndarray) -> None:
    """Hold ``ctrl`` (rad) for the gymnasium-robotics reset settle (10 env steps of 20 substeps)."""
    data.ctrl[:] = ctrl
    mujoco.mj_step(model, data, nstep=N_SETTLE_STEPS * N_SUBSTEPS)


@functools.cache
def hand_model(object: str = "cube") -> HandModel:
    """The :class:`HandModel` of ``object``'s asset, loaded once per process.

    Examples:
        >>> hand = hand_model("egg")
        >>> hand.nu, hand.n_touch, hand.n_joints
        (20, 92, 24)
        >>> hand.actuator_names[hand.wrist_index[0]]
        'robot0:A_WRJ1'
    """
    model = mujoco.MjModel.from_xml_path(str(asset_path(object)))
    return HandModel.from_model(object, model)
