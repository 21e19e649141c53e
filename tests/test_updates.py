"""The agents' updates replayed by hand: how many optimizer steps a batch gives, and what each step
does to the weights, computed here step by step from the same loss and batch.

The learning tests (test_learning.py) see a broken update only if it stops learning altogether;
these see one that still learns, but not the way the config says: gradients that pile up across
minibatches (a dropped ``zero_grad``), fewer minibatches or epochs than configured, a learning rate
annealed on the wrong clock.
"""

import math
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from torchhand import make_env
from torchhand.models import CappedBatchRenorm1d
from torchhand.training.agents import make_agent

CONF = Path(__file__).resolve().parents[1] / "conf"
#: a difference of two float32 weights is exact only to their rounding: a few units in the last
#: place of the weight (float32's is 1.2e-7 of it), which is more than a clipped step's 1e-3
ULPS = 1e-6


def _cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("config", overrides=["task=stabilize", "run_dir=/tmp/unused", *overrides])


def _env(**kwargs):
    return make_env("stabilize", "cube", num_envs=8, max_steps=20, **kwargs)


def _batch(agent):
    """32 frames (8 hands x 4 steps) of the agent's policy, with the log-probabilities PPO's ratio needs."""
    with torch.no_grad():
        return _env(seed=0).rollout(4, agent.policy, break_when_any_done=False)


def _assert_same_steps(before, after, expected, names):
    """The agent's change of the weights ``names`` is the hand-written one, to a thousandth of its size."""
    moved = torch.cat([(after[k] - before[k]).flatten() for k in names])
    wanted = torch.cat([(expected[k] - before[k]).flatten() for k in names])
    assert (moved - wanted).norm() <= 1e-3 * wanted.norm(), (
        f"the update differs from the hand-written steps by {float((moved - wanted).norm() / wanted.norm()):.3g} of their size")
    return wanted


# Plain SGD on one minibatch that is the whole batch, no entropy sample (the loss is then a
# deterministic function of the weights), no effective gradient clipping: each optimizer step is
# exactly w <- w - lr * grad(loss(w)), which the test computes itself with torch.autograd.grad.
SGD = ["algo=ppo", "algo.compile=false", "algo.optimizer._target_=torch.optim.SGD", "~algo.optimizer.eps",
       "algo.optimizer.lr=0.05", "algo.loss.entropy_coeff=0.0",
       "+algo.loss.entropy_bonus=false", "algo.minibatch_size=32", "algo.anneal_lr=true"]


def _clipped(grads, max_norm):
    """torch.nn.utils.clip_grad_norm_'s rule, written out: every gradient scaled by one factor so
    that the norm of all of them together is at most ``max_norm``."""
    total = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads if g is not None]))
    scale = min(1.0, max_norm / (float(total) + 1e-6))
    return [None if g is None else g * scale for g in grads]


@pytest.mark.parametrize(("epochs", "max_grad_norm"), [(1, 1.0e9), (3, 1.0e9), (3, 0.01)])
def test_ppo_update_is_the_hand_written_sgd_steps(epochs, max_grad_norm):
    """``epochs`` steps of SGD at the annealed learning rate, each from a fresh gradient of the
    loss at the current weights (GAE computed once, before the first, with the critic as it was),
    clipped to ``max_grad_norm`` over the actor's and the critic's parameters together. A dropped
    ``zero_grad`` adds the earlier steps' gradients from the second step on; a schedule that
    anneals from the wrong point changes every step's size; clipping only the actor's gradients
    leaves the critic's steps at full size (the 0.01 case: every gradient here is larger)."""
    cfg = _cfg(*SGD, f"algo.epochs={epochs}", f"algo.max_grad_norm={max_grad_norm}")
    torch.manual_seed(0)
    agent = make_agent(cfg, _env(), "state")
    torch.manual_seed(0)
    ref = make_agent(cfg, _env(), "state")
    assert all(torch.equal(a, b) for a, b in zip(agent.loss.state_dict().values(), ref.loss.state_dict().values()))
    batch = _batch(agent)
    before = {k: v.clone() for k, v in agent.loss.state_dict().items()}

    progress = 0.25  # the learning rate annealed linearly to 0 at the end of training
    lr = 0.05 * (1.0 - progress)
    stats = agent.update(batch.clone(), progress=progress, frames=32)
    assert stats["lr"] == pytest.approx(lr)

    with torch.no_grad():
        ref_batch = batch.clone()
        ref.gae(ref_batch)
    flat = ref_batch.reshape(-1)
    params = [p for p in ref.loss.parameters() if p.requires_grad]
    for _ in range(epochs):
        out = ref.loss(flat)
        total = sum(v for k, v in out.items() if k.startswith("loss_"))
        grads = _clipped(torch.autograd.grad(total, params, allow_unused=True), max_grad_norm)
        with torch.no_grad():
            for p, g in zip(params, grads):
                if g is not None:
                    p -= lr * g

    after, expected = agent.loss.state_dict(), ref.loss.state_dict()
    keys = [k for k in after if after[k].is_floating_point()]
    # the agent's minibatch is the batch in a shuffled order: its mean differs only by rounding,
    # far below a thousandth of the steps (a dropped zero_grad or a missed clip: tens of percent)
    wanted = _assert_same_steps(before, after, expected, keys)
    assert wanted.norm() > 1e-4 * epochs  # the weights moved (lr * 0.01 per step when clipped)
    for k in keys:  # and parameter by parameter, so that a failure names the one that went wrong
        torch.testing.assert_close(after[k] - before[k], expected[k] - before[k], rtol=1e-3,
                                   atol=1e-3 * float(wanted.abs().max()) + ULPS * float(before[k].abs().max()), msg=lambda m, k=k: f"{k}: {m}")


