"""The episode start shared by every backend: wrist angle, object pose noise, settle.

The thesis (Table 4.3, section 4.2) randomizes the initial position with N(0, 0.005 m) per axis
and the initial orientation with a uniform angle in [-pi, pi] about each Euler axis. That is not
what gymnasium-robotics' own ``_reset_sim`` draws (a random axis and angle), so torchhand replaces
it with this function on both backends; the retry-until-on-palm rule is kept from gymnasium-robotics.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from torchhand.envs.model import RESET_MIN_HEIGHT, HandModel, settle
from torchhand.geometry import euler_xyz_to_quat, quat_mul_np

_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class ResetOptions:
    """How an episode starts.

    Attributes:
        randomize_position: add N(0, ``position_std``) per axis to the object's start position.
        randomize_orientation: rotate the object's start orientation by extrinsic x, y, z angles
            each uniform in [-pi, pi].
        position_std: standard deviation of the position noise (m); thesis: 0.005.
        initial_wrist: wrist targets (rad, ``(WRJ1, WRJ0)``) held at reset; ``None`` keeps the
            gymnasium-robotics rest control (range centres); ``"random"`` draws each uniformly in
            its control range at every reset (the stabilize task).
        start_turn_axis: ``"x"``, ``"y"`` or ``"z"``: turn the object's start about that world
            axis by an angle uniform in [-pi, pi] (after ``randomize_orientation``, if both); ``None``
            (the thesis): no turn. Not in the thesis: a rotate training env's starts then cover every
            heading about the task's axis, not only the one the hand holds the object in at reset.
    """

    randomize_position: bool = False
    randomize_orientation: bool = False
    position_std: float = 0.005
    initial_wrist: tuple[float, float] | str | None = None
    start_turn_axis: str | None = None

    def __post_init__(self):
        if self.start_turn_axis not in (None, *_AXES):
            raise ValueError(f"start_turn_axis={self.start_turn_axis!r}: one of {', '.join(map(repr, _AXES))}, or None (no turn)")
        wrist = self.initial_wrist
        if isinstance(wrist, str):
            if wrist != "random":
                raise ValueError(f"initial_wrist={wrist!r}: use None, 'random' or a pair of angles (rad)")
        elif wrist is not None and len(tuple(wrist)) != 2:
            raise ValueError(f"initial_wrist={wrist!r}: give two angles (rad) for (WRJ1, WRJ0)")
        if self.position_std < 0:
            raise ValueError(f"position_std={self.position_std} must be >= 0")


def sample_starts(
    hand: HandModel, init_qpos: np.ndarray, options: ResetOptions, rng: np.random.Generator, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """``k`` episode starts, drawn at once: qpos [k, nq] before the settle and the rest control [k, nu]
    (rad) held during it. Every backend draws its starts here, in this order: wrist, orientation,
    the turn about ``start_turn_axis``, position (an option that is off draws nothing, so turning
    one on leaves the others' draws as they were only up to it)."""
    qpos = np.tile(init_qpos, (k, 1))
    ctrl = np.tile(hand.ctrl_center, (k, 1))
    w = hand.wrist_index
    if isinstance(options.initial_wrist, str):
        ctrl[:, w] = rng.uniform(hand.ctrl_low[w], hand.ctrl_high[w], size=(k, len(w)))
    elif options.initial_wrist is not None:
        ctrl[:, w] = np.clip(np.asarray(options.initial_wrist, np.float64), hand.ctrl_low[w], hand.ctrl_high[w])
    if options.initial_wrist is not None:  # start the wrist there rather than let it swing there
        qpos[:, hand.hand_qpos_adr[hand.actuator_joint[w]]] = ctrl[:, w]
    obj = hand.object_qpos_adr
    pos, quat = qpos[:, obj[:3]], qpos[:, obj[3:]]
    if options.randomize_orientation:
        quat = quat_mul_np(euler_xyz_to_quat(rng.uniform(-np.pi, np.pi, size=(k, 3))), quat)
    if options.start_turn_axis is not None:  # a world-frame turn: multiplied on the left, about the object's centre
        euler = np.zeros((k, 3))
        euler[:, _AXES.index(options.start_turn_axis)] = rng.uniform(-np.pi, np.pi, size=k)
        quat = quat_mul_np(euler_xyz_to_quat(euler), quat)
    if options.randomize_position:
        pos = pos + rng.normal(scale=options.position_std, size=(k, 3))
    qpos[:, obj[:3]] = pos
    qpos[:, obj[3:]] = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    return qpos, ctrl


def reset_sim(
    hand: HandModel,
    data: mujoco.MjData,
    init_qpos: np.ndarray,
    options: ResetOptions,
    rng: np.random.Generator,
) -> tuple[bool, np.ndarray]:
    """Start an episode in ``data``; return (object still on the palm, rest control in rad).

    A ``False`` flag means the object fell during the settle; callers draw again, as
    gymnasium-robotics does.
    """
    model = hand.model
    qpos, ctrl = sample_starts(hand, init_qpos, options, rng, 1)
    qpos, ctrl = qpos[0], ctrl[0]
    data.time = 0.0
    data.qpos[:] = qpos
    data.qvel[:] = 0.0
    if model.na:
        data.act[:] = 0.0
    mujoco.mj_forward(model, data)
    data.qacc_warmstart[:] = 0.0  # as a fresh rollout call starts: see gym_backend._ThesisReset
    settle(model, data, ctrl)
    # gymnasium-robotics' on-palm check runs mj_forward here, so the first observation's sensors
    # are those of the settled state. From a zero warm start, so that the native backend (which
    # gets them from a one-substep rollout of the settled state) reads the same numbers.
    data.qacc_warmstart[:] = 0.0
    mujoco.mj_forward(model, data)
    on_palm = bool(data.site_xpos[hand.object_site, 2] > RESET_MIN_HEIGHT)
    return on_palm and bool(np.isfinite(data.qpos).all()), ctrl
