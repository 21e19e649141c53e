"""Hindsight relabelling (``algo.her``) for goal-conditioned tasks: TorchRL's ``HERReplayBuffer``
with the fixes that batched hands need, the task's reward recomputed for the new goal, and the
policy's state rebuilt around it.

TorchRL 0.15's ``HERReplayBuffer`` (``torchrl.data``) relabels at sample time from a 1-D storage,
reading episode ends from ``done`` only. Three things go wrong with a batch of hands, and one more
for a state vector that holds the goal (docs/algorithms.md has the upstream fixes):

1. **Episodes of different hands mix.** A collector batch ``[hands, T]`` flattened hand by hand
   puts hand 0's unfinished episode next to hand 1's first one, and nothing marks the seam: a
   "future" goal is taken from another hand. :func:`mark_segments` writes ``("next",
   "segment_end")``, done or the last step of each hand's row, and the buffer reads its boundaries
   there. The price: a future goal lies at most ``frames_per_batch / num_envs`` steps ahead.
2. **The goal is the pre-action one.** The default ``achieved_goal_key`` is the state's own, so a
   "future" goal of offset 0 is the orientation the step started from. The buffer here takes
   ``("next", "achieved_goal")``, the orientation after the step (SB3's and baselines' HER).
3. **The first sample after a multi-item extend into a full buffer raises** (the boundary cache's
   key compares two index tensors). :meth:`HandHERReplayBuffer._storage_cache_key` keeps the cursor
   as an int.
4. **The state keeps the old goal.** The goal is overwritten in ``goal_quat``, but the policy and
   the critics read ``state``, which holds the goal (or the rotation to it) normalized:
   :meth:`GoalRelabel.rebuild_state` writes the new goal's entries into ``state`` at t and t+1
   with the env's current normalization.

5. **A weight on a schedule changes under the buffer.** The stored reward was paid at the weights
   of its time; recomputing the goal terms at today's weights would mix two sets (a ramped
   ``off_axis``). :meth:`GoalRelabel.mark` stores each step's weights of the relabelled terms
   (``("next", "relabel_weights")``), and :meth:`GoalRelabel.reward` uses those.

A wrap of the storage cannot split a segment: the buffer's size is a whole number of collector
batches (:func:`her_buffer_size`), so every write ends on a boundary.
"""

from __future__ import annotations

import math

import torch
import torchrl
from tensordict import TensorDict, TensorDictBase
from torchrl.data import HERReplayBuffer, LazyTensorStorage
from torchrl.envs import ClipTransform, VecNormV2

try:
    from torchrl.data.replay_buffers.her import _resolve_cursor
except ImportError as err:  # every torchhand import goes through here: say what changed, not just the name
    raise ImportError(
        f"torchrl {torchrl.__version__} has no torchrl.data.replay_buffers.her._resolve_cursor, the private helper "
        f"torchhand/training/her.py imports (pinned by tests/test_private_torchrl.py; pyproject bounds torchrl < 0.16)"
    ) from err

from torchhand import keys
from torchhand.errors import UserError
from torchhand.tasks import TASKS
from torchhand.tasks.base import task_of
from torchhand.transforms import state_layout_of
from torchhand.transforms.goal import goal_relative
from torchhand.transforms.walk import transforms_of

STRATEGIES = ("future", "final", "episode")
#: the state's entries that hold the goal, each computed from (object orientation, goal)
_GOAL_ENTRIES = (keys.GOAL_QUAT, keys.GOAL_REL_QUAT, keys.GOAL_ERROR)


def mark_segments(batch: TensorDictBase) -> TensorDictBase:
    """Write ``("next", "segment_end")`` into a collector batch ``[*hands, T]``: ``done``, or the
    last step of the hand's row, so that a flattened batch has a boundary wherever one hand's
    transitions end and the next hand's begin; and ``("next", "achieved_goal")``, the orientation
    (the quaternion of ``object_pose``) that each transition reached.

    Examples:
        >>> pose = torch.zeros(2, 3, 7)
        >>> pose[..., 3] = 1.0
        >>> batch = TensorDict({
        ...     ("next", "done"): torch.tensor([[False, True, False], [False, False, False]]).unsqueeze(-1),
        ...     ("next", "object_pose"): pose}, [2, 3])
        >>> batch = mark_segments(batch)
        >>> batch["next", "segment_end"].squeeze(-1).tolist()
        [[False, True, True], [False, False, True]]
        >>> batch["next", "achieved_goal"][0, 0].tolist()
        [1.0, 0.0, 0.0, 0.0]
    """
    end = batch.get(("next", keys.DONE)).clone()
    end[..., -1, :] = True
    batch.set(("next", keys.SEGMENT_END), end)
    batch.set(("next", keys.ACHIEVED_GOAL), batch.get(("next", keys.OBJECT_POSE))[..., 3:].clone())
    return batch