@pytest.mark.parametrize(("minibatch", "epochs"), [(8, 3), (12, 2), (32, 1)])
def test_ppo_update_takes_epochs_times_minibatches_optimizer_steps(minibatch, epochs):
    """A batch gives ``epochs * ceil(frames / minibatch_size)`` optimizer steps (the thesis's 4096
    frames in 512-frame minibatches over 10 epochs: 80), every parameter of the actor and the
    critic stepped by each: Adam's per-parameter step count says how many times it moved (two
    batches here). The learning rate is ``lr * (1 - progress)`` at every batch."""
    cfg = _cfg("algo=ppo", "algo.compile=false", f"algo.minibatch_size={minibatch}", f"algo.epochs={epochs}")
    agent = make_agent(cfg, _env(), "state")
    batch = _batch(agent)
    lr0 = agent.optimizer.param_groups[0]["lr"]
    assert agent.update(batch.clone(), progress=0.25, frames=32)["lr"] == pytest.approx(0.75 * lr0)
    # the schedule is a function of the run's progress, not of the last batch's rate
    assert agent.update(batch, progress=0.5, frames=64)["lr"] == pytest.approx(0.5 * lr0)
    steps = 2 * epochs * math.ceil(32 / minibatch)
    for name, module in (("actor", agent.actor), ("critic", agent.critic)):
        counts = {int(agent.optimizer.state[p]["step"]) for p in module.parameters() if p.requires_grad}
        assert counts == {steps}, f"{name}: Adam stepped its parameters {counts} times, the schedule says {steps}"


SAC_SGD = ["algo.compile=false", "algo.optimizer._target_=torch.optim.SGD", "algo.optimizer.lr=0.05",
           "~algo.optimizer.foreach", "algo.init_random_frames=0", "algo.batch_size=16", "algo.buffer_size=64",
           "algo.utd_ratio=0.125"]
#: float32 rounding of a step that is 0 in exact arithmetic (lr 0.05 times a gradient of ~1e-6)
NOISE = 2e-7
#: what each off-policy algo's config needs besides SAC_SGD (CrossQ's Adam betas are not SGD's)
OFF_POLICY = {"sac": [], "tqc": [], "crossq": ["~algo.optimizer.betas"]}


def _normalized_away(agent) -> set[str]:
    """The Q network's biases whose gradient is 0 in exact arithmetic: each reaches a batch
    renormalization (directly, or through a linear layer) as a constant shift per feature, which
    the normalization's batch mean takes away."""
    layers, found = list(agent.qvalue.module), set()
    norm, linear = CappedBatchRenorm1d, torch.nn.Linear
    for i, layer in enumerate(layers[:-1]):
        rest = layers[i + 1:i + 3]
        if (isinstance(layer, linear) and isinstance(rest[0], norm)) or (
                isinstance(layer, norm) and len(rest) == 2 and isinstance(rest[0], linear) and isinstance(rest[1], norm)):
            found.add(f"qvalue_network_params.module.{i}.bias")
    return found


