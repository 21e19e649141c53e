"""algo.compile=true: torch.compile of the loss step gives the same losses and gradients as eager
on a fixed batch (inductor drawing its random numbers as eager does: ``fallback_random``)."""

import pytest
import torch
from hydra import compose, initialize_config_dir

from conftest import ROOT
from torchhand.training.agents import make_agent
from torchhand.training.envs import env_from_cfg, policy_keys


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


@pytest.mark.parametrize("algo", ["sac", pytest.param("ppo", marks=pytest.mark.slow)])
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
