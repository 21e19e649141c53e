"""TorchRL transforms of the torchhand stack: state, forward-model code, relative control, synergies,
observation normalization."""

from torchhand.transforms.applied_action import AppliedAction
from torchhand.transforms.delta_action import DeltaActionClip
from torchhand.transforms.forward_model import DEFAULT_FM, ForwardModelEncoding
from torchhand.transforms.goal import GoalRelative, goal_relative
from torchhand.transforms.obs_norm import StableVecNorm
from torchhand.transforms.state import DEFAULT_LAYOUT, StateConcat, state_layout_of
from torchhand.transforms.state_select import StateSelect
from torchhand.transforms.synergy import SynergyProjection

__all__ = ["AppliedAction", "DEFAULT_FM", "DEFAULT_LAYOUT", "DeltaActionClip", "ForwardModelEncoding", "GoalRelative", "StableVecNorm", "StateConcat", "StateSelect", "SynergyProjection", "goal_relative", "state_layout_of"]
