"""PPO and SAC agents: TorchRL losses, value estimators and replay buffers, configured by Hydra.

No PPO or SAC math is written here: ``ClipPPOLoss`` + ``GAE`` and ``SACLoss`` + ``SoftUpdate`` come
from ``torchrl.objectives``; the agents only wire networks, optimizers and minibatching.
"""

from __future__ import annotations

import math

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.objectives import ValueEstimators

from torchhand.models import make_actor, make_qvalue, make_value
from torchhand.training.health import UpdateGuard


def _loss_terms(loss_td: TensorDictBase) -> dict[str, torch.Tensor]:
    return {k: v for k, v in loss_td.items() if k.startswith("loss_")}


def _health(sums: dict[str, float], out: TensorDictBase, grad_norm: torch.Tensor) -> None:
    """Accumulate the update's health scalars (``health/<name>``, logged as ``train/<name>``): the
    gradient norm before clipping, and the policy entropy where the loss reports it (both TorchRL
    losses do; not ``loss_entropy``, the weighted bonus, which stays a loss term)."""
    sums["health/grad_norm"] = sums.get("health/grad_norm", 0.0) + grad_norm.item()
    if "entropy" in out.keys():
        sums["health/entropy"] = sums.get("health/entropy", 0.0) + out.get("entropy").mean().item()


def _averaged(sums: dict[str, float], n: int) -> dict[str, float]:
    return {k.removeprefix("loss_"): v / max(1, n) for k, v in sums.items()}


class PPOAgent:
    """ClipPPOLoss with GAE advantages, several epochs of shuffled minibatches per batch."""

    def __init__(self, cfg: DictConfig, action_spec, obs_key: str, obs_dim: int, critic_key: str, critic_dim: int):
        self.cfg = cfg
        self.actor = make_actor(obs_key, obs_dim, action_spec, cfg.hidden_sizes)
        self.critic = make_value(critic_key, critic_dim, cfg.hidden_sizes)
        self.loss = instantiate(cfg.loss)(actor_network=self.actor, critic_network=self.critic)
        self.gae = instantiate(cfg.gae)(value_network=self.critic)
        self.optimizer = instantiate(cfg.optimizer)(self.loss.parameters())
        self.lr = self.optimizer.param_groups[0]["lr"]
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(cfg.frames_per_batch),
            sampler=SamplerWithoutReplacement(),
            batch_size=cfg.minibatch_size,
        )
        self.guard = UpdateGuard()

    @property
    def policy(self):
        return self.actor

    def modules(self) -> dict[str, torch.nn.Module]:
        return {"actor": self.actor, "critic": self.critic}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"optimizer": self.optimizer}

    def update(self, batch: TensorDictBase, progress: float, frames: int | None = None) -> dict[str, float]:
        with torch.no_grad():
            self.gae(batch)
        self.buffer.empty()
        self.buffer.extend(batch.reshape(-1))
        if self.cfg.anneal_lr:
            for group in self.optimizer.param_groups:
                group["lr"] = self.lr * max(1.0 - progress, 0.0)
        n_minibatches = max(1, math.ceil(batch.numel() / self.cfg.minibatch_size))
        sums: dict[str, float] = {}
        skipped = 0
        for _ in range(self.cfg.epochs):
            for _ in range(n_minibatches):
                out = self.loss(self.buffer.sample())
                terms = _loss_terms(out)
                total = sum(terms.values())
                self.optimizer.zero_grad()
                total.backward()
                norm = torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.cfg.max_grad_norm)  # before clipping
                if not self.guard.step(norm, self.optimizer):
                    skipped += 1
                    continue
                for k, v in terms.items():
                    sums[k] = sums.get(k, 0.0) + v.item()
                _health(sums, out, norm)
        stats = _averaged(sums, self.cfg.epochs * n_minibatches - skipped)
        stats["health/value_mean"] = batch.get("state_value").mean().item()  # the critic's V(s_t), written by GAE
        stats["lr"] = self.optimizer.param_groups[0]["lr"]
        stats["skipped_updates"] = float(skipped)
        return stats


