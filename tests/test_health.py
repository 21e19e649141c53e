"""Training health: the scalars every run logs, the stop after non-finite updates that keeps the
last good checkpoint, and the base env's refusal of a non-finite action."""

import math

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from torchhand import make_base_env, make_env
from torchhand.testing import NaNReward
from torchhand.training import algo_config, env_settings, load_checkpoint, run_settings, train
from torchhand.training.health import HEALTH_SCALARS, TrainingDiverged, is_finite_state

from conftest import ALL_OBJECTS, ROOT

train_module = __import__("torchhand.training.train", fromlist=["env_from_cfg"])  # the module, not the function


def compose_cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_health_scalars_are_logged_every_batch(algo, tmp_path):
    extra = ["algo.init_random_frames=1024", "algo.utd_ratio=0.02"] if algo == "sac" else []
    cfg = compose_cfg(f"algo={algo}", "task=lift", "object=egg", "debug=smoke", "total_frames=3072", "eval_episodes=1",
                      f"run_dir={tmp_path}", "eval_every=1024", "eval_every_episodes=2", *extra)
    train(cfg)
    acc = EventAccumulator(str(tmp_path))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert set(HEALTH_SCALARS) <= tags, sorted(tags)
    updating = 2 if algo == "sac" else 3  # SAC's first batch is its warm-up
    for name in HEALTH_SCALARS:
        values = [e.value for e in acc.Scalars(name)]
        assert len(values) >= updating and all(math.isfinite(v) for v in values), name
    assert all(0 <= e.value <= 1 for e in acc.Scalars("train/action_saturation"))
    assert all(e.value > 0 for e in acc.Scalars("train/grad_norm"))
    # the intermediate evaluation: at the first batch past every 1024 frames, and at the end
    steps = [e.step for e in acc.Scalars("eval/metric")]
    assert len(steps) == 3 and steps[-1] == 3072 and all(s >= 1024 * (i + 1) for i, s in enumerate(steps)), steps
    assert all(0 <= e.value <= 1 for e in acc.Scalars("eval/metric"))  # lift: the share of steps off the palm


def test_non_finite_updates_stop_the_run_and_keep_the_last_good_checkpoint(tmp_path, monkeypatch):
    """The reward turns NaN after the first two batches: every update from then on is skipped
    (weights stay finite), max_skipped_updates=30 of them in a row stop the run with the message,
    and last.pt holds finite weights, the ones from before the NaN."""
    build = train_module.env_from_cfg

    def poisoned(cfg, **kwargs):
        env = build(cfg, **kwargs)
        env.append_transform(NaNReward(after=2 * 16))  # 2 batches of 512 frames on 32 hands = 32 steps
        return env

    monkeypatch.setattr(train_module, "env_from_cfg", poisoned)
    cfg = compose_cfg("task=lift", "object=egg", "debug=smoke", "total_frames=8192", "checkpoint_every=1024",
                      "algo.frames_per_batch=512", "max_skipped_updates=30", f"run_dir={tmp_path}", "logger=none")
    with pytest.raises(TrainingDiverged, match=r"(?s)last 30 updates had a non-finite.*last good checkpoint is .*last\.pt"
                                               r".*train/grad_norm.*loss/skipped_updates"):
        train(cfg)
    payload = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    # PPO smoke: 10 updates per 512-frame batch, so the third NaN batch (2560 frames) stops it;
    # the weights saved after the NaN began are the ones from before it (every update skipped)
    assert payload["meta"]["frames"] == 2048 and is_finite_state(payload["modules"])
    before = load_checkpoint(tmp_path / "checkpoints" / "frames_000001024.pt")["modules"]["actor"]
    assert all(torch.equal(v, payload["modules"]["actor"][k]) for k, v in before.items())
    assert not (tmp_path / "eval.json").exists()
    # a checkpoint with a non-finite weight is never written over a good one
    agent = train_module.make_agent(cfg, env := build(cfg, seed=0), *train_module.policy_keys(cfg))
    with torch.no_grad():
        next(agent.actor.parameters())[0, 0] = float("nan")
    with pytest.warns(UserWarning, match="non-finite weights"):
        assert train_module._checkpoint(run_settings(cfg), env_settings(cfg), algo_config(cfg.algo), train_module.Run(tmp_path),
                                        agent, env, 99_999) is None
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]["frames"] == 2048
    assert not (tmp_path / "checkpoints" / "frames_000099999.pt").exists()


def test_max_skipped_updates_zero_goes_on(tmp_path, monkeypatch):
    build = train_module.env_from_cfg
    monkeypatch.setattr(train_module, "env_from_cfg", lambda cfg, **kw: _with_nan(build(cfg, **kw)))
    cfg = compose_cfg("task=lift", "object=egg", "debug=smoke", "total_frames=2048", "algo.frames_per_batch=512",
                      "max_skipped_updates=0", f"run_dir={tmp_path}", "logger=none", "eval_episodes=1")
    out = train(cfg)
    assert out["frames"] == 2048


def _with_nan(env):
    env.append_transform(NaNReward(after=16))
    return env


