"""TorchRL transforms of the torchhand stack: state, relative control, synergies."""

from torchhand.transforms.delta_action import DeltaActionClip
from torchhand.transforms.state import DEFAULT_LAYOUT, StateConcat
from torchhand.transforms.synergy import SynergyProjection

__all__ = ["DEFAULT_LAYOUT", "DeltaActionClip", "StateConcat", "SynergyProjection"]
