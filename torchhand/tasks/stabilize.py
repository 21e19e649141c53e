"""Experiment 1's stabilize task: keep the object in a shaking hand."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded

from torchhand import keys
from torchhand.envs.model import HandModel
from torchhand.tasks.base import Task


class StabilizeTask(Task):
    """Stabilize: the wrist starts at a random angle and wanders at random; -20 and termination on a drop.

    The task owns the two wrist actuators. The base env draws the wrist angle at every reset
    (``initial_wrist="random"``, the default for this task); at each step the task moves each wrist
    target by N(0, ``shake_std``) in action units (clipped to the control range) and overwrites
    whatever the policy sent for the wrist, so the policy cannot hold the hand still. The wrist
    targets are observed as :data:`~torchhand.keys.WRIST_TARGET`. The thesis only says the angle
    "is randomly changed according to the current angle"; a random walk is that reading.

    Terms: ``drop``. Metric: episode length, the ``step_count`` the base env writes.

    Examples:
        >>> from torchhand.envs import hand_model
        >>> StabilizeTask(hand_model("cube")).weights
        {'drop': -20.0}
    """

    name = "stabilize"
    description = "hold the object while the wrist shakes (experiment 1, Table 4.1)"
    metric_key = keys.STEP_COUNT
    metric_name = "episode length (steps)"
    metric_label = "steps"
    thesis_cube = 59.0
    total_frames = 100_000  # Table 4.3
    default_weights = {"drop": -20.0}
    env_defaults = {"randomize_orientation": False, "randomize_position": False, "max_steps": 100, "initial_wrist": "random"}

    def __init__(self, hand: HandModel, *, shake_std: float = 0.05, seed: int | None = None, **kwargs):
        super().__init__(hand, **kwargs)
        if shake_std < 0:
            raise ValueError(f"shake_std={shake_std} must be >= 0 (action units per step)")
        self.shake_std = float(shake_std)
        self.register_buffer("wrist_index", torch.as_tensor(hand.wrist_index))
        self.generator = torch.Generator()
        self.set_seed(0 if seed is None else seed)

    def set_seed(self, seed: int) -> None:
        """Seed the wrist's random walk (``HandEnv.set_seed`` calls this)."""
        self.generator.manual_seed(int(seed))

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # Env receives the policy's targets with the wrist entries replaced by the shaken wrist.
        action = tensordict.get(keys.ACTION)
        wrist = tensordict.get(keys.WRIST_TARGET)
        noise = torch.randn(wrist.shape, generator=self.generator).to(wrist) * self.shake_std
        action = action.clone()
        action[..., self.wrist_index] = (wrist + noise).clamp(-1.0, 1.0)
        tensordict.set(keys.ACTION, action)
        return tensordict

    def _reset_episode(self, tensordict_reset, mask):
        tensordict_reset.set(keys.WRIST_TARGET, tensordict_reset.get(keys.REST_CTRL)[..., self.wrist_index].clone())

    def _terms(self, tensordict, next_tensordict, dropped):
        next_tensordict.set(keys.WRIST_TARGET, tensordict.get(keys.ACTION)[..., self.wrist_index].clone())
        return {"drop": dropped.float()}

    def metric_spec(self, shape, device):
        return None  # StepCounter's step_count is already in the spec

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec = super().transform_observation_spec(observation_spec)
        shape = observation_spec.shape
        observation_spec[keys.WRIST_TARGET] = Unbounded(shape=(*shape, len(self.hand.wrist_index)), device=observation_spec.device)
        return observation_spec
