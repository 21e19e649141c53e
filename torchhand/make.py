"""``make_env``: the standard torchhand environment, built from the library's pieces.

It sits above the three packages it composes (``envs``, ``tasks``, ``transforms``) and below
everything else, so that ``envs`` knows nothing of tasks or transforms (docs/architecture.md).
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from pathlib import Path

import torch
from torchrl.envs import CatFrames, RewardSum, Transform

from torchhand import keys
from torchhand.envs.base import HandEnv, make_base_env
from torchhand.envs.constants import check_choice
from torchhand.errors import UserError
from torchhand.tasks import TASKS, make_task
from torchhand.transforms import (
    DEFAULT_LAYOUT,
    AppliedAction,
    DeltaActionClip,
    ForwardModelEncoding,
    GoalRelative,
    StateConcat,
    SynergyProjection,
)

CONTROLS = ("delta", "absolute")
_BASE_OPTIONS = frozenset(inspect.signature(make_base_env).parameters) - {"object", "backend", "seed"}


def task_option_names(task: str) -> list[str]:
    """The keyword options of a task's constructor, its base class's included (``weights``, ...).

    Examples:
        >>> task_option_names("lift")
        ['drop_threshold', 'height_ref', 'weights']
    """
    names = set()
    for cls in TASKS[task].__mro__:
        if cls.__module__.startswith("torchhand") and "__init__" in vars(cls):
            names |= {n for n, p in inspect.signature(cls.__init__).parameters.items()
                      if p.kind is p.KEYWORD_ONLY or (p.kind is p.POSITIONAL_OR_KEYWORD and n not in ("self", "hand"))}
    return sorted(names)


#: how the goal enters the state (``make_env(goal_obs=...)``): the thesis's absolute goal
#: orientation, the rotation still to do (GoalRelative), or both
GOAL_OBS = {"absolute": (keys.GOAL_QUAT,), "relative": (keys.GOAL_REL_QUAT, keys.GOAL_ERROR),
            "both": (keys.GOAL_QUAT, keys.GOAL_REL_QUAT, keys.GOAL_ERROR)}


def state_layout(
    task: str, goal_in_state: bool | None = None, goal_obs: str = "absolute", *, prev_action: bool = False,
    joint_history: int = 1,
) -> tuple[str, ...]:
    """The ``state`` layout ``make_env`` uses: eq. (3.3), plus the goal for a task that has one
    (``Task.has_goal``: rotate, Table 4.3) as ``goal_obs`` says (:data:`GOAL_OBS`).

    ``joint_history > 1`` puts the joint angles of the last ``joint_history`` steps
    (``joint_pos_history``) where eq. (3.3) has the current ones; ``prev_action`` adds the 20 targets
    the physics received on the last step (``applied_action``) after the joint velocities: with
    relative control they are the target the policy's next step moves from, which the state
    otherwise lacks.

    Examples:
        >>> state_layout("rotate")[-1]
        'goal_quat'
        >>> len(state_layout("rotate", goal_in_state=False))
        6
        >>> state_layout("rotate", goal_obs="relative")[-2:]
        ('goal_rel_quat', 'goal_error')
        >>> state_layout("lift", prev_action=True, joint_history=3)[-3:]
        ('joint_pos_history', 'joint_vel', 'applied_action')
    """
    check_choice("goal_obs", goal_obs, GOAL_OBS)
    check_choice("task", task, TASKS)
    if isinstance(joint_history, bool) or not isinstance(joint_history, int) or joint_history < 1:
        raise UserError(f"joint_history={joint_history!r}: the number of steps of joint angles in the state, >= 1 (1: now only, eq. 3.3)")
    if not isinstance(prev_action, bool):
        raise UserError(f"prev_action={prev_action!r}: true (the last step's targets in the state) or false")
    if goal_in_state is None:
        goal_in_state = TASKS[task].has_goal
    if goal_in_state and not TASKS[task].has_goal:
        with_goal = ", ".join(repr(name) for name, cls in TASKS.items() if cls.has_goal)
        raise UserError(f"goal_in_state=True: the {task!r} task has no goal; these do: {with_goal}")
    layout = tuple(keys.JOINT_POS_HISTORY if k == keys.JOINT_POS and joint_history > 1 else k for k in DEFAULT_LAYOUT)
    if prev_action:
        layout += (keys.APPLIED_ACTION,)
    return (*layout, *GOAL_OBS[goal_obs]) if goal_in_state else layout


def make_env(
    task: str,
    object: str = "cube",
    *,
    synergy: str | torch.Tensor = "adhoc",
    num_synergies: int | None = None,
    control: str = "delta",
    max_delta: float = 0.1,
    backend: str = "native",
    seed: int | None = None,
    goal_in_state: bool | None = None,
    goal_obs: str = "absolute",
    prev_action: bool = False,
    joint_history: int = 1,
    fm: str | Path | torch.nn.Module | None = None,
    extra_rewards: Sequence[Transform] = (),
    **task_options,
) -> HandEnv:
    """The standard env: base env -> task -> state -> synergy -> relative control -> episode reward.

    Transforms, in ``Compose`` order (TorchRL runs the inverse, action-side, from the last one in):

    1. the base env's ``StepCounter(max_steps)`` (after the gym backend's ``HandObservation``),
       then ``AppliedAction`` (observes the 20 targets the physics received, for datasets);
    2. the task (``reward``, ``terminated`` on a drop, its metric and reward terms);
    3. ``StateConcat`` writes ``state`` (the named observations stay beside it); with ``fm``,
       ``ForwardModelEncoding`` then writes ``latent`` (the rotate goal appended to the code);
    4. ``SynergyProjection`` maps synergy coordinates to the 20 absolute targets;
    5. ``DeltaActionClip`` (``control="delta"``) integrates the policy's action in synergy
       coordinates, at most ``max_delta`` of each half range per step;
    6. ``RewardSum`` writes ``episode_reward``.

    So the policy's action goes delta -> synergy -> (task: the stabilize wrist) -> base env.

    Args:
        task: ``"explore"``, ``"rotate"``, ``"lift"`` or ``"stabilize"``.
        object: ``"cube"``, ``"egg"`` or ``"pen"``.
        synergy: a synergy name or a k x 20 matrix (see :mod:`torchhand.synergies`).
        num_synergies: components of ``"human"`` or a matrix to keep.
        control: ``"delta"`` (relative control, the thesis) or ``"absolute"``.
        max_delta: the relative-control step bound (thesis: 0.1).
        backend: see :func:`~torchhand.envs.make_base_env`.
        seed: seeds the env and its random tasks.
        goal_in_state: append the goal to ``state`` (default: for rotate, as in Table 4.3).
        goal_obs: how the goal enters ``state``: ``"absolute"`` (``goal_quat``, the thesis),
            ``"relative"`` (``goal_rel_quat`` and ``goal_error`` from
            :class:`~torchhand.transforms.GoalRelative`: the rotation still to do) or ``"both"``.
        prev_action: add the targets the physics received on the last step (``applied_action``)
            to ``state`` (the previous action, which relative control moves from).
        joint_history: steps of joint angles in ``state`` (``joint_pos_history``, TorchRL's
            ``CatFrames``, padded at reset with the reset's own angles); 1: the current ones (eq. 3.3).
        fm: a forward model whose code the policy can see as ``latent``: ``"default"`` (shipped
            with torchhand), a ``recipes.train_fm`` checkpoint path, or a module; ``None``: none.
        extra_rewards: reward terms of your own (:class:`~torchhand.tasks.RewardTerm`), appended
            right after the task, in order.
        **task_options: base-env options (``max_steps``, ``touch``, ``randomize_position``,
            ``randomize_orientation``, ``position_std``, ``initial_wrist``) override the task's
            thesis defaults (Table 4.3); the rest go to the task (``weights``, ``axis``, ...).

    Examples:
        >>> env = make_env("lift", "egg", seed=0)
        >>> td = env.rollout(3)
        >>> td["next", "state"].shape, env.action_spec.shape
        (torch.Size([3, 245]), torch.Size([7]))
        >>> sorted(td["next", "reward_terms"].keys())
        ['drop', 'height', 'palm']
    """
    check_choice("task", task, TASKS)
    check_choice("control mode", control, CONTROLS)
    base_options = {**TASKS[task].env_defaults}
    base_options.update({k: v for k, v in task_options.items() if k in _BASE_OPTIONS})
    options = {k: v for k, v in task_options.items() if k not in _BASE_OPTIONS}
    env = make_base_env(object, backend=backend, **base_options)
    env.append_transform(AppliedAction())
    unknown = sorted(set(options) - set(task_option_names(task)))
    if unknown:  # say every option the user can pass, not only the one that failed
        raise TypeError(
            f"make_env({task!r}): unknown option(s) {unknown}; options are make_env's own {sorted(MAKE_ENV_OPTIONS)}, "
            f"the base env's {sorted(_BASE_OPTIONS)} and the {task!r} task's {task_option_names(task)}"
        )
    task_transform = make_task(task, env.hand, **options)
    env.append_transform(task_transform)
    for term in extra_rewards:
        if not isinstance(term, Transform):
            raise TypeError(f"extra_rewards: {term!r} is not a transform; build it with torchhand.tasks.RewardTerm(name, fn, weight)")
        env.append_transform(term)
    layout = state_layout(task, goal_in_state, goal_obs, prev_action=prev_action, joint_history=joint_history)
    if keys.GOAL_REL_QUAT in layout:
        env.append_transform(GoalRelative(task_transform.axis))
    if joint_history > 1:
        env.append_transform(CatFrames(N=joint_history, dim=-1, in_keys=[keys.JOINT_POS], out_keys=[keys.JOINT_POS_HISTORY],
                                       padding="same"))
    env.append_transform(StateConcat(layout))
    if fm is not None:
        encoding = ForwardModelEncoding(fm, append_keys=[k for k in layout if k in GOAL_OBS["both"]])
        touch = base_options.get("touch", "continuous")
        if encoding.meta.get("touch", touch) != touch:
            raise ValueError(
                f"the forward model {encoding.meta.get('path')} was trained on touch={encoding.meta['touch']!r} "
                f"readings and this env reads touch={touch!r}; build the env with touch={encoding.meta['touch']!r}"
            )
        env.append_transform(encoding)
    env.append_transform(SynergyProjection(synergy, num_synergies=num_synergies, hand=env.hand))
    if control == "delta":
        env.append_transform(DeltaActionClip(max_delta))
    env.append_transform(RewardSum())
    if seed is not None:
        env.set_seed(seed)
    return env


#: make_env's own keyword arguments (named in its unknown-option error)
MAKE_ENV_OPTIONS = frozenset(inspect.signature(make_env).parameters) - {"task", "object", "task_options"}
