"""``make_base_env``: the Shadow Hand with an object, as a TorchRL env with named observations."""

from __future__ import annotations

import torch
from torchrl.envs import Compose, EnvBase, StepCounter, TransformedEnv

from torchhand.envs.constants import BACKENDS, OBJECTS, TOUCH_MODES, check_choice
from torchhand.envs.model import HandModel
from torchhand.envs.reset import ResetOptions


def make_base_env(
    object: str,
    *,
    backend: str = "native",
    seed: int | None = None,
    touch: str = "continuous",
    num_envs: int | None = None,
    num_threads: int | None = None,
    randomize_position: bool = False,
    randomize_orientation: bool = False,
    position_std: float = 0.005,
    initial_wrist: tuple[float, float] | str | None = None,
    max_steps: int = 100,
    device: str = "cpu",
) -> HandEnv:
    """Build the base env: the hand holding ``object``, named float32 observations, no task.

    Observations (see :mod:`torchhand.keys`): ``touch`` [92], ``object_pose`` [7] (xyz, wxyz),
    ``object_vel`` [6], ``joint_pos`` [24], ``joint_vel`` [24], ``actuator_pos`` [20] and
    ``rest_ctrl`` [20] (both in action units), ``step_count``. The action is 20-D in [-1, 1]:
    absolute targets of the actuators in the model's order, -1 and 1 being the ends of each
    control range. The reward is 0 (tasks write it); episodes are truncated after ``max_steps``.

    Args:
        object: ``"cube"``, ``"egg"`` or ``"pen"``.
        backend: ``"native"`` (the default: ``num_envs`` hands stepped in one batched MuJoCo rollout
            call, ``batch_size=[num_envs]``) or ``"gym"`` (gymnasium-robotics through TorchRL's
            ``GymWrapper``, one hand). Both give the same keys, specs and trajectories.
        seed: seeds the env's generator; the same seed and actions give the same trajectory.
        touch: ``"continuous"`` (raw sensordata), ``"boolean"`` (reading > 0) or ``"log"`` (log(1+x)).
        num_envs: hands in the batch (native backend; ``batch_size=[num_envs]``); ``None``: one hand,
            ``batch_size=[]``.
        num_threads: rollout threads of the native backend (default: up to one per core).
        randomize_position: add N(0, ``position_std``) (m) per axis to the object's start.
        randomize_orientation: rotate the object's start by uniform [-pi, pi] Euler angles.
        position_std: see ``randomize_position``; thesis value 0.005 m.
        initial_wrist: wrist targets (rad) held from reset, ``"random"`` per episode, or ``None``.
        max_steps: episode length (steps of 40 ms).
        device: torch device of the env's tensors.

    Examples:
        >>> env = make_base_env("egg", seed=0)
        >>> td = env.reset()
        >>> td["touch"].shape, td["object_pose"].shape, td["joint_pos"].shape
        (torch.Size([92]), torch.Size([7]), torch.Size([24]))
        >>> env.action_spec.shape
        torch.Size([20])
    """
    check_choice("object", object, OBJECTS)
    check_choice("backend", backend, BACKENDS)
    check_choice("touch mode", touch, TOUCH_MODES)
    if not isinstance(max_steps, int) or isinstance(max_steps, bool) or max_steps < 1:
        raise ValueError(f"max_steps={max_steps!r} must be a positive integer (env steps per episode)")
    reset_options = ResetOptions(
        randomize_position=randomize_position,
        randomize_orientation=randomize_orientation,
        position_std=position_std,
        initial_wrist=initial_wrist,
    )
    if backend == "gym":
        if num_envs not in (None, 1):
            raise ValueError(f"num_envs={num_envs}: the gym backend steps one hand; use backend='native' for a batch")
        from torchhand.envs.gym_backend import HandObservation, make_gym_env

        raw, hand = make_gym_env(object, touch, reset_options, device=device)
        env = HandEnv(raw, Compose(HandObservation(hand), StepCounter(max_steps)), hand=hand)
    else:
        from torchhand.envs.native_backend import NativeHandEnv

        raw = NativeHandEnv(object, num_envs=num_envs, num_threads=num_threads, touch=touch, reset_options=reset_options, device=device)
        env = HandEnv(raw, Compose(StepCounter(max_steps)), hand=raw.hand)
    env.reset_options = reset_options
    if seed is not None:
        env.set_seed(seed)
    return env


class HandEnv(TransformedEnv):
    """A ``TransformedEnv`` that knows its :class:`HandModel` and seeds its random transforms.

    ``set_seed`` seeds the base env and then every transform with a ``set_seed`` method (the
    tasks that draw goals or shake the wrist) with seeds derived from the env's, so one seed fixes
    the whole trajectory. Add transforms with :meth:`append_transform`, or wrap it in TorchRL's own
    ``TransformedEnv(make_base_env(...), Compose(...))``: rollouts without a policy, ``check_env_specs``
    and collectors work the same (tested); seed such an env with :func:`torchhand.envs.set_seed`,
    since TorchRL's ``TransformedEnv.set_seed`` does not reach the outer transforms.
    """

    def __init__(self, env: EnvBase, transform=None, *, hand: HandModel, **kwargs):
        super().__init__(env, transform, **kwargs)
        self.hand = hand

    # TorchRL's TransformedEnv.rand_action defers to the base env's own rand_action when that is
    # overridden, and refuses if transforms change the action. A HandEnv is itself a TransformedEnv,
    # so TransformedEnv(make_base_env(...), Compose(SynergyProjection(...), ...)) hit that refusal on
    # rollout() without a policy. Neither backend samples actions specially: EnvBase's sampler
    # (uniform over this env's action spec) is the right one, and it lets an outer TransformedEnv
    # sample from its own, transformed spec.
    rand_action = EnvBase.rand_action

    def set_seed(self, seed: int | None = None, static_seed: bool = False) -> int | None:
        return set_seed(self, seed, static_seed=static_seed)


def set_seed(env: EnvBase, seed: int | None, *, static_seed: bool = False) -> int | None:
    """Seed ``env``'s base env and every random transform in it, however it was built.

    The transforms that draw (the tasks' goals, the stabilize wrist) get seeds derived from
    ``seed``, in order from the base env outwards, so ``make_base_env(...)`` with transforms
    appended and ``TransformedEnv(make_base_env(...), Compose(...))`` of the same transforms give the
    same trajectory. Use it for the latter: TorchRL's ``TransformedEnv.set_seed`` seeds the base env
    only, never the transforms of the outer ``Compose``.

    Examples:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from torchhand.tasks import RotateTask
        >>> base = make_base_env("pen")
        >>> env = TransformedEnv(base, Compose(RotateTask(base.hand)))
        >>> _ = set_seed(env, 3)
        >>> first = env.reset()["goal_quat"]
        >>> _ = set_seed(env, 3)
        >>> bool((env.reset()["goal_quat"] == first).all())
        True
    """
    layers = []
    while isinstance(env, TransformedEnv):
        layers.append(env)
        env = env.base_env
    next_seed = env.set_seed(seed, static_seed=static_seed)
    if seed is not None:
        seeds = torch.Generator().manual_seed(int(seed))
        for layer in reversed(layers):
            for transform in layer.transform:
                if callable(getattr(transform, "set_seed", None)):
                    transform.set_seed(int(torch.randint(2**62, (), generator=seeds)))
    return next_seed