def her_buffer_size(buffer_size: int, frames_per_batch: int) -> int:
    """``buffer_size`` rounded up to whole collector batches (so that no wrap splits a segment).

    Examples:
        >>> her_buffer_size(10000, 1024)
        10240
    """
    return math.ceil(buffer_size / frames_per_batch) * frames_per_batch


class GoalRelabel:
    """What relabelling needs of the training env: its task's goal terms (the reward for another
    goal) and where ``state`` holds the goal (to rebuild it).

    Args:
        env: the env the agent trains on (``make_env`` + ``env_from_cfg``'s normalization): its task
            must list :attr:`~torchhand.tasks.Task.relabel_terms` (rotate does), and its state
            must hold the goal.
    """

    def __init__(self, env):
        try:
            task = task_of(env)
        except ValueError:
            task = None
        if task is None or not task.relabel_terms:
            goal_tasks = ", ".join(f"task={name}" for name, cls in sorted(TASKS.items()) if cls.relabel_terms)
            what = "this env" if task is None else f"the {task.name!r} task"
            raise UserError(f"algo.her: {what} has no goal to relabel; hindsight relabelling is for "
                            f"goal-conditioned tasks ({goal_tasks}); set algo.her=null")
        fixed = [name for name in task.unrelabelled_terms if task.weights.get(name)]
        if fixed:
            zero = " ".join(f"task.options.weights.{name}=0" for name in fixed)
            raise UserError(f"algo.her with {', '.join(f'{n}={task.weights[n]}' for n in fixed)}: "
                            f"{'this term depends' if len(fixed) == 1 else 'these terms depend'} on what was drawn with "
                            f"the goal, which a relabelled goal does not tell; set {zero} (the "
                            f"{', '.join(task.relabel_terms)} terms relabel)")
        self.task = task
        offset, self.slices = 0, {}
        for name, width in state_layout_of(env):
            if name in _GOAL_ENTRIES:
                self.slices[name] = slice(offset, offset + width)
            offset += width
        self.width = offset
        if not self.slices:
            raise UserError("algo.her: the state holds no goal (task.options.goal_in_state=false); the policy could not "
                            "tell relabelled goals apart: set goal_in_state=true")
        found = transforms_of(env)
        self.norm = next((t for t in found if isinstance(t, VecNormV2) and keys.STATE in t.in_keys), None)
        self.clip = next((t for t in found if isinstance(t, ClipTransform) and keys.STATE in t.in_keys), None)

    def mark(self, batch: TensorDictBase) -> TensorDictBase:
        """Prepare a collector batch ``[*hands, T]`` for the buffer: :func:`mark_segments`, and the
        weights the task's relabelled terms have now, when the batch was collected (a training
        schedule may change them before the rows are sampled), as ``("next", "relabel_weights")``."""
        mark_segments(batch)
        reward = batch.get(("next", keys.REWARD))
        now = torch.tensor([float(self.task.weights[name]) for name in self.task.relabel_terms], dtype=reward.dtype,
                           device=reward.device)
        batch.set(("next", keys.RELABEL_WEIGHTS), now.expand(*batch.shape, now.numel()).clone())
        return batch

    def stored_keys(self) -> list:
        """What the replay buffer must keep besides what the loss reads."""
        out = [keys.GOAL_QUAT, keys.OBJECT_POSE, ("next", keys.GOAL_QUAT), ("next", keys.OBJECT_POSE),
               ("next", keys.DROPPED), ("next", keys.SEGMENT_END), ("next", keys.ACHIEVED_GOAL),
               ("next", keys.RELABEL_WEIGHTS)]
        out += [("next", keys.SIM_RESET)]
        out += [("next", *keys.reward_term(name)) for name in self.task.relabel_terms]
        return out

    def reward(self, td: TensorDictBase) -> torch.Tensor:
        """The stored reward with the goal terms recomputed for ``td``'s (relabelled) goal at the
        weights they had when the step was collected (:meth:`mark`; the task's current ones for rows
        stored without them): ``r - sum w_k term_k(old goal) + sum w_k term_k(new goal)``."""
        dropped = td.get(("next", keys.DROPPED)).bool()
        moved = dropped | td.get(("next", keys.SIM_RESET), torch.zeros_like(dropped)).bool()
        new = self.task.goal_terms(td.get(keys.OBJECT_POSE)[..., 3:], td.get(("next", keys.OBJECT_POSE))[..., 3:],
                                   td.get(keys.GOAL_QUAT), dropped=dropped, moved=moved)
        reward = td.get(("next", keys.REWARD))
        then = td.get(("next", keys.RELABEL_WEIGHTS), None)
        for k, name in enumerate(self.task.relabel_terms):
            weight = self.task.weights[name] if then is None else then[..., k : k + 1]
            reward = reward + weight * (new[name] - td.get(("next", *keys.reward_term(name))))
        return reward.to(td.get(("next", keys.REWARD)).dtype)

    def goal_entries(self, object_quat: torch.Tensor, goal: torch.Tensor) -> dict[str, torch.Tensor]:
        rel, err = goal_relative(object_quat, goal, self.task.axis)
        return {keys.GOAL_QUAT: goal, keys.GOAL_REL_QUAT: rel, keys.GOAL_ERROR: err}

    def rebuild_state(self, td: TensorDictBase) -> None:
        """Write the goal's entries of ``state`` at t and t+1 for ``td``'s goal, normalized and
        clipped as the env does (its current statistics)."""
        for prefix in ((), ("next",)):
            state = td.get((*prefix, keys.STATE))
            raw = torch.zeros_like(state)
            entries = self.goal_entries(td.get((*prefix, keys.OBJECT_POSE))[..., 3:], td.get((*prefix, keys.GOAL_QUAT)))
            for name, where in self.slices.items():
                raw[..., where] = entries[name]
            if self.norm is not None:
                # VecNormV2's own normalization of a tensordict, without a statistics update (a
                # private method: tests/test_private_torchrl.py watches it)
                raw = self.norm._stateful_norm(TensorDict({keys.STATE: raw}, raw.shape[:-1])).get(keys.STATE)
            if self.clip is not None:
                raw = raw.clamp(float(self.clip.low), float(self.clip.high))
            rebuilt = state.clone()
            for where in self.slices.values():
                rebuilt[..., where] = raw[..., where]
            td.set_((*prefix, keys.STATE), rebuilt)


