"""``make_base_env``: the Shadow Hand with an object, as a TorchRL env with named observations."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import Compose, EnvBase, StepCounter, TransformedEnv

from torchhand.envs.constants import BACKENDS, OBJECTS, TOUCH_MODES, check_choice
from torchhand.envs.model import HandModel, NonFiniteAction, non_finite_entries
from torchhand.envs.reset import ResetOptions


def make_base_env(
    object: str,
    *,
    backend: str = "native",
    seed: int | None = None,
    touch: str = "continuous",
    touch_threshold: float = 0.0,
    num_envs: int | None = None,
    num_threads: int | None = None,
    randomize_position: bool = False,
    randomize_orientation: bool = False,
    position_std: float = 0.005,
    initial_wrist: tuple[float, float] | str | None = None,
    start_turn_axis: str | None = None,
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
            call, ``batch_size=[num_envs]``), ``"gym"`` (gymnasium-robotics through TorchRL's
            ``GymWrapper``, one hand) or ``"warp"`` (``num_envs`` hands as the worlds of one MuJoCo
            Warp batch held on ``device``, for a GPU: ``pip install torchhand[warp]``; see
            :mod:`torchhand.envs.warp_backend`). All give the same keys and specs; native and gym
            the same trajectories bit for bit, warp to a float32 tolerance (docs/scaling.md).
        seed: seeds the env's generator; the same seed and actions give the same trajectory.
        touch: ``"continuous"`` (raw sensordata), ``"boolean"`` (reading > ``touch_threshold``) or ``"log"`` (log(1+x)).
        touch_threshold: the reading (sensordata units) a boolean touch sensor must exceed to read 1;
            0 (the thesis, gymnasium-robotics' boolean sensors): any contact. A small threshold
            (Yin et al.'s 0.01) ignores grazing contacts.
        num_envs: hands in the batch (native and warp backends; ``batch_size=[num_envs]``); ``None``:
            one hand, ``batch_size=[]``.
        num_threads: rollout threads of the native backend (default: up to one per core).
        randomize_position: add N(0, ``position_std``) (m) per axis to the object's start.
        randomize_orientation: rotate the object's start by uniform [-pi, pi] Euler angles.
        position_std: see ``randomize_position``; thesis value 0.005 m.
        initial_wrist: wrist targets (rad) held from reset, ``"random"`` per episode, or ``None``.
        start_turn_axis: turn the object's start about this world axis (``"x"``, ``"y"``, ``"z"``) by
            a uniform angle in [-pi, pi] at every reset; ``None``: no turn (the thesis).
        max_steps: episode length (steps of 40 ms).
        device: torch device of the env's tensors; with ``backend="warp"`` also where the physics
            runs (``"cuda"``, or ``"cpu"``: Warp's CPU device, slow, for tests).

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
    if isinstance(touch_threshold, bool) or not isinstance(touch_threshold, (int, float)) or not touch_threshold >= 0:
        raise ValueError(f"touch_threshold={touch_threshold!r}: a reading >= 0 (0: any contact, the thesis)")
    if touch_threshold and touch != "boolean":
        raise ValueError(f"touch_threshold={touch_threshold!r} binarizes touch: use it with touch='boolean' (this env: touch={touch!r})")
    if not isinstance(max_steps, int) or isinstance(max_steps, bool) or max_steps < 1:
        raise ValueError(f"max_steps={max_steps!r} must be a positive integer (env steps per episode)")
    reset_options = ResetOptions(
        randomize_position=randomize_position,
        randomize_orientation=randomize_orientation,
        position_std=position_std,
        initial_wrist=initial_wrist,
        start_turn_axis=start_turn_axis,
    )
    if backend == "gym":
        if num_envs not in (None, 1):
            raise ValueError(f"num_envs={num_envs}: the gym backend steps one hand; use backend='native' for a batch")
        from torchhand.envs.gym_backend import HandObservation, make_gym_env

        # gymnasium-robotics' boolean sensors read > 0 only: another threshold binarizes the continuous readings
        threshold = touch_threshold if touch == "boolean" and touch_threshold else None
        raw, hand = make_gym_env(object, "continuous" if threshold else touch, reset_options, device=device)
        observe = HandObservation(hand, touch_threshold=threshold)
        env = HandEnv(raw, Compose(observe, StepCounter(max_steps)), hand=hand)
    elif backend == "warp":
        if num_threads is not None:
            raise ValueError(f"num_threads={num_threads!r} sets the native backend's rollout threads; the warp backend has none (leave it None)")
        from torchhand.envs.warp_backend import WarpHandEnv

        raw = WarpHandEnv(object, num_envs=num_envs, touch=touch, reset_options=reset_options, device=device,
                          touch_threshold=touch_threshold)
        env = HandEnv(raw, Compose(StepCounter(max_steps)), hand=raw.hand)
    else:
        from torchhand.envs.native_backend import NativeHandEnv

        raw = NativeHandEnv(object, num_envs=num_envs, num_threads=num_threads, touch=touch, reset_options=reset_options,
                            device=device, touch_threshold=touch_threshold)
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
    and collectors work the same (tested), seeding included: the outer transforms that draw take
    their seeds from this env's at their next reset (:func:`follow_env_seed`).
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

    def _step(self, tensordict):
        try:
            return super()._step(tensordict)
        except NonFiniteAction as err:
            # The base env sees the action after the inverse transforms, which write it into their
            # own keys (ctrl_target); here the tensordict still holds what the policy was given.
            raise _diagnosed(err, tensordict, self.observation_spec.keys(True, True)) from None


def _diagnosed(err: NonFiniteAction, tensordict, observation_keys) -> NonFiniteAction:
    """``err`` with whether the NaN came in with the observations or arose in the policy."""
    given = {}
    for key in observation_keys:
        value = tensordict.get(key, None)
        if isinstance(value, torch.Tensor):
            given[key if isinstance(key, str) else "/".join(key)] = value.detach().cpu().numpy()
    seen = non_finite_entries(given)
    if seen:
        return NonFiniteAction(err.where, (
            f"{err.where}: its input was already non-finite: {'; '.join(seen)}. The NaN came in with the observations "
            f"(their normalization, the forward model, the physics), not from the policy's weights."
        ))
    return NonFiniteAction(err.where, f"{err} Its observations were finite: the policy itself produced it.")


def reset_mask(tensordict: TensorDictBase | None, batch_size: torch.Size, device=None) -> torch.Tensor:
    """Bool mask of the envs being reset (``_reset`` entry, or all of them on ``device``), shaped ``batch_size``."""
    mask = None if tensordict is None else tensordict.get("_reset", None)
    if mask is None:
        return torch.ones(batch_size, dtype=torch.bool, device=device)
    return mask.reshape(*batch_size, -1).any(-1)


def set_seed(env: EnvBase, seed: int | None, *, static_seed: bool = False) -> int | None:
    """Seed ``env``'s base env and every random transform in it, however it was built.

    The transforms that draw (the tasks' goals, the stabilize wrist) get seeds derived from
    ``seed``, in order from the base env outwards, so ``make_base_env(...)`` with transforms
    appended and ``TransformedEnv(make_base_env(...), Compose(...))`` of the same transforms give the
    same trajectory. TorchRL's own ``TransformedEnv.set_seed`` (what collectors call) seeds the base
    env only; it reaches this function through ``HandEnv.set_seed``, and the random transforms of
    the outer layers then take their derived seeds at the next reset (:func:`follow_env_seed`), so
    either way of seeding gives the same trajectory.

    Examples:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from torchhand.tasks import RotateTask
        >>> base = make_base_env("pen")
        >>> env = TransformedEnv(base, Compose(RotateTask(base.hand)))
        >>> _ = set_seed(env, 3)
        >>> first = env.reset()["goal_quat"]
        >>> _ = env.set_seed(3)  # TorchRL's own: the goal sampler is reseeded at the reset
        >>> bool((env.reset()["goal_quat"] == first).all())
        True
    """
    layers = []
    while isinstance(env, TransformedEnv):
        layers.append(env)
        env = env.base_env
    next_seed = env.set_seed(seed, static_seed=static_seed)
    if seed is not None:
        epoch = getattr(env, "_torchhand_seed", (0, None))[0] + 1
        env._torchhand_seed = (epoch, int(seed))
        randoms = [t for layer in reversed(layers) for t in _flat(layer.transform) if _draws(t)]
        for transform, derived in zip(randoms, _derived_seeds(int(seed), len(randoms))):
            transform.set_seed(derived)
            transform._torchhand_seed_epoch = epoch
    return next_seed


def follow_env_seed(transform) -> None:
    """Reseed a random ``transform`` if its env was seeded since it last was (called at reset).

    The seed is the one :func:`set_seed` gives the transform at its place in the stack (counted
    from the base env outwards), derived from the seed the base env last received through
    :func:`set_seed` (``HandEnv.set_seed`` included): it is how ``wrapped.set_seed(s)`` of TorchRL's
    ``TransformedEnv`` reaches the goal samplers of an outer ``Compose``. A transform not in an
    env, or in an env that was never seeded this way, keeps its own generator.
    """
    try:
        env = transform.container
    except AttributeError:  # not attached to an env yet
        return
    if env is None:
        return
    own = _flat(env.transform) if hasattr(env, "transform") else []
    position = next((i for i, t in enumerate(own) if t is transform), None)
    if position is None:
        return
    inner, layers = env, []
    while isinstance(inner, TransformedEnv):
        layers.append(inner)
        inner = inner.base_env
    epoch, seed = getattr(inner, "_torchhand_seed", (0, None))
    if seed is None or getattr(transform, "_torchhand_seed_epoch", 0) == epoch:
        return
    before = sum(1 for layer in layers[1:] for t in _flat(layer.transform) if _draws(t))
    before += sum(1 for t in own[:position] if _draws(t))
    transform.set_seed(_derived_seeds(seed, before + 1)[-1])
    transform._torchhand_seed_epoch = epoch


def _draws(transform) -> bool:
    return callable(getattr(transform, "set_seed", None))


def _flat(transform) -> list:
    """The transforms of ``transform`` in order, nested Composes opened."""
    if isinstance(transform, Compose):
        return [t for item in transform for t in _flat(item)]
    return [transform]


def _derived_seeds(seed: int, n: int) -> list[int]:
    """The first ``n`` seeds drawn from ``seed``: the k-th random transform of a stack gets the k-th."""
    generator = torch.Generator().manual_seed(seed)
    return [int(torch.randint(2**62, (), generator=generator)) for _ in range(n)]

