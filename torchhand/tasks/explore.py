"""Task 1, explore (thesis Alg. 3.1): reward new orientations and the key turns of Table 3.4."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Unbounded

from torchhand import keys
from torchhand.envs.model import HandModel
from torchhand.geometry import quat_from_axis_angle, quat_mul
from torchhand.tasks import rewards
from torchhand.tasks.base import Task

#: Table 3.4: +/-90 degrees about each axis, and 180 degrees (one key per axis: +180 and -180
#: are the same orientation), as (axis, angle) in the world frame.
KEY_TURNS = (
    [(axis, sign * math.pi / 2) for axis in "xyz" for sign in (1, -1)] + [(axis, math.pi) for axis in "xyz"]
)


#: bits of the visited set per int64 word: 63, so that ``1 << bit`` never reaches the sign bit
WORD_BITS = 63


def visited_words(n_bins: int) -> int:
    """int64 words that hold a visited flag for each of ``n_bins`` orientation cells.

    The set travels in the tensordict every step (the task's episode state): packed, it is 1.9 kB
    per hand instead of 14.6 kB of bools, which collectors copy twice a step.

    Examples:
        >>> visited_words(rewards.n_orientation_bins())
        233
    """
    return math.ceil(n_bins / WORD_BITS)


def mark_visited(words: torch.Tensor, cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mark the orientation ``cell`` [..., 1] in the packed set ``words`` [..., W]; returns the new
    words and whether the cell was new [..., 1].

    Examples:
        >>> words = torch.zeros(1, visited_words(200), dtype=torch.int64)
        >>> words, new = mark_visited(words, torch.tensor([[130]]))
        >>> new.item(), mark_visited(words, torch.tensor([[130]]))[1].item()
        (True, False)
    """
    word, bit = cell // WORD_BITS, cell % WORD_BITS
    held = words.gather(-1, word)
    new = ((held >> bit) & 1) == 0
    return words.scatter(-1, word, held | (1 << bit)), new


def key_orientations(reference: torch.Tensor) -> torch.Tensor:
    """The nine key orientations [..., 9, 4] relative to ``reference`` [..., 4]: world-frame turns
    of Table 3.4 applied to it (``R_key * q_ref``). The first six are the 90 degree keys."""
    turns = torch.stack([quat_from_axis_angle(axis, torch.tensor(angle)) for axis, angle in KEY_TURNS])
    return quat_mul(turns.to(reference), reference.unsqueeze(-2).expand(*reference.shape[:-1], len(KEY_TURNS), 4))


class ExploreTask(Task):
    """Explore: +1 for each orientation cell first reached in the episode, +3 for each 90 degree key
    turn and +6 for each 180 degree key turn (once per episode, relative to the orientation at
    reset), -10 and termination on a drop.

    An orientation's cell is :func:`~torchhand.tasks.rewards.orientation_bin` (canonical sign,
    components rounded to multiples of 0.2). The orientation at reset counts as visited without
    reward, so ``n_orientations`` starts at 1. A key turn is reached when the object's orientation
    is within ``key_tolerance`` (rad, geodesic; default 20 degrees, about the half-width of a grid
    cell) of it. On the step the object drops, only the drop term is paid (Alg. 3.1 returns early).

    Terms: ``novelty``, ``key_90``, ``key_180`` (counts) and ``drop`` (1 on a drop).
    Metric: :data:`~torchhand.keys.N_ORIENTATIONS`.

    Examples:
        >>> from torchhand.envs import hand_model
        >>> task = ExploreTask(hand_model("cube"))
        >>> task.weights
        {'novelty': 1.0, 'key_90': 3.0, 'key_180': 6.0, 'drop': -10.0}
    """

    name = "explore"
    description = "find as many distinct orientations of the object as possible (Alg. 3.1)"
    metric_key = keys.N_ORIENTATIONS
    metric_name = "distinct orientations per episode"
    metric_label = "orientations"
    thesis_cube = 8.61
    total_frames = 1_500_000  # Table 4.3
    default_weights = {"novelty": 1.0, "key_90": 3.0, "key_180": 6.0, "drop": -10.0}
    env_defaults = {"randomize_orientation": True, "randomize_position": False, "max_steps": 100}

    def __init__(self, hand: HandModel, *, key_tolerance: float = math.radians(20), **kwargs):
        super().__init__(hand, **kwargs)
        if not 0 < key_tolerance < math.pi / 2:
            raise ValueError(f"key_tolerance={key_tolerance} rad must be in (0, pi/2): keys are 90 degrees apart")
        self.key_tolerance = float(key_tolerance)
        self.n_bins = rewards.n_orientation_bins()
        self.n_words = visited_words(self.n_bins)

    def episode_state_spec(self, shape, device):
        """The orientation cells visited (packed in int64 words, :func:`mark_visited`), the key
        turns claimed and their orientations, and the count of cells (the metric)."""
        return {
            "visited": Unbounded(shape=(*shape, self.n_words), dtype=torch.int64, device=device),
            "claimed": Categorical(2, shape=(*shape, len(KEY_TURNS)), dtype=torch.bool, device=device),
            "count": Unbounded(shape=(*shape, 1), dtype=torch.int64, device=device),
            "targets": Unbounded(shape=(*shape, len(KEY_TURNS), 4), device=device),
        }

    def _reset_episode(self, tensordict_reset: TensorDictBase, mask: torch.Tensor) -> None:
        batch, state = tensordict_reset.batch_size, self.episode_state(tensordict_reset)
        quat = tensordict_reset.get(keys.OBJECT_POSE)[..., 3:]
        visited = state.ensure("visited", (*batch, self.n_words), torch.int64, 0, device=quat.device)
        claimed = state.ensure("claimed", (*batch, len(KEY_TURNS)), torch.bool, False, device=quat.device)
        count = state.ensure("count", (*batch, 1), torch.int64, 0, device=quat.device)
        targets = state.ensure("targets", (*batch, len(KEY_TURNS), 4), device=quat.device)
        m = mask.unsqueeze(-1)
        first, _ = mark_visited(torch.zeros_like(visited), rewards.orientation_bin(quat).unsqueeze(-1))
        state["visited"] = torch.where(m, first, visited)
        state["claimed"] = claimed & ~m
        state["count"] = torch.where(m, torch.ones_like(count), count)
        state["targets"] = torch.where(m.unsqueeze(-1), key_orientations(quat), targets)

    def _terms(self, tensordict, next_tensordict, dropped):
        state = self.episode_state(next_tensordict)
        quat = next_tensordict.get(keys.OBJECT_POSE)[..., 3:]
        alive = ~dropped
        cell = rewards.orientation_bin(quat).unsqueeze(-1)
        marked, new = mark_visited(state["visited"], cell)
        new = new & alive  # a drop's cell is not paid, nor kept
        state["visited"] = torch.where(alive, marked, state["visited"])
        state["count"] = state["count"] + new.to(torch.int64)
        reached = rewards.newly_reached(quat, state["targets"], state["claimed"], self.key_tolerance)
        reached = reached & alive
        state["claimed"] = state["claimed"] | reached
        return {
            "novelty": new.float(),
            "key_90": reached[..., :6].sum(-1, keepdim=True).float(),
            "key_180": reached[..., 6:].sum(-1, keepdim=True).float(),
            "drop": dropped.float(),
        }

    def _metric(self, tensordict):
        return self.episode_state(tensordict).get("count")