class HandHERReplayBuffer(HERReplayBuffer):
    """``torchrl.data.HERReplayBuffer`` for batches of hands: boundaries at ``("next",
    "segment_end")`` (:func:`mark_segments`), goals the post-step orientations ``("next",
    "achieved_goal")``, rewards from :meth:`GoalRelabel.reward`, the state rebuilt around the new
    goal, and an int cursor in the boundary cache's key (the module docstring says why each)."""

    def __init__(self, relabel: GoalRelabel, *, size: int, batch_size: int, strategy: str = "future", her_ratio: float = 0.8):
        if strategy not in STRATEGIES:
            raise UserError(f"algo.her={strategy!r}: choose one of {', '.join(STRATEGIES)}, or null (no relabelling)")
        if not 0 < her_ratio <= 1:
            raise UserError(f"algo.her_ratio={her_ratio}: the share of each minibatch relabelled, in (0, 1] (HER's 0.8)")
        super().__init__(relabel.reward, strategy=strategy, her_ratio=her_ratio, goal_key=keys.GOAL_QUAT,
                         achieved_goal_key=("next", keys.ACHIEVED_GOAL), end_key=("next", keys.SEGMENT_END),
                         storage=LazyTensorStorage(size), batch_size=batch_size)
        self.relabel = relabel

    def _storage_cache_key(self, storage) -> tuple:
        # torchrl's key holds the last extend's index tensor: comparing two of them raises
        return (len(storage), _resolve_cursor(getattr(storage, "_last_cursor", None)), bool(getattr(storage, "_is_full", False)))

    def _sample(self, batch_size: int):
        data, info = super()._sample(batch_size)
        n_her = int(data.shape[0] * self.her_ratio)
        if n_her and len(self._get_episode_ends(self._storage)):  # the rows the parent relabelled
            with data.unlock_():
                self.relabel.rebuild_state(data[:n_her])
        return data, info
