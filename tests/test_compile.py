"""algo.compile=true: torch.compile of the loss step gives the same losses and gradients as eager
on a fixed batch (inductor drawing its random numbers as eager does: ``fallback_random``)."""

import dataclasses

import pytest
import torch
from hydra import compose, initialize_config_dir

from torchhand.training.agents import make_agent
from torchhand.training.envs import env_from_cfg, policy_keys

from conftest import ROOT


def agents(algo: str):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfgs = [compose("config", overrides=[f"algo={algo}", "task=lift", "object=egg", "env.obs_norm=false", "env.num_envs=8",
                                             f"algo.compile={c}"]) for c in ("false", "true")]
    env = env_from_cfg(cfgs[0], seed=0)
    torch.manual_seed(0)
    eager = make_agent(cfgs[0], env, *policy_keys(cfgs[0]))
    compiled = make_agent(cfgs[1], env, *policy_keys(cfgs[1]))
    for name, module in eager.modules().items():
        compiled.modules()[name].load_state_dict(module.state_dict())
    with torch.no_grad():
        batch = env.rollout(32, eager.policy, break_when_any_done=False).reshape(-1)
    if algo == "ppo":
        eager.gae(batch)
    env.close()
    return eager, compiled, batch


# slow (~70 s of compiling each): test_compiled_sac_update_steps_as_eager runs the compiled SAC
# loss and optimizers in the default run and compares the weights they move to eager's
@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_compiled_loss_equals_eager(algo):
    import torch._inductor.config as inductor

    with inductor.patch(fallback_random=True):
        _compare(*agents(algo))


def _compare(eager, compiled, batch):
    assert compiled._loss is not compiled.loss and eager._loss is eager.loss  # the switch does something
    results = []
    for agent in (eager, compiled):
        torch.manual_seed(1)
        out = agent._loss(batch.clone())
        terms = {k: v for k, v in out.items() if k.startswith("loss_")}
        sum(terms.values()).backward()
        grads = torch.cat([p.grad.flatten() for p in agent._params if p.grad is not None])
        results.append((terms, grads))
    (terms_e, grads_e), (terms_c, grads_c) = results
    assert terms_e.keys() == terms_c.keys() and len(terms_e) >= 2
    for k in terms_e:
        # float32, the same ops fused differently: agreement to ~1e-6 relative; 1e-4 leaves room
        torch.testing.assert_close(terms_c[k], terms_e[k], rtol=1e-4, atol=1e-5, msg=k)
    torch.testing.assert_close(grads_c, grads_e, rtol=1e-3, atol=1e-5)
    assert grads_e.abs().max() > 0


def test_a_failed_compile_says_how_to_turn_it_off(monkeypatch):
    import torch._dynamo.exc as dynamo_exc

    from torchhand.training.agents import _compiled

    def broken_compile(module):
        def forward(batch):
            raise dynamo_exc.TorchRuntimeError("InvalidCxxCompiler: No working C++ compiler found")
        return forward

    monkeypatch.setattr(torch, "compile", broken_compile)
    forward = _compiled(torch.nn.Identity(), True)
    with pytest.raises(RuntimeError, match="CPU compilation needs a C\\+\\+ compiler .*run with algo.compile=false"):
        forward(torch.zeros(1))
    assert _compiled(torch.nn.Identity(), False)(torch.ones(1)).item() == 1.0  # off: the module itself


def test_compiled_sac_update_steps_as_eager():
    """The whole SAC update with algo.compile=true (the loss and the three optimizers' step through
    torch.compile) moves the weights as eager does: 3 gradient steps on the same transitions."""
    import torch._inductor.config as inductor

    eager, compiled, batch = agents("sac")
    assert compiled._optimizers.compiled and not eager._optimizers.compiled
    before = {k: v.clone() for k, v in eager.loss.state_dict().items()}
    with inductor.patch(fallback_random=True):
        for agent in (eager, compiled):
            agent.cfg = dataclasses.replace(agent.cfg, init_random_frames=0, utd_ratio=3 / batch.numel())  # exactly 3 steps
            torch.manual_seed(2)
            agent.update(batch.clone(), progress=0.0)
    moved = 0
    for k, v in eager.loss.state_dict().items():
        # float32 Adam steps of ~lr = 3e-4 each from gradients equal to ~1e-6: 1e-5 absolute is tight
        torch.testing.assert_close(compiled.loss.state_dict()[k], v, rtol=1e-4, atol=1e-5, msg=k)
        moved += int(not torch.equal(v, before[k]))
    assert moved >= 6  # the actor, both Q nets and alpha stepped (the targets too)


def test_without_a_compiler_the_updates_run_eager_with_a_warning(monkeypatch):
    """algo.compile=true (SAC's default) on a machine without gcc/clang: a warning that says what
    to do, and the eager loss and optimizers (the same updates, slower), not a failure later."""
    import torchhand.training.agents as agents_module

    monkeypatch.setattr(agents_module, "_no_compiler", lambda: "no working C++ compiler was found (InvalidCxxCompiler)")
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["algo=sac", "task=lift", "object=egg", "env.num_envs=2"])
    assert cfg.algo.compile is True  # SAC compiles by default (benchmarks/README.md)
    env = env_from_cfg(cfg, seed=0)
    with pytest.warns(RuntimeWarning, match="no working C\\+\\+ compiler .*updates run eager.*algo.compile=false"):
        agent = make_agent(cfg, env, *policy_keys(cfg))
    assert agent._loss is agent.loss and not agent._optimizers.compiled
    monkeypatch.setattr(agents_module, "_no_compiler", lambda: None)
    compiled = make_agent(cfg, env, *policy_keys(cfg))
    assert compiled._loss is not compiled.loss and compiled._optimizers.compiled
    env.close()


def test_smoke_runs_do_not_compile():
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["algo=sac", "debug=smoke"])
    assert cfg.algo.compile is False
