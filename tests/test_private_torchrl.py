"""The private TorchRL methods torchhand overrides or calls, pinned: a torchrl release that changes
one of them fails here, loudly, before it changes a run quietly. StableVecNorm overrides
``VecNormV2._norm``, BoundedRatioPPOLoss ``PPOLoss._log_weight``; HandHERReplayBuffer
(training/her.py) imports ``_resolve_cursor``, overrides ``HERReplayBuffer._storage_cache_key`` and
``_sample``, calls ``_get_episode_ends`` and reads the storage's ``_last_cursor`` and ``_is_full``;
GoalRelabel calls ``VecNormV2._stateful_norm``. pyproject bounds torchrl below the next minor release
for the same reason; raise the bound once these pass on it."""

import inspect

import torch
import torchrl
from tensordict import TensorDict
from torchrl.data import HERReplayBuffer, LazyTensorStorage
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


# --- what torchhand/training/her.py uses of TorchRL's HER buffer -------------------------------------

def _changed(what: str, how: str, user: str = "HandHERReplayBuffer") -> str:
    return (f"torchrl {torchrl.__version__}: {what} {how}; torchhand/training/her.py ({user}) relies on it "
            f"as torchrl 0.15 has it: adapt her.py, then the pin in pyproject.toml")


def _defined_on(owner: type, name: str) -> None:
    assert name in vars(owner), _changed(f"{owner.__name__}.{name}", "is gone (no longer defined on that class)")


def _resolve_cursor():
    from torchrl.data.replay_buffers import her as torchrl_her

    assert hasattr(torchrl_her, "_resolve_cursor"), _changed("torchrl.data.replay_buffers.her._resolve_cursor", "is gone")
    return torchrl_her._resolve_cursor


def _hand_her():
    """torchhand's buffer class; its module imports ``_resolve_cursor`` when it is imported."""
    _resolve_cursor()
    from torchhand.training.her import HandHERReplayBuffer

    return HandHERReplayBuffer


def _her_buffer(size=16, rows=None, her_ratio=0.5, batch_size=8):
    """A 1-D HER buffer holding one episode of ``rows`` steps (all ``size``), the stored goals (-1)
    told apart from the achieved ones (>= 0); a relabelled reward is 99."""
    rb = HERReplayBuffer(lambda td: torch.full_like(td["next", "reward"], 99.0), her_ratio=her_ratio, goal_key="goal",
                         achieved_goal_key=("next", "achieved"), storage=LazyTensorStorage(size), batch_size=batch_size)
    n = size if rows is None else rows
    done = torch.zeros(n, 1, dtype=torch.bool)
    done[-1] = True
    rb.extend(TensorDict({"goal": torch.full((n, 2), -1.0), "next": {
        "achieved": torch.arange(2.0 * n).reshape(n, 2), "reward": torch.zeros(n, 1), "done": done}}, [n]))
    return rb


def test_her_resolve_cursor_is_importable_and_reads_a_cursor_as_its_last_int():
    resolve = _resolve_cursor()
    assert _params(resolve) == ["cursor"], _changed("_resolve_cursor", f"takes {_params(resolve)}, not (cursor)")
    got = [resolve(c) for c in (None, torch.tensor([3, 4, 5]), range(2, 6), [1, 7], 7, torch.tensor([], dtype=torch.long))]
    assert got == [None, 5, 5, 7, 7, None], _changed("_resolve_cursor", f"reads cursors as {got}, not as their last int")


