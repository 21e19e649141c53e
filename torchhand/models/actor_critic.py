"""Actor, value and Q networks as TorchRL modules (thesis Table 4.1: 2 hidden layers of 256)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

from torchhand import keys
from torchhand.models.batchrenorm import CappedBatchRenorm1d


def make_actor(obs_key: str, obs_dim: int, action_spec: Bounded, hidden_sizes: Sequence[int] = (256, 256),
               prefix: Sequence[TensorDictModule] = ()) -> ProbabilisticActor:
    """A tanh-Gaussian policy over ``obs_key`` for a bounded action (the env's ``action_spec``).

    ``prefix``: modules run before the head, which write ``obs_key`` (a trainable encoder: their
    parameters are the actor's, trained by its loss).

    Examples:
        >>> from torchrl.data import Bounded
        >>> actor = make_actor("state", 245, Bounded(-1.0, 1.0, shape=(7,)))
        >>> from tensordict import TensorDict
        >>> actor(TensorDict({"state": torch.zeros(245)}))["action"].shape
        torch.Size([7])
    """
    act_dim = action_spec.shape[-1]
    # The bounds of one hand: a batched env's spec repeats them per hand ([num_envs, k]), which
    # broadcasts against a [num_envs, k] action but not against a replay minibatch (eager TanhNormal
    # skips the check for unit bounds; torch.compile does not).
    low, high = (b.reshape(-1, act_dim) for b in (action_spec.space.low, action_spec.space.high))
    if (low == low[0]).all() and (high == high[0]).all():
        low, high = low[0], high[0]
    else:
        low, high = action_spec.space.low, action_spec.space.high
    net = nn.Sequential(
        MLP(in_features=obs_dim, out_features=2 * act_dim, num_cells=list(hidden_sizes), activation_class=nn.Tanh),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0"),
    )
    module = TensorDictModule(net, in_keys=[obs_key], out_keys=["loc", "scale"])
    if prefix:
        module = TensorDictSequential(*prefix, module)
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high},
        return_log_prob=True,
    )


def make_value(obs_key: str, obs_dim: int, hidden_sizes: Sequence[int] = (256, 256),
               prefix: Sequence[TensorDictModule] = ()) -> ValueOperator | TensorDictSequential:
    """A state-value network V(obs) for PPO's critic (``prefix`` as in :func:`make_actor`: the same
    module objects share their weights with the actor)."""
    net = MLP(in_features=obs_dim, out_features=1, num_cells=list(hidden_sizes), activation_class=nn.Tanh)
    value = ValueOperator(net, in_keys=[obs_key])
    return TensorDictSequential(*prefix, value) if prefix else value


def make_qvalue(obs_key: str, obs_dim: int, act_dim: int, hidden_sizes: Sequence[int] = (256, 256), *,
                out_features: int = 1, batch_renorm: dict | None = None) -> ValueOperator:
    """A Q network Q(obs, action) for SAC, TQC and CrossQ.

    ``out_features``: TQC's quantiles per network (1: one value, SAC's). ``batch_renorm``: the
    keyword arguments of a :class:`~torchhand.models.CappedBatchRenorm1d` put on the input and after
    every hidden layer, before its ReLU (CrossQ's critic, Bhatt et al. 2024: the normalization
    replaces target networks); ``None``: a plain MLP.

    Examples:
        >>> q = make_qvalue("state", 10, 3, (32, 32), out_features=5, batch_renorm={"warmup_steps": 100})
        >>> from tensordict import TensorDict
        >>> q(TensorDict({"state": torch.zeros(4, 10), "action": torch.zeros(4, 3)}, [4]))["state_action_value"].shape
        torch.Size([4, 5])
        >>> sum(isinstance(m, CappedBatchRenorm1d) for m in q.modules())
        3
    """
    if batch_renorm is None:
        net = MLP(in_features=obs_dim + act_dim, out_features=out_features, num_cells=list(hidden_sizes),
                  activation_class=nn.ReLU)
    else:
        layers, width = [CappedBatchRenorm1d(obs_dim + act_dim, **batch_renorm)], obs_dim + act_dim
        for cells in hidden_sizes:
            layers += [nn.Linear(width, cells), CappedBatchRenorm1d(cells, **batch_renorm), nn.ReLU()]
            width = cells
        net = _Concatenated(*layers, nn.Linear(width, out_features))
    return ValueOperator(net, in_keys=[obs_key, keys.ACTION])


class _Concatenated(nn.Sequential):
    """A Sequential over its inputs concatenated on the last dimension (as torchrl's MLP takes
    several inputs), for a Q network whose layers torchrl's MLP cannot lay out: CrossQ normalizes
    the input itself, before the first linear layer."""

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return super().forward(torch.cat(inputs, -1))
