"""The task contract: a TorchRL transform that writes reward, termination and a metric.

A task reads the base env's named observations, computes named reward terms (pure functions in
:mod:`torchhand.tasks.rewards`), weights and sums them into ``reward``, terminates the episode
when the object drops, and writes its metric. Every term is also written unweighted under
``("reward_terms", <name>)`` so that training can log it as ``reward/<name>``.
"""

from __future__ import annotations

import math
import numbers
from typing import ClassVar

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs import Transform

from torchhand import keys
from torchhand.envs.base import follow_env_seed, reset_mask
from torchhand.envs.model import HandModel
from torchhand.tasks import rewards
from torchhand.transforms.walk import transforms_of

METRIC_REDUCTIONS = ("last", "mean")


class Task(Transform):
    """Base of the four thesis tasks. Subclasses define the terms, their default weights and the metric.

    Args:
        hand: the :class:`~torchhand.envs.HandModel` of the env's object (rest height, palm sensors).
        weights: overrides of :attr:`default_weights`, by term name.
        drop_threshold: metres below the resting height at which the object counts as dropped;
            default :attr:`HandModel.drop_threshold` (the object's bounding radius).

    Subclasses implement :meth:`_terms` (per-step unweighted terms) and, when they keep episode
    state, :meth:`_reset_episode` and :meth:`episode_state_spec`.

    **Episode state lives in the tensordict.** What a task keeps from one step to the next (rotate's
    goal, explore's visited orientations) is an entry ``("task_state", <name>)`` of the step's
    tensordict, declared in the env's state and observation specs, as TorchRL's own stateful
    transforms keep theirs: a step reads it from its input and writes it to ``"next"``, so
    ``step_mdp`` carries it, ``SerialEnv`` and ``ParallelEnv`` ship it to their workers, and a
    tensordict saved mid-episode (or edited by hand) is where the next step goes on from. The task
    object keeps none of it: each call copies the state its input carries to its output, and the
    subclasses work on that copy through :meth:`episode_state` (an :class:`EpisodeState` over the
    output tensordict). A step whose input lacks the state (a tensordict built by hand, or
    ``env.rand_step()`` without one) is refused with a clear error rather than guessed.
    """

    name: ClassVar[str]
    #: one line for listings (``recipes.train --help``, the docs)
    description: ClassVar[str] = ""
    metric_key: ClassVar[str]
    #: what the metric means per episode (the tables' "key metric (...)")
    metric_name: ClassVar[str] = "metric"
    #: the metric in a few words, for a video's caption (``goals: 3``; default :attr:`metric_name`)
    metric_label: ClassVar[str | None] = None
    #: how an episode's metric reduces over its steps: ``"last"`` (a count or length at the end)
    #: or ``"mean"`` (a share of steps, lift's off-palm)
    metric_reduction: ClassVar[str] = "last"
    default_weights: ClassVar[dict[str, float]]
    #: base-env options (``make_base_env`` keywords) this task uses by default (thesis Table 4.3):
    #: its reset distribution and episode length
    env_defaults: ClassVar[dict] = {}
    #: whether the task has a goal the policy must see (the state then carries it by default)
    has_goal: ClassVar[bool] = False
    #: the thesis's trained result on the cube (the plots' reference line), if it has one
    thesis_cube: ClassVar[float | None] = None
    #: frames a training run takes by default (Table 4.3's per-task budget for the thesis's tasks)
    total_frames: ClassVar[int] = 100_000
    #: attributes a training schedule may change while the task runs (:meth:`set_scheduled`),
    #: besides every ``weights.<term>``: rotate's goal range and tolerance (a goal curriculum)
    schedulable: ClassVar[tuple[str, ...]] = ()
    #: constructor keywords that set the training MDP only (``task.train_options`` in the configs,
    #: never the evaluation env's): rotate's ``goal_timeout``; a base-env option of
    #: ``env_defaults`` may be one too (rotate's ``start_turn_axis``)
    train_only_options: ClassVar[tuple[str, ...]] = ()
    #: the goal-dependent terms a task recomputes for another goal (``goal_terms``, hindsight
    #: relabelling: ``algo.her``); empty: the task does not support relabelling
    relabel_terms: ClassVar[tuple[str, ...]] = ()
    #: terms that depend on what was drawn with the goal and that no later state tells, so a
    #: relabelled goal cannot recompute them: relabelling needs their weights at 0
    unrelabelled_terms: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.metric_reduction not in METRIC_REDUCTIONS:
            raise TypeError(f"{cls.__name__}.metric_reduction={cls.metric_reduction!r}: one of {', '.join(METRIC_REDUCTIONS)}")

    @classmethod
    def episode_metric(cls, values: torch.Tensor) -> torch.Tensor:
        """The metric of an episode from its per-step values ``[T, ...]`` (:attr:`metric_reduction`)."""
        return values.float().mean(0) if cls.metric_reduction == "mean" else values[-1].float()

    def __init__(self, hand: HandModel, *, weights: dict[str, float] | None = None, drop_threshold: float | None = None):
        super().__init__(in_keys=[keys.OBJECT_POSE, keys.TOUCH], out_keys=[keys.REWARD])
        for name, weight in (weights or {}).items():  # each message starts weights.<term>=<value>: the key to fix
            if name not in self.default_weights:
                raise ValueError(
                    f"weights.{name}={weight!r}: {type(self).__name__}: unknown reward terms {[name]}; "
                    f"the terms are {sorted(self.default_weights)}"
                )
            if isinstance(weight, bool) or not isinstance(weight, numbers.Real) or not math.isfinite(weight):
                raise ValueError(f"weights.{name}={weight!r}: a reward weight is a finite number, e.g. weights.{name}=1.0")
        self.hand = hand
        self.weights = {**self.default_weights, **(weights or {})}
        self.rest_height = hand.rest_height
        self.drop_threshold = hand.drop_threshold if drop_threshold is None else float(drop_threshold)
        if self.drop_threshold <= 0:
            raise ValueError(f"drop_threshold={drop_threshold} must be > 0 (metres below the resting height)")

    def schedule_names(self) -> list[str]:
        """What :meth:`set_scheduled` takes: ``weights.<term>`` for every term, then :attr:`schedulable`."""
        return [f"weights.{term}" for term in self.default_weights] + list(self.schedulable)

    def set_scheduled(self, name: str, value: float) -> None:
        """Set a weight (``"weights.tilt"``) or a :attr:`schedulable` attribute while the task runs:
        a penalty ramped in from 0, a goal range widened (``torchhand.training.hooks.TaskSchedule``
        calls this between batches; the next step uses the value).

        Examples:
            >>> from torchhand.envs import hand_model
            >>> from torchhand.tasks import RotateTask
            >>> task = RotateTask(hand_model("cube"))
            >>> task.set_scheduled("weights.tilt", -0.05); task.weights["tilt"]
            -0.05
            >>> task.set_scheduled("max_turn", 1.0); task.max_turn
            1.0
            >>> "weights.pose" in task.schedule_names()
            True
        """
        value = float(value)
        if name.startswith("weights.") and name[len("weights."):] in self.default_weights:
            self.weights[name[len("weights."):]] = value
        elif name in self.schedulable:
            self._set_scheduled(name, value)
        else:
            raise ValueError(f"{type(self).__name__}: {name!r} cannot be scheduled; these can: {', '.join(self.schedule_names())}")

    def _set_scheduled(self, name: str, value: float) -> None:
        """Check and set a :attr:`schedulable` attribute (subclasses check their own ranges)."""
        setattr(self, name, value)

    # --- what subclasses provide -------------------------------------------------------------
    def _terms(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase, dropped: torch.Tensor) -> dict:
        """Unweighted terms for this step, each shaped ``[*batch, 1]``."""
        raise NotImplementedError

    def _reset_episode(self, tensordict_reset: TensorDictBase, mask: torch.Tensor) -> None:
        """Reset the episode state of the envs in ``mask`` (``self.episode_state(tensordict_reset)``
        holds what the other envs carry) and write the task's observations."""

    def episode_state_spec(self, shape: torch.Size, device) -> dict[str, TensorSpec]:
        """The specs of the episode state the task keeps, by name (``("task_state", name)`` in the
        tensordict), each shaped ``[*shape, ...]``; empty for a task without episode state."""
        return {}

    def _metric(self, tensordict: TensorDictBase) -> torch.Tensor | None:
        """Current metric per env, ``[*batch, 1]``, from the call's output ``tensordict`` (its
        episode state included); ``None`` when another transform writes it."""
        return None

    def episode_state(self, tensordict: TensorDictBase) -> EpisodeState:
        """The episode state ``tensordict`` carries (``("task_state", name)`` entries), to read and
        write by name: what :meth:`_terms` and :meth:`_reset_episode` work on, on the call's output."""
        return EpisodeState(tensordict)

    def metric_spec(self, shape: torch.Size, device) -> object | None:
        return Unbounded(shape=(*shape, 1), dtype=torch.int64, device=device)

    # --- the transform contract --------------------------------------------------------------
    def dropped(self, next_tensordict: TensorDictBase) -> torch.Tensor:
        height = next_tensordict.get(keys.OBJECT_POSE)[..., 2:3]
        return rewards.dropped(height, self.rest_height, self.drop_threshold)

    def _carry_state(self, source: TensorDictBase | None, target: TensorDictBase, *, required: bool) -> None:
        """Copy the episode state ``source`` carries into ``target`` (the call's output), which the
        call then changes: a copy, because ``source`` is the caller's (a collector's buffers, a
        tensordict kept to replay from) and must not change with the output."""
        carried = None if source is None else source.get(keys.TASK_STATE, None)
        if carried is not None:
            target.set(keys.TASK_STATE, carried.clone())
            return
        spec = self.episode_state_spec(target.batch_size, target.device) if required else None
        if spec:  # empty for a task with no episode state (explore): nothing to carry
            names = ", ".join(spec)
            raise KeyError(
                f"{type(self).__name__}: the input has no {keys.TASK_STATE!r} entry (this task's episode state: "
                f"{names}). Step from the tensordict env.reset() returned, or step_mdp() of the last step, as "
                f"env.rollout() and TorchRL's collectors do; a tensordict built by hand must carry it."
            )

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self._carry_state(tensordict, next_tensordict, required=True)
        dropped = self.dropped(next_tensordict)
        terms = self._terms(tensordict, next_tensordict, dropped)
        reward = sum(self.weights[name] * value for name, value in terms.items())
        next_tensordict.set(keys.REWARD, reward.to(torch.float32))
        for name, value in terms.items():
            next_tensordict.set(keys.reward_term(name), value.to(torch.float32))
        next_tensordict.set(keys.DROPPED, dropped)
        terminated = next_tensordict.get(keys.TERMINATED) | dropped
        next_tensordict.set(keys.TERMINATED, terminated)
        next_tensordict.set(keys.DONE, next_tensordict.get(keys.DONE) | terminated)
        self._write_metric(next_tensordict)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        if hasattr(self, "set_seed"):
            # a task of an outer Compose is not reached by TorchRL's TransformedEnv.set_seed
            follow_env_seed(self)
        device = tensordict_reset.device
        mask = reset_mask(tensordict, tensordict_reset.batch_size, device)
        # The hands outside ``mask`` go on with the state they carry. A reset need not see it:
        # TorchRL's rollouts and collectors reset with the ``_reset`` keys alone
        # (``select_reset_only``) and keep the input's values for the hands not reset, so what
        # this call writes for those is dropped; a first reset carries none.
        self._carry_state(tensordict, tensordict_reset, required=False)
        self._reset_episode(tensordict_reset, mask)
        shape = (*tensordict_reset.batch_size, 1)
        for name in self.default_weights:
            tensordict_reset.set(keys.reward_term(name), torch.zeros(shape, device=device))
        tensordict_reset.set(keys.DROPPED, torch.zeros(shape, dtype=torch.bool, device=device))
        self._write_metric(tensordict_reset)
        return tensordict_reset

    def _write_metric(self, tensordict: TensorDictBase) -> None:
        metric = self._metric(tensordict)
        if metric is not None:
            tensordict.set(self.metric_key, metric.clone())

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        # Rewards need the step's input too; everything happens in _step and _reset.
        return next_tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # outside an env (a replay buffer's sample, after its extend ran stabilize's inverse): the
        # stored step already carries the rewards and the episode state
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = observation_spec.shape, observation_spec.device
        observation_spec[keys.REWARD_TERMS] = Composite(
            {name: Unbounded(shape=(*shape, 1), device=device) for name in self.default_weights},
            shape=shape,
            device=device,
        )
        observation_spec[keys.DROPPED] = Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=device)
        metric = self.metric_spec(shape, device)
        if metric is not None:
            observation_spec[self.metric_key] = metric
        state = self._state_composite(shape, device)
        if state is not None:
            observation_spec[keys.TASK_STATE] = state
        return observation_spec

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        # The episode state is an input of every step (as DeltaActionClip's targets are): declared
        # in the state spec, so that batched envs send it to their workers.
        state = self._state_composite(input_spec.shape, input_spec.device)
        if state is not None:
            input_spec = input_spec.clone()
            input_spec["full_state_spec"][keys.TASK_STATE] = state
        return input_spec

    def _state_composite(self, shape: torch.Size, device) -> Composite | None:
        specs = self.episode_state_spec(shape, device)
        return Composite(specs, shape=shape, device=device) if specs else None

    def extra_repr(self) -> str:
        return f"weights={self.weights}"


