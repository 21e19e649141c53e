"""The learner's speed: one SAC gradient step and one PPO batch update, torchhand against a plain
PyTorch yardstick of the same networks and batch, measured side by side in one run.

- ``plain``: the update written directly in PyTorch (CleanRL style): the thesis's networks (2 x 256,
  tanh actor with a tanh-Normal head, ReLU Q nets), SAC with two Q nets, their targets, a learned
  alpha and three Adam optimizers, batch 256; PPO with GAE over the batch, 10 epochs of 512-frame
  minibatches, clipped ratio, entropy and value terms, gradient clipping. Written only as the
  reference: nothing in torchhand uses it.
- ``torchhand``: ``SACAgent.update`` / ``PPOAgent.update`` (torchrl's ``SACLoss`` / ``ClipPPOLoss``),
  from the thesis's configs (``algo=sac`` / ``algo=ppo``) on lift/cube, with ``algo.compile=false``
  and ``true`` (``torch.compile`` of the loss step; CPU inductor needs a C++ compiler).

The two are timed in alternating rounds (ABAB...), each the median of its rounds, so a shared,
noisy machine slows both alike: compare the ratios, not the milliseconds across runs. TorchRL's own
``sota-implementations`` scripts are not part of its wheel, so they cannot be imported here (their
update was measured by hand at ~31 ms eager, ~23 ms compiled: README of this folder).

    python benchmarks/update_throughput.py [--rounds 7] [--sac-steps 50] [--threads 2]
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import time
from pathlib import Path

import torch
from torch import nn

from torchhand.atomic import write_json_atomic

OBS, ACT, HIDDEN = 245, 7, 256  # the thesis's state, the ad hoc synergies, its hidden layers


# --- plain PyTorch yardsticks ------------------------------------------------------------------------
def mlp(inp: int, out: int, act) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inp, HIDDEN), act(), nn.Linear(HIDDEN, HIDDEN), act(), nn.Linear(HIDDEN, out))


class PlainSAC:
    def __init__(self, batch: int = 256, gamma: float = 0.99, tau: float = 0.005, lr: float = 3e-4):
        self.actor = mlp(OBS, 2 * ACT, nn.Tanh)
        self.qs = nn.ModuleList([mlp(OBS + ACT, 1, nn.ReLU) for _ in range(2)])
        self.targets = nn.ModuleList([mlp(OBS + ACT, 1, nn.ReLU) for _ in range(2)])
        self.targets.load_state_dict(self.qs.state_dict())
        self.log_alpha = torch.zeros((), requires_grad=True)
        self.opt_actor = torch.optim.Adam(self.actor.parameters(), lr=lr, foreach=True)
        self.opt_q = torch.optim.Adam(self.qs.parameters(), lr=lr, foreach=True)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=lr, foreach=True)
        self.gamma, self.tau, self.target_entropy = gamma, tau, -float(ACT)
        # a replay buffer of the thesis's size, sampled uniformly at each step as CleanRL's does (the
        # torchhand side samples its buffer too)
        size = 10_000
        self.buffer = {
            "obs": torch.randn(size, OBS), "action": torch.rand(size, ACT) * 2 - 1, "reward": torch.randn(size, 1),
            "next_obs": torch.randn(size, OBS), "done": torch.zeros(size, 1),
        }
        self.batch_size = batch

    def _sample(self, obs):
        loc, raw_scale = self.actor(obs).chunk(2, -1)
        scale = nn.functional.softplus(raw_scale + 0.5413) + 1e-4  # torchrl's biased_softplus_1.0
        dist = torch.distributions.Normal(loc, scale)
        u = dist.rsample()
        a = torch.tanh(u)
        logp = (dist.log_prob(u) - 2 * (math.log(2) - u - nn.functional.softplus(-2 * u))).sum(-1, keepdim=True)
        return a, logp

    def step(self) -> None:
        idx = torch.randint(len(self.buffer["obs"]), (self.batch_size,))
        b = {k: v[idx] for k, v in self.buffer.items()}
        alpha = self.log_alpha.exp()
        with torch.no_grad():
            next_a, next_logp = self._sample(b["next_obs"])
            x = torch.cat([b["next_obs"], next_a], -1)
            target_q = torch.min(self.targets[0](x), self.targets[1](x)) - alpha * next_logp
            y = b["reward"] + self.gamma * (1 - b["done"]) * target_q
        x = torch.cat([b["obs"], b["action"]], -1)
        q_loss = sum(((q(x) - y) ** 2).mean() for q in self.qs)
        a, logp = self._sample(b["obs"])
        xa = torch.cat([b["obs"], a], -1)
        q_pi = torch.min(self.qs[0](xa), self.qs[1](xa))
        actor_loss = (alpha.detach() * logp - q_pi).mean()
        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        for opt in (self.opt_actor, self.opt_q, self.opt_alpha):
            opt.zero_grad()
        # each loss only reaches its own parameters' gradients that are stepped: Q grads from the
        # actor loss are dropped by zeroing them after, as the reference implementations do
        (actor_loss + alpha_loss).backward()
        for p in self.qs.parameters():
            p.grad = None
        q_loss.backward()
        for opt in (self.opt_actor, self.opt_q, self.opt_alpha):
            opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(list(self.targets.parameters()), list(self.qs.parameters()), self.tau)


class PlainPPO:
    def __init__(self, envs: int = 32, steps: int = 128, epochs: int = 10, minibatch: int = 512, lr: float = 3e-4):
        self.actor, self.critic = mlp(OBS, 2 * ACT, nn.Tanh), mlp(OBS, 1, nn.Tanh)
        self.params = [*self.actor.parameters(), *self.critic.parameters()]
        self.opt = torch.optim.Adam(self.params, lr=lr, eps=1e-5, foreach=True)
        self.epochs, self.minibatch = epochs, minibatch
        self.data = {
            "obs": torch.randn(steps, envs, OBS), "action": torch.rand(steps, envs, ACT) * 1.8 - 0.9,
            "reward": torch.randn(steps, envs), "done": torch.zeros(steps, envs), "next_obs": torch.randn(steps, envs, OBS),
        }
        with torch.no_grad():
            self.data["logp"] = self._logp(self.data["obs"], self.data["action"])[0]

    def _logp(self, obs, action):
        loc, raw_scale = self.actor(obs).chunk(2, -1)
        scale = nn.functional.softplus(raw_scale + 0.5413) + 1e-4
        u = torch.atanh(action.clamp(-0.999999, 0.999999))
        dist = torch.distributions.Normal(loc, scale)
        logp = (dist.log_prob(u) - 2 * (math.log(2) - u - nn.functional.softplus(-2 * u))).sum(-1)
        return logp, dist.entropy().sum(-1)

    def update(self, gamma: float = 0.99, lmbda: float = 0.95) -> None:
        d = self.data
        with torch.no_grad():  # GAE over the batch, a reverse loop over time vectorized over envs
            v, nv = self.critic(d["obs"]).squeeze(-1), self.critic(d["next_obs"]).squeeze(-1)
            delta = d["reward"] + gamma * (1 - d["done"]) * nv - v
            adv, last = torch.zeros_like(delta), torch.zeros_like(delta[0])
            for t in reversed(range(delta.shape[0])):
                last = delta[t] + gamma * lmbda * (1 - d["done"][t]) * last
                adv[t] = last
            ret = adv + v
        flat = {k: x.reshape(-1, *x.shape[2:]) for k, x in {**d, "adv": adv, "ret": ret}.items()}
        n = flat["obs"].shape[0]
        for _ in range(self.epochs):
            for idx in torch.randperm(n).split(self.minibatch):
                logp, ent = self._logp(flat["obs"][idx], flat["action"][idx])
                a = flat["adv"][idx]
                a = (a - a.mean()) / (a.std() + 1e-8)
                ratio = (logp - flat["logp"][idx]).exp()
                pg = -torch.min(ratio * a, ratio.clamp(0.8, 1.2) * a).mean()
                vf = ((self.critic(flat["obs"][idx]).squeeze(-1) - flat["ret"][idx]) ** 2).mean()
                loss = pg + 0.25 * vf - 0.1 * ent.mean()
                self.opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(self.params, 0.5)
                self.opt.step()


# --- torchhand's agents ------------------------------------------------------------------------------
def torchhand_agent(algo: str, compiled: bool):
    """The agent ``recipes.train`` builds for lift/cube with ``algo`` and a batch of real transitions."""
    from hydra import compose, initialize_config_dir

    from torchhand.conf import CONF_DIR
    from torchhand.training.agents import make_agent
    from torchhand.training.envs import env_from_cfg, policy_keys

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"algo={algo}", "task=lift", "object=cube", f"algo.compile={str(compiled).lower()}",
                                           "env.obs_norm=false"])
    env = env_from_cfg(cfg, seed=0)
    agent = make_agent(cfg, env, *policy_keys(cfg))
    steps = 128 if algo == "ppo" else 8  # PPO: 4,096 frames, the thesis's batch; SAC: 256 frames to sample from
    with torch.no_grad():
        batch = env.rollout(steps, agent.policy, break_when_any_done=False)
    env.close()
    return cfg, agent, batch


def time_sac_torchhand(agent, batch, steps: int) -> float:
    agent.cfg.utd_ratio = steps / batch.numel()  # exactly `steps` gradient steps in one update call
    agent.cfg.init_random_frames = 0
    start = time.perf_counter()
    agent.update(batch, progress=0.0)
    return (time.perf_counter() - start) / steps


def timed(fn, reps: int) -> float:
    start = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - start) / reps


def rounds(a, b, n: int) -> tuple[float, float]:
    """Median seconds of ``a()`` and of ``b()`` over ``n`` alternating rounds."""
    ta, tb = [], []
    for _ in range(n):
        ta.append(a())
        tb.append(b())
    return statistics.median(ta), statistics.median(tb)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--sac-steps", type=int, default=50, help="gradient steps per SAC round")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--no-compile", action="store_true", help="skip the algo.compile=true rows")
    parser.add_argument("--out", default="benchmarks/results/update_throughput.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rows = []
    variants = [False] if args.no_compile else [False, True]

    plain_sac = PlainSAC()
    for _ in range(5):
        plain_sac.step()  # warm-up
    for compiled in variants:
        _, agent, batch = torchhand_agent("sac", compiled)
        time_sac_torchhand(agent, batch, args.sac_steps)  # warm-up (and, compiled, the compilation)
        t_plain, t_ours = rounds(lambda: timed(plain_sac.step, args.sac_steps),
                                 lambda: time_sac_torchhand(agent, batch, args.sac_steps), args.rounds)
        rows.append({"algo": "sac", "what": "one gradient step (batch 256)", "compile": compiled,
                     "plain_ms": 1e3 * t_plain, "torchhand_ms": 1e3 * t_ours, "ratio": t_ours / t_plain})

    plain_ppo = PlainPPO()
    plain_ppo.update()
    for compiled in variants:
        _, agent, batch = torchhand_agent("ppo", compiled)
        agent.update(batch.clone(), progress=0.0)  # warm-up
        t_plain, t_ours = rounds(lambda: timed(plain_ppo.update, 1),
                                 lambda: timed(lambda: agent.update(batch.clone(), progress=0.0), 1), max(3, args.rounds // 2))
        rows.append({"algo": "ppo", "what": "one batch update (4096 frames, 10 epochs x 8 minibatches)", "compile": compiled,
                     "plain_ms": 1e3 * t_plain, "torchhand_ms": 1e3 * t_ours, "ratio": t_ours / t_plain})

    print(f"\n{'algo':5} {'compile':8} {'plain PyTorch':>14} {'torchhand':>11} {'ratio':>7}   what")
    for r in rows:
        print(f"{r['algo']:5} {str(r['compile']):8} {r['plain_ms']:11.1f} ms {r['torchhand_ms']:8.1f} ms {r['ratio']:6.2f}x   {r['what']}")
    import mujoco

    out = {
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": {"cpu_count": __import__("os").cpu_count(), "torch_threads": args.threads, "python": platform.python_version(),
                    "torch": torch.__version__, "mujoco": mujoco.__version__},
        "rounds": args.rounds, "sac_steps_per_round": args.sac_steps, "rows": rows,
    }
    write_json_atomic(Path(args.out), out)
    print(f"\nwritten {args.out}")


if __name__ == "__main__":
    main()