def test_her_storage_cache_key_is_the_method_handherreplaybuffer_overrides():
    hand_her = _hand_her()
    _defined_on(HERReplayBuffer, "_storage_cache_key")
    params = _params(HERReplayBuffer._storage_cache_key)
    assert params == ["self", "storage"], _changed("HERReplayBuffer._storage_cache_key", f"takes {params}, not (self, storage)")
    assert "_storage_cache_key" in vars(hand_her) and _params(hand_her._storage_cache_key) == params, (
        f"HandHERReplayBuffer._storage_cache_key takes {_params(hand_her._storage_cache_key)}; torchrl's takes {params}")
    # the boundaries are cached under that key: the override decides when they are rebuilt
    rb, seen = _her_buffer(), []
    original = rb._storage_cache_key
    rb._storage_cache_key = lambda storage: seen.append(storage) or original(storage)
    rb._get_episode_ends(rb._storage)
    assert seen == [rb._storage], _changed("HERReplayBuffer._get_episode_ends", "no longer keys its cache by _storage_cache_key(storage)")


def test_her_get_episode_ends_and_the_storage_attributes_the_key_reads():
    _defined_on(HERReplayBuffer, "_get_episode_ends")
    assert _params(HERReplayBuffer._get_episode_ends) == ["self", "storage"], _changed(
        "HERReplayBuffer._get_episode_ends", f"takes {_params(HERReplayBuffer._get_episode_ends)}, not (self, storage)")
    rb = _her_buffer(size=16)
    assert isinstance(rb._storage, LazyTensorStorage), _changed("ReplayBuffer._storage", "is not the buffer's storage")
    ends = rb._get_episode_ends(rb._storage)
    assert isinstance(ends, torch.Tensor) and ends.tolist() == [15], _changed("_get_episode_ends", f"returns {ends!r}, not the episode ends [15]")
    storage = rb._storage
    assert hasattr(storage, "_last_cursor"), _changed("LazyTensorStorage._last_cursor", "is gone")
    assert _resolve_cursor()(storage._last_cursor) == 15, _changed("LazyTensorStorage._last_cursor", f"is {storage._last_cursor!r} after writing rows 0-15")
    assert storage._is_full is True, _changed("LazyTensorStorage._is_full", "is not True when the storage is full")
    assert _her_buffer(size=32, rows=16)._storage._is_full is False, _changed("LazyTensorStorage._is_full", "is not False before the storage is full")


def test_her_sample_relabels_the_first_her_ratio_rows():
    """HandHERReplayBuffer._sample rebuilds the state of ``data[:int(n * her_ratio)]``: the rows the
    parent's ``_sample`` relabels, the rest as stored."""
    hand_her = _hand_her()
    _defined_on(HERReplayBuffer, "_sample")  # her.py's override calls it (super()._sample)
    params = _params(HERReplayBuffer._sample)
    assert params == ["self", "batch_size"], _changed("HERReplayBuffer._sample", f"takes {params}, not (self, batch_size)")
    assert "_sample" in vars(hand_her) and _params(hand_her._sample) == params, (
        f"HandHERReplayBuffer._sample takes {_params(hand_her._sample)}; torchrl's takes {params}")
    rb = _her_buffer(size=16, her_ratio=0.5, batch_size=8)
    out = rb._sample(8)
    assert isinstance(out, tuple) and len(out) == 2, _changed("HERReplayBuffer._sample", "no longer returns (data, info)")
    data, info = out
    assert "index" in info, _changed("HERReplayBuffer._sample", "no longer gives the sampled rows' index in info")
    relabelled = (data["next", "reward"] == 99.0).squeeze(-1)
    assert relabelled.tolist() == [True] * 4 + [False] * 4, _changed("HERReplayBuffer._sample", f"relabels rows {relabelled.tolist()}, not the first int(8 * her_ratio)")
    assert (data["goal"][:4] >= 0).all() and (data["goal"][4:] == -1).all()


def test_vecnorm_stateful_norm_is_the_method_her_calls():
    assert "_stateful_norm" in vars(VecNormV2), _changed("VecNormV2._stateful_norm", "is gone", "GoalRelabel.rebuild_state")
    assert _params(VecNormV2._stateful_norm) == ["self", "data"], _changed(
        "VecNormV2._stateful_norm", f"takes {_params(VecNormV2._stateful_norm)}, not (self, data)", "GoalRelabel.rebuild_state")