@pytest.mark.parametrize("algo", sorted(OFF_POLICY))
@pytest.mark.parametrize("max_grad_norm", [None, 0.01])
def test_off_policy_update_is_the_hand_written_sgd_steps(algo, max_grad_norm):
    """Each gradient step of SAC, TQC and CrossQ (32 frames x utd 0.125: 4) is one SGD step of the
    actor, the Q networks and log(alpha) together, from a fresh gradient of the torchrl loss's summed
    terms on that step's minibatch, clipped over all of them, then (SAC, TQC) the target Q
    networks' Polyak step ``target <- eps * target + (1 - eps) * q`` (``SoftUpdate(eps=0.995)``);
    CrossQ has no target, and its batch renormalization's running statistics move by the loss's
    own forward passes. The test records each step's minibatch and random state and redoes the
    steps by hand from the same initial weights: a dropped ``zero_grad``, an optimizer that never
    steps (alpha's, say), a target that never moves or moves at the wrong rate (or a CrossQ target
    update at all), a clip of only some gradients, all change the weights."""
    cfg = _cfg(f"algo={algo}", *SAC_SGD, *OFF_POLICY[algo], f"algo.max_grad_norm={'null' if max_grad_norm is None else max_grad_norm}")
    torch.manual_seed(0)
    agent = make_agent(cfg, _env(), "state")
    torch.manual_seed(0)
    ref = make_agent(cfg, _env(), "state")
    batch = _batch(agent)
    before = {k: v.clone() for k, v in agent.loss.state_dict().items()}

    seen = []  # (minibatch, random state before the loss) of every step
    sample, loss = agent.buffer.sample, agent._loss

    def recording_sample(*args, **kwargs):
        mb = sample(*args, **kwargs)
        seen.append([mb.clone(), None])
        return mb

    def recording_loss(mb):
        seen[-1][1] = torch.get_rng_state()
        return loss(mb)

    agent.buffer.sample, agent._loss = recording_sample, recording_loss
    agent.update(batch, progress=0.5, frames=32)
    assert len(seen) == 4

    lm = ref.loss
    params = [p for p in (*lm.actor_network_params.flatten_keys().values(), *lm.qvalue_network_params.flatten_keys().values(),
                          lm.log_alpha) if p.requires_grad]
    has_target = algo != "crossq"
    q = lm.qvalue_network_params.flatten_keys()
    target = lm.target_qvalue_network_params.flatten_keys() if has_target else None
    for mb, rng in seen:
        torch.set_rng_state(rng)  # the actions the loss samples for s_t and s_t+1
        out = lm(mb)
        total = sum(v for k, v in out.items() if k.startswith("loss_"))
        grads = torch.autograd.grad(total, params, allow_unused=True)
        if max_grad_norm is not None:
            grads = _clipped(grads, max_grad_norm)
        with torch.no_grad():
            for p, g in zip(params, grads):
                if g is not None:
                    p -= 0.05 * g
            for k in target.keys() if has_target else ():
                target[k].copy_(0.995 * target[k] + 0.005 * q[k])

    after, expected = agent.loss.state_dict(), ref.loss.state_dict()
    assert after.keys() == expected.keys()
    trained = [k for k in after if "network_params" in k or k == "log_alpha"]  # not the constants (alpha_init, ...)
    _assert_same_steps(before, after, expected, [k for k in trained if after[k].is_floating_point()])
    assert any("target_qvalue" in k for k in trained) == has_target and "log_alpha" in trained
    for k in after:
        step = expected[k] - before[k]
        if k not in trained:
            assert torch.equal(after[k], before[k]), k
            continue
        if not after[k].is_floating_point():  # CrossQ's count of normalized batches
            assert torch.equal(after[k], expected[k]) and (step > 0).all(), k
            continue
        assert step.abs().max() > 0 or k in _normalized_away(agent), f"{k} did not move in the hand-written steps"
        # + NOISE: a bias that a batch renormalization follows (CrossQ's) has a gradient of 0 in exact
        # arithmetic (the normalization takes its mean away): float32 rounding is all its step has
        torch.testing.assert_close(after[k] - before[k], step, rtol=1e-3, atol=1e-3 * float(step.abs().max()) + ULPS * float(before[k].abs().max()) + NOISE,
                                   msg=lambda m, k=k: f"{k}: {m}")


@pytest.mark.parametrize("num_envs, synergy, act_dim", [(1, "adhoc", 7), (8, "adhoc", 7), (32, "adhoc", 7),
                                                         (32, "full20", 20)])
@pytest.mark.parametrize("algo", sorted(OFF_POLICY))
def test_sac_target_entropy_is_one_hands_action_dimension(num_envs, synergy, act_dim, algo):
    """SAC's ``target_entropy="auto"`` is minus the action dimension of one hand, whatever the batch:
    torchrl takes the product of the spec's whole shape, which for ``[num_envs, k]`` is num_envs times
    too low (-224 for 32 hands of 7 synergies), and entropy tuning then drives alpha to zero."""
    kwargs = {} if num_envs == 1 else {"num_envs": num_envs}
    env = make_env("stabilize", "cube", synergy=synergy, max_steps=20, **kwargs)
    agent = make_agent(_cfg(f"algo={algo}", "algo.compile=false", "algo.buffer_size=64"), env, "state")
    assert float(agent.loss.target_entropy) == -act_dim
