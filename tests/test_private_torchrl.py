"""The private TorchRL methods torchhand overrides, pinned: a torchrl release that changes one of
them fails here, loudly, before it changes a run quietly. pyproject bounds torchrl below the next
minor release for the same reason; raise the bound once these pass on it."""

import inspect

import torch
from tensordict import TensorDict
from torchrl.envs import VecNormV2
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.ppo import PPOLoss

from torchhand.objectives import BoundedRatioPPOLoss
from torchhand.transforms import StableVecNorm


def _params(function):
    return list(inspect.signature(function).parameters)


def test_vecnorm_norm_is_the_method_stablevecnorm_overrides():
    assert "_norm" in vars(VecNormV2), "VecNormV2._norm moved: StableVecNorm._norm no longer overrides anything"
    assert _params(VecNormV2._norm) == ["self", "data", "loc", "var", "count"] == _params(StableVecNorm._norm)


def test_vecnorm_norm_still_reads_var_as_the_second_moment():
    """StableVecNorm raises ``var`` to ``loc**2``: right only while the parent subtracts loc**2 from it."""
    norm = VecNormV2(in_keys=["x"], decay=1.0, eps=1e-2)  # decay 1: no bias correction, the plain moments
    data = TensorDict({"x": torch.tensor([3.0])}, [])
    loc, var, count = (TensorDict({"x": torch.tensor([v])}, []) for v in (1.0, 5.0, 10.0))
    out = norm._norm(data.clone(), loc, var, count)["x"]
    assert torch.allclose(out, torch.tensor([(3.0 - 1.0) / (5.0 - 1.0) ** 0.5]), atol=1e-4)


def test_ppo_log_weight_is_the_method_boundedratioppoloss_overrides():
    owner = next(c for c in ClipPPOLoss.__mro__ if "_log_weight" in vars(c))
    assert owner is PPOLoss, f"_log_weight now lives on {owner.__name__}"
    assert _params(PPOLoss._log_weight) == ["self", "tensordict", "adv_shape"] == _params(BoundedRatioPPOLoss._log_weight)
    returns = inspect.signature(PPOLoss._log_weight).return_annotation
    assert str(returns).count(",") == 3, f"_log_weight returns {returns}: BoundedRatioPPOLoss unpacks 4 values"


def test_vecnorm_stateful_norm_normalizes_with_the_running_statistics_and_leaves_them():
    """HER rebuilds the goal's entries of a stored state with ``VecNormV2._stateful_norm`` (training/her.py):
    the env's own normalization, without a statistics update."""
    from torchhand import make_env
    from torchhand.training.envs import obs_norm_of

    env = make_env("lift", "cube", num_envs=2, seed=0)
    env.append_transform(StableVecNorm(in_keys=["state"], decay=0.9999, eps=1e-2, reduce_batch_dims=True))
    norm = obs_norm_of(env)
    env.rollout(3)  # statistics of a few steps
    before = {k: v.clone() for k, v in norm.state_dict().items() if isinstance(v, torch.Tensor)}
    state = torch.randn(2, env.observation_spec["state"].shape[-1])
    out = norm._stateful_norm(TensorDict({"state": state}, [2]))["state"]
    assert out.shape == state.shape and not torch.equal(out, state)
    again = norm._stateful_norm(TensorDict({"state": state}, [2]))["state"]
    after = {k: v for k, v in norm.state_dict().items() if isinstance(v, torch.Tensor)}
    assert before and torch.equal(out, again) and after.keys() == before.keys() and all(torch.equal(v, before[k]) for k, v in after.items())