class SACAgent:
    """SACLoss with twin Q networks, SoftUpdate targets and a uniform replay buffer."""

    def __init__(self, cfg: DictConfig, action_spec, obs_key: str, obs_dim: int, critic_key: str, critic_dim: int):
        self.cfg = cfg
        act_dim = action_spec.shape[-1]
        self.actor = make_actor(obs_key, obs_dim, action_spec, cfg.hidden_sizes)
        self.qvalue = make_qvalue(critic_key, critic_dim, act_dim, cfg.hidden_sizes)
        self.loss = instantiate(cfg.loss)(actor_network=self.actor, qvalue_network=self.qvalue, action_spec=action_spec)
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
        self.target_update = instantiate(cfg.target_update)(self.loss)
        make_opt = instantiate(cfg.optimizer)
        self.optimizer_actor = make_opt(list(self.loss.actor_network_params.flatten_keys().values()))
        self.optimizer_critic = make_opt(list(self.loss.qvalue_network_params.flatten_keys().values()))
        self.optimizer_alpha = make_opt([self.loss.log_alpha])
        self.buffer = ReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size), batch_size=cfg.batch_size)
        self.guard = UpdateGuard()

    @property
    def policy(self):
        return self.actor

    def modules(self) -> dict[str, torch.nn.Module]:
        # The loss module holds the Q networks, their targets and log(alpha).
        return {"actor": self.actor, "loss": self.loss}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.optimizer_actor, "critic": self.optimizer_critic, "alpha": self.optimizer_alpha}

    def update(self, batch: TensorDictBase, progress: float, frames: int | None = None) -> dict[str, float]:
        """One batch: store it, then ``utd_ratio`` gradient steps per frame once the warm-up is over.

        ``frames`` (collected so far, this batch included) ends the warm-up at ``init_random_frames``.
        The count, not the buffer's length, decides: the buffer can be smaller than the warm-up
        (the thesis's 10,000 against the reference's 25,600), and a resumed run must not wait again.
        """
        self.buffer.extend(batch.reshape(-1))
        seen = len(self.buffer) if frames is None else frames
        if seen < self.cfg.init_random_frames or len(self.buffer) < self.cfg.batch_size:
            return {}
        n = max(1, int(batch.numel() * self.cfg.utd_ratio))
        sums: dict[str, float] = {}
        skipped = 0
        optimizers = list(self.optimizers().values())
        for _ in range(n):
            out = self.loss(self.buffer.sample())
            terms = _loss_terms(out)
            total = sum(terms.values())  # SACLoss detaches across terms: one backward trains all three
            for opt in optimizers:
                opt.zero_grad()
            total.backward()
            norm = torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.cfg.max_grad_norm or float("inf"))
            if not self.guard.step(norm, *optimizers):
                skipped += 1
                continue
            self.target_update.step()
            for k, v in terms.items():
                sums[k] = sums.get(k, 0.0) + v.item()
            _health(sums, out, norm)
            # the actor loss is mean(alpha * log pi - min Q) and entropy = -mean(log pi) on the same
            # sample, so the mean of min Q over the batch's policy actions comes for free
            q = -(out.get("loss_actor") + out.get("alpha") * out.get("entropy"))
            sums["health/value_mean"] = sums.get("health/value_mean", 0.0) + q.mean().item()
        stats = _averaged(sums, n - skipped)
        stats["alpha"] = self.loss.log_alpha.exp().item()
        stats["skipped_updates"] = float(skipped)
        return stats


AGENTS = {"ppo": PPOAgent, "sac": SACAgent}


def agent_kind(algo: DictConfig) -> str:
    """Which agent an algo config trains: its ``agent`` key (``algo=ppo_tuned`` is a PPO agent with
    other hyperparameters), else its ``name``; a clear error for neither."""
    kind = algo.get("agent", algo.name)
    if kind not in AGENTS:
        raise ValueError(f"unknown algo {algo.name!r}; choose one of: {', '.join(map(repr, AGENTS))} (or a config "
                         f"in conf/algo/ whose agent: is one of them)")
    return kind


def make_agent(cfg: DictConfig, env, obs_key: str, critic_key: str | None = None):
    """The agent ``cfg.algo`` names for ``env``'s action; the actor reads ``obs_key``, the critic
    ``critic_key`` (default: the same)."""
    kind = agent_kind(cfg.algo)
    critic_key = critic_key or obs_key
    dims = [int(env.observation_spec[k].shape[-1]) for k in (obs_key, critic_key)]
    return AGENTS[kind](cfg.algo, env.action_spec, obs_key, dims[0], critic_key, dims[1])
