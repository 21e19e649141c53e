"""Task 3, lift (thesis eq. 3.5): keep the object off the palm, as high as possible."""

from __future__ import annotations

import torch
from torchrl.data import Categorical

from torchhand import keys
from torchhand.envs.model import HandModel
from torchhand.tasks import rewards
from torchhand.tasks.base import Task

#: Default h_s above the resting height (m): the fingers (about 10 cm long) cannot raise the
#: object's centre that far above where it rests on the palm.
HEIGHT_REF_ABOVE_REST = 0.1


class LiftTask(Task):
    """Lift: ``r = palm + 10 * (h_i - h_s)`` per step, -10 and termination on a drop.

    On the step the object drops only the drop term is paid. ``palm`` is -1 while any palm sensor (:data:`~torchhand.envs.constants.PALM_SENSORS`) reads
    non-zero and +1 otherwise; ``h_i`` is the object centre's height and ``h_s`` (``height_ref``)
    a constant above any reachable height, by default the resting height + 0.1 m. The thesis prints
    ``(h_s - h_i)``, which would reward lowering the object; this implements its stated intent.

    Terms: ``palm`` (+-1), ``height`` (``h_i - h_s``, m), ``drop``. Metric: :data:`~torchhand.keys.OFF_PALM`.

    Examples:
        >>> from torchhand.envs import hand_model
        >>> task = LiftTask(hand_model("egg"))
        >>> round(task.height_ref - task.rest_height, 3)
        0.1
    """

    name = "lift"
    description = "lift the object off the palm and hold it up (eq. 3.5)"
    metric_key = keys.OFF_PALM
    metric_name = "share of steps off the palm"
    metric_label = "off the palm"
    metric_reduction = "mean"
    thesis_cube = 0.64
    total_frames = 700_000  # Table 4.3
    default_weights = {"palm": 1.0, "height": 10.0, "drop": -10.0}
    env_defaults = {"randomize_orientation": True, "randomize_position": True, "max_steps": 100}

    def __init__(self, hand: HandModel, *, height_ref: float | None = None, **kwargs):
        super().__init__(hand, **kwargs)
        self.height_ref = self.rest_height + HEIGHT_REF_ABOVE_REST if height_ref is None else float(height_ref)
        self.register_buffer("palm_index", torch.as_tensor(hand.palm_index))

    # Lift keeps no episode state: its metric is a function of the step's touch, written straight
    # into the tensordict (a partial reset's other hands keep theirs: TorchRL merges the reset).
    def _reset_episode(self, tensordict_reset, mask):
        tensordict_reset.set(keys.OFF_PALM, ~rewards.palm_contact(tensordict_reset.get(keys.TOUCH), self.palm_index))

    def _terms(self, tensordict, next_tensordict, dropped):
        touch = next_tensordict.get(keys.TOUCH)
        height = next_tensordict.get(keys.OBJECT_POSE)[..., 2:3]
        next_tensordict.set(keys.OFF_PALM, ~rewards.palm_contact(touch, self.palm_index))
        alive = (~dropped).float()  # as in the other tasks, the drop step pays the drop term only
        return {
            "palm": rewards.palm_term(touch, self.palm_index) * alive,
            "height": rewards.height_term(height, self.height_ref) * alive,
            "drop": dropped.float(),
        }

    def metric_spec(self, shape, device):
        return Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=device)