@pytest.mark.parametrize("backend", ["native", "gym"])
def test_a_non_finite_action_is_refused_naming_the_hands(backend):
    env = make_env("lift", ALL_OBJECTS[0], backend=backend, num_envs=3 if backend == "native" else None, seed=0)
    td = env.reset()
    td["action"] = torch.zeros(env.action_spec.shape)
    if backend == "native":
        td["action"][1, 0] = float("nan")
        td["action"][2, 3] = float("nan")  # (an infinite policy action is clipped to the bound by DeltaActionClip)
        match = r"non-finite 'action' from hand\(s\) \[1, 2\] \(batch indices\) of 3"
    else:
        td["action"][0] = float("nan")
        match = r"non-finite 'action' from hand\(s\) \[0\]"
    with pytest.raises(ValueError, match=match):
        env.step(td)
    td["action"] = torch.zeros(env.action_spec.shape)  # and the env goes on with finite ones
    assert np.isfinite(env.step(td)["next", "state"].numpy()).all()
    base = make_base_env(ALL_OBJECTS[0], backend=backend, seed=0)  # the base env itself, an infinite target
    td = base.reset()
    td["action"] = torch.zeros(20)
    td["action"][5] = float("inf")
    with pytest.raises(ValueError, match=r"non-finite 'action' from hand\(s\) \[0\]"):
        base.step(td)


@pytest.mark.parametrize("backend", ["native", "gym"])
def test_the_refusal_says_whether_the_nan_came_in_with_the_observations(backend):
    """The rotate seed-1 stop: every hand's action NaN because one entry of the normalized state
    was. The message names that entry, so the observation path is looked at, not the weights."""
    env = make_env("lift", ALL_OBJECTS[0], backend=backend, num_envs=2 if backend == "native" else None, seed=0)
    td = env.reset()
    td["action"] = torch.full(env.action_spec.shape, float("nan"))
    with pytest.raises(ValueError, match="Its observations were finite: the policy itself produced it"):
        env.step(td.clone())
    td["state"][..., 197] = float("nan")
    hands = "[0, 1]" if backend == "native" else "[0]"
    with pytest.raises(ValueError, match=rf"its input was already non-finite: 'state' entries \[197\] in hand\(s\) \{hands[:-1]}\]"):
        env.step(td)


# --- the cause of the NaN: the PPO importance ratio overflows at saturated actions ---------------
def _saturated_batch(n=512, seed=0):
    """A policy whose pre-tanh mean sits far past the squashing limit (as a policy that pushes its
    actions into the bounds for long does), its sampled actions and their log-probabilities, then
    the same policy after a small update of that mean: the situation of a PPO minibatch."""
    from tensordict import TensorDict
    from torchrl.data import Bounded

    from torchhand.models import make_actor, make_value

    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(7,))
    actor, critic = make_actor("state", 8, spec), make_value("state", 8)
    last = actor.module[0].module[0][-1]  # the MLP's output layer: 7 locs, then 7 scale parameters
    with torch.no_grad():
        last.weight.mul_(0.01)
        last.bias[:7] = 12.0  # tanh(12) rounds to 1: every action at TorchRL's clamp, 1 - 1e-6
        last.bias[7:] = -1.0  # scale ~0.3
        batch = TensorDict({"state": torch.randn(n, 8)}, [n])
        actor(batch)
        batch["advantage"] = torch.randn(n, 1)
        batch["value_target"] = torch.randn(n, 1)
        last.bias[:7] = 10.0  # one update moved the mean by 2 (pre-tanh units)
    return actor, critic, batch


def test_saturated_actions_overflow_torchrls_ratio_and_the_bound_keeps_it_finite():
    from torchrl.objectives import ClipPPOLoss

    from torchhand.objectives import BoundedRatioPPOLoss

    actor, critic, batch = _saturated_batch()
    assert (batch["action"].abs() > 0.99).all() and torch.isfinite(batch["action_log_prob"]).all()
    # the log-ratio a PPO step sees: tens of nats per entry, well past float32's exp limit (88.7)
    dist = actor.get_dist(batch.clone())
    log_ratio = dist.log_prob(batch["action"]) - batch["action_log_prob"]
    assert log_ratio.abs().max() > 88.7

    kwargs = dict(clip_epsilon=0.2, entropy_coeff=0.0, critic_coeff=0.25, loss_critic_type="l2", normalize_advantage=True)
    plain = ClipPPOLoss(actor, critic, **kwargs)(batch.clone())
    assert not torch.isfinite(plain["loss_objective"]), plain["loss_objective"]  # what the rotate run hit

    loss = BoundedRatioPPOLoss(actor, critic, log_ratio_bound=20.0, **kwargs)
    out = loss(batch.clone())
    total = out["loss_objective"] + out["loss_critic"]
    assert torch.isfinite(total)
    total.backward()
    assert all(torch.isfinite(p.grad).all() for p in loss.parameters() if p.grad is not None)


def test_the_bound_changes_nothing_where_the_ratio_is_sane():
    from torchrl.objectives import ClipPPOLoss

    from torchhand.objectives import BoundedRatioPPOLoss

    actor, critic, batch = _saturated_batch()
    with torch.no_grad():  # an unsaturated policy, a small update
        last = actor.module[0].module[0][-1]
        last.bias[:7] = 0.0
        actor(batch)
        last.bias[:7] = 0.05
    kwargs = dict(clip_epsilon=0.2, entropy_coeff=0.1, critic_coeff=0.25, loss_critic_type="l2")
    a = ClipPPOLoss(actor, critic, **kwargs)(batch.clone())
    b = BoundedRatioPPOLoss(actor, critic, **kwargs)(batch.clone())
    for key in ("loss_objective", "loss_critic", "clip_fraction"):
        assert torch.equal(a[key], b[key]), key
    with pytest.raises(ValueError, match="log_ratio_bound=0"):
        BoundedRatioPPOLoss(actor, critic, log_ratio_bound=0, **kwargs)