def task_of(env) -> Task:
    """The :class:`Task` transform in ``env``'s stack (a ``make_env`` env, or one built by hand)."""
    task = next((t for t in transforms_of(env) if isinstance(t, Task)), None)
    if task is None:
        raise ValueError("this env has no torchhand task transform: build it with torchhand.make_env")
    return task


class EpisodeState:
    """A task's per-env episode state in a tensordict: its ``("task_state", name)`` entries, each
    ``[*batch, ...]``, read and written by name. A view: it holds nothing but the tensordict.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = TensorDict({}, batch_size=[3])
        >>> state = EpisodeState(td)
        >>> state.ensure("count", (3, 1), torch.int64, 0).sum().item()
        0
        >>> state["count"] = state["count"] + 2
        >>> td["task_state", "count"].flatten().tolist(), "count" in state
        ([2, 2, 2], True)
    """

    def __init__(self, tensordict: TensorDictBase):
        self._tensordict = tensordict

    def ensure(self, name: str, shape: torch.Size, dtype=torch.float32, fill=0, device=None) -> torch.Tensor:
        """The entry ``name``, created filled with ``fill`` where the tensordict has none (a first
        reset) or one of another shape or device."""
        t = self.get(name)
        if t is None or t.shape != torch.Size(shape) or (device is not None and t.device != torch.device(device)):
            t = torch.full(shape, fill, dtype=dtype, device=device)
            self[name] = t
        return t

    def get(self, name: str, default=None) -> torch.Tensor | None:
        return self._tensordict.get((keys.TASK_STATE, name), default)

    @property
    def tensors(self) -> dict[str, torch.Tensor]:
        """The entries, by name (empty where the tensordict carries no state)."""
        carried = self._tensordict.get(keys.TASK_STATE, None)
        return {} if carried is None else dict(carried.items())

    def __contains__(self, name: str) -> bool:
        return self.get(name) is not None

    def __getitem__(self, name: str) -> torch.Tensor:
        value = self.get(name)
        if value is None:
            raise KeyError(f"no episode state {name!r} in the tensordict (it carries: {', '.join(self.tensors) or 'none'})")
        return value

    def __setitem__(self, name: str, value: torch.Tensor) -> None:
        self._tensordict.set((keys.TASK_STATE, name), value)
