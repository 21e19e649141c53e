"""PPO, SAC, TQC and CrossQ agents: TorchRL losses, value estimators and replay buffers.

No PPO or SAC math is written here: ``ClipPPOLoss`` + ``GAE``, ``SACLoss``, ``TQCLoss`` and
``CrossQLoss`` (+ ``SoftUpdate`` where the loss has target networks) come from
``torchrl.objectives``; the agents only wire networks, optimizers and minibatching. The three
off-policy agents are one class (:class:`SACAgent`) configured by ``conf/algo/<name>.yaml``: the
loss's ``_target_``, the critic's shape (``critic.out_features``, ``critic.batch_renorm``) and the
target update (null: none); another torchrl actor-critic loss of the SAC family is one config file
and, for its own checks, one small subclass (docs/algorithms.md).

The agents take typed settings (:mod:`torchhand.training.algo_config`: ``PPOConfig``,
``SACConfig``, ...), built in Python without Hydra or from a composed ``algo`` group.

Examples:
    >>> from torchhand import make_env
    >>> env = make_env("lift", "egg", num_envs=2)
    >>> agent = make_agent(PPOConfig(epochs=2, frames_per_batch=64, minibatch_size=32), env, "state")
    >>> type(agent).__name__, agent.cfg.epochs
    ('PPOAgent', 2)
"""

from __future__ import annotations

import math
import warnings

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.objectives import ValueEstimators

from torchhand import keys
from torchhand.errors import UserError
from torchhand.models import make_actor, make_qvalue, make_value
from torchhand.training.algo_config import (  # agent_kind and the configs: re-exported
    AlgoConfig,
    CrossQConfig,
    PPOConfig,
    SACConfig,
    TQCConfig,
    agent_kind,
    algo_config,
    loss_option,
)
from torchhand.training.health import UpdateGuard
from torchhand.training.her import GoalRelabel, HandHERReplayBuffer, her_buffer_size


def _loss_terms(loss_td: TensorDictBase) -> dict[str, torch.Tensor]:
    return {k: v for k, v in loss_td.items() if k.startswith("loss_")}


class _Stats:
    """Per-step scalars kept as detached tensors and turned into Python floats once per update:
    an ``.item()`` per term and step was a measurable share of a SAC step (benchmarks/update_throughput.py).
    Averages are taken in float64, as the float sums they replace."""

    def __init__(self):
        self.values: dict[str, list[torch.Tensor]] = {}

    def add(self, name: str, value: torch.Tensor) -> None:
        self.values.setdefault(name, []).append(value.detach().reshape(()))

    def add_step(self, terms: dict[str, torch.Tensor], out: TensorDictBase, grad_norm: torch.Tensor) -> None:
        """The loss terms and the update's health scalars (``health/<name>``, logged as
        ``train/<name>``): the gradient norm before clipping, and the policy entropy where the loss
        reports it (both TorchRL losses do; not ``loss_entropy``, the weighted bonus, a loss term)."""
        for k, v in terms.items():
            self.add(k, v)
        self.add("health/grad_norm", grad_norm)
        if "entropy" in out.keys():
            self.add("health/entropy", out.get("entropy").mean())

    def averaged(self) -> dict[str, float]:
        return {k.removeprefix("loss_"): float(torch.stack(v).double().mean()) for k, v in self.values.items()}


def _unique(*groups) -> list[torch.nn.Parameter]:
    """The parameters of every group, each once (a shared encoder is in the actor, the critic and
    the representation loss: an optimizer given it twice steps it twice)."""
    seen, out = set(), []
    for group in groups:
        for p in group:
            if id(p) not in seen and p.requires_grad:
                seen.add(id(p))
                out.append(p)
    return out


def _set_lrs(optimizer: torch.optim.Optimizer, base: list[float], representation, frames: int | None,
             factor: float = 1.0) -> None:
    """Every parameter group's rate at ``factor`` (an annealing's) times its rate from the config
    (``base``, read when the optimizer was built: a resumed run's config wins over the saved
    rates), the encoder's group (:meth:`~torchhand.training.representation.Representation.param_groups`:
    the last one) also at its warm-up's factor for ``frames``."""
    own = representation is not None and representation.own_lr
    for i, (group, lr) in enumerate(zip(optimizer.param_groups, base)):
        group["lr"] = lr * factor * (representation.lr_scale(frames) if own and i == len(base) - 1 else 1.0)


def _replay_keys(loss, aux, *extra) -> list:
    """What the losses read of a transition, the only keys a replay buffer stores: a collector
    batch holds ~50 leaves (every observation, info and reward term, at t and t+1), the SAC loss
    reads 6, and each minibatch sample indexes every stored leaf (and a large buffer keeps each)."""
    names = [*loss.in_keys, *extra, *(() if aux is None else aux.in_keys)]
    return list(dict.fromkeys(names))


def _after_step(aux) -> None:
    """After an optimizer step: the self-predictive loss moves its target encoder."""
    if aux is not None and hasattr(aux, "update_target"):
        aux.update_target()


def _no_compiler() -> str | None:
    """Why CPU inductor cannot build here, or None. Inductor's own compiler search (``CXX``, then
    c++ / g++ / clang++), a private helper: any failure of it counts as "no compiler"."""
    try:
        from torch._inductor.cpp_builder import get_cpp_compiler

        get_cpp_compiler()
    except Exception as err:  # InvalidCxxCompiler, or the helper moved
        return f"no working C++ compiler was found ({type(err).__name__})"
    return None


def compile_wanted(algo: AlgoConfig) -> bool:
    """``algo.compile``, unless torch.compile cannot build on this machine: then the updates run
    eager (the same losses, only slower) and a warning says how to get the compiled ones."""
    if not bool(algo.compile):
        return False
    reason = _no_compiler()
    if reason is not None:
        warnings.warn(f"algo.compile=true but {reason}: the updates run eager (the same losses, slower). Install gcc or "
                      "clang (or set CXX) to compile them, or set algo.compile=false to silence this.", RuntimeWarning,
                      stacklevel=3)
        return False
    return True


def _compiled(loss: torch.nn.Module, enabled: bool):
    """The loss module's forward, through ``torch.compile`` where ``enabled`` (:func:`compile_wanted`:
    the loss stays torchrl's; what compiles is its graph, backward included through AOTAutograd). A
    compile that fails all the same (an unsupported op, a broken toolchain) says how to turn it off."""
    if not enabled:
        return loss
    return _with_compile_message(torch.compile(loss))


def _with_compile_message(compiled):
    def forward(*args):
        try:
            return compiled(*args)
        except Exception as err:  # dynamo's and inductor's errors (no compiler, unsupported op) are long
            if type(err).__module__.startswith(("torch._dynamo", "torch._inductor")):
                raise RuntimeError(
                    f"algo.compile=true but torch.compile failed ({type(err).__name__}: {str(err).splitlines()[0]}). "
                    "CPU compilation needs a C++ compiler (gcc or clang); run with algo.compile=false"
                ) from err
            raise

    return forward


class _Optimizers:
    """Several optimizers stepped as one (what :class:`UpdateGuard` steps), their ``step`` through
    ``torch.compile`` where ``compiled``: inductor fuses the foreach Adam kernels of all of them
    into a few loops (benchmarks/update_throughput.py). Only for a constant learning rate: dynamo
    bakes a float lr into the graph, so an annealed one would recompile at every change."""

    def __init__(self, optimizers, compiled: bool = False):
        self.optimizers = list(optimizers)
        self.compiled = compiled
        self._step = _with_compile_message(torch.compile(self._step_all)) if compiled else self._step_all

    def _step_all(self) -> None:
        for opt in self.optimizers:
            opt.step()

    def step(self) -> None:
        self._step()

    def zero_grad(self) -> None:
        for opt in self.optimizers:
            opt.zero_grad()


class PPOAgent:
    """ClipPPOLoss with GAE advantages, several epochs of shuffled minibatches per batch."""

    #: its buffer holds one batch and is emptied before the next: a checkpoint needs none of it
    keeps_replay = False
    #: the critic can run the actor's trainable encoder (fm.critic's default with a shared encoder)
    critic_shares_encoder = True

    def __init__(self, cfg: PPOConfig | DictConfig, action_spec, obs_key: str, obs_dim: int, critic_key: str,
                 critic_dim: int, representation=None):
        self.cfg = cfg = algo_config(cfg)
        rep = representation
        prefix = rep.prefix if rep is not None else ()
        self.actor = make_actor(obs_key, obs_dim, action_spec, cfg.hidden_sizes, prefix=prefix)
        self.critic = make_value(critic_key, critic_dim, cfg.hidden_sizes,
                                 prefix=prefix if rep is not None and rep.shared_with_critic else ())
        self.loss = cfg.loss(actor_network=self.actor, critic_network=self.critic)
        self.gae = cfg.gae(value_network=self.critic)
        self.representation, self.aux = rep, None if rep is None else rep.aux
        params = _unique(self.loss.parameters(), () if self.aux is None else self.aux.parameters())
        self.optimizer = cfg.optimizer(params if rep is None else rep.param_groups(params))
        self._base_lrs = [group["lr"] for group in self.optimizer.param_groups]
        # cached: walking the module tree for clip_grad_norm_ at every minibatch costs
        self._params = [p for group in self.optimizer.param_groups for p in group["params"]]
        self._loss = _compiled(self.loss, compile_wanted(cfg))
        self.lr = self.optimizer.param_groups[0]["lr"]
        tk = self.loss.tensor_keys  # and what GAE wrote for it: advantages, targets, V(s_t) for value clipping
        self._keys = _replay_keys(self.loss, self.aux, tk.advantage, tk.value_target, tk.value)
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
        return {"actor": self.actor, "critic": self.critic, **({} if self.aux is None else {"representation": self.aux})}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"optimizer": self.optimizer}

    def update(self, batch: TensorDictBase, progress: float, frames: int | None = None) -> dict[str, float]:
        with torch.no_grad():
            self.gae(batch)
        self.buffer.empty()
        self.buffer.extend(batch.select(*self._keys).reshape(-1))
        if self.cfg.anneal_lr or (self.representation is not None and self.representation.own_lr):
            _set_lrs(self.optimizer, self._base_lrs, self.representation, frames,
                     max(1.0 - progress, 0.0) if self.cfg.anneal_lr else 1.0)
        n_minibatches = max(1, math.ceil(batch.numel() / self.cfg.minibatch_size))
        sums = _Stats()
        skipped = 0
        for _ in range(self.cfg.epochs):
            for _ in range(n_minibatches):
                minibatch = self.buffer.sample()
                out = self._loss(minibatch)
                terms = _loss_terms(out)
                if self.aux is not None:  # the representation's own loss, on the same transitions
                    aux_out = self.aux(minibatch)
                    terms.update(_loss_terms(aux_out))
                total = sum(terms.values())
                self.optimizer.zero_grad()
                total.backward()
                norm = torch.nn.utils.clip_grad_norm_(self._params, self.cfg.max_grad_norm, foreach=True)  # before clipping
                if not self.guard.step(norm, self.optimizer):
                    skipped += 1
                    continue
                _after_step(self.aux)
                sums.add_step(terms, out, norm)
        stats = sums.averaged()
        stats["health/value_mean"] = batch.get("state_value").mean().item()  # the critic's V(s_t), written by GAE
        stats["lr"] = self.optimizer.param_groups[0]["lr"]
        stats["skipped_updates"] = float(skipped)
        return stats


def hand_action_spec(action_spec):
    """The action spec of one hand: a batched env's spec is ``[num_envs, k]``, the losses want ``[k]``.

    Examples:
        >>> from torchrl.data import Bounded
        >>> hand_action_spec(Bounded(-1.0, 1.0, shape=(32, 7))).shape
        torch.Size([7])
        >>> hand_action_spec(Bounded(-1.0, 1.0, shape=(7,))).shape
        torch.Size([7])
    """
    return action_spec[(0,) * (len(action_spec.shape) - 1)]


class SACAgent:
    """SACLoss with twin Q networks, SoftUpdate targets and a uniform replay buffer.

    The loss is ``algo.loss`` (any torchrl loss taking ``actor_network``, ``qvalue_network`` and
    ``action_spec`` and exposing ``log_alpha``: SAC, TQC, CrossQ); the Q network's outputs and
    normalization come from ``algo.critic``; ``algo.target_update: null`` for a loss without
    target networks.
    """

    #: a resume must refill the buffer (:meth:`replay_state`, ``checkpoints/replay.pt``)
    keeps_replay = True
    #: the loss runs its Q networks as one vmapped ensemble with target copies: no shared encoder
    critic_shares_encoder = False

    def __init__(self, cfg: SACConfig | DictConfig, action_spec, obs_key: str, obs_dim: int, critic_key: str,
                 critic_dim: int, representation=None, relabel: GoalRelabel | None = None):
        self.cfg = cfg = algo_config(cfg)
        act_dim = action_spec.shape[-1]
        rep = representation
        if rep is not None and rep.shared_with_critic:
            # SACLoss runs its twin Q networks as one vmapped module with their own target copies:
            # an encoder inside them would be two encoders and two targets, not the actor's.
            raise ValueError(f"fm.mode={rep.mode} with algo=sac trains the encoder in the actor only: set fm.critic=state "
                             f"(the Q networks read the state), or use a PPO algo to share it with the critic")
        self.actor = make_actor(obs_key, obs_dim, action_spec, cfg.hidden_sizes, prefix=rep.prefix if rep is not None else ())
        self.representation, self.aux = rep, None if rep is None else rep.aux
        self.qvalue = make_qvalue(critic_key, critic_dim, act_dim, cfg.hidden_sizes,
                                  out_features=int(cfg.critic.out_features), batch_renorm=cfg.critic.batch_renorm)
        # one hand's spec: torchrl's target_entropy="auto" is -prod(action_spec.shape), which for a
        # batched env's [num_envs, k] spec counts the hands too (-224 for 32 hands of 7 synergies)
        self.loss = cfg.loss(actor_network=self.actor, qvalue_network=self.qvalue, action_spec=hand_action_spec(action_spec))
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
        self.target_update = cfg.target_update(self.loss) if cfg.target_update is not None else None
        make_opt = cfg.optimizer
        actor_params = _unique(self.loss.actor_network_params.flatten_keys().values(), () if self.aux is None else self.aux.parameters())
        self.optimizer_actor = make_opt(actor_params if rep is None else rep.param_groups(actor_params))
        self._actor_lrs = [group["lr"] for group in self.optimizer_actor.param_groups]
        self.optimizer_critic = make_opt(list(self.loss.qvalue_network_params.flatten_keys().values()))
        self.optimizer_alpha = make_opt([self.loss.log_alpha])
        compiled = compile_wanted(cfg)
        self._optimizers = _Optimizers([self.optimizer_actor, self.optimizer_critic, self.optimizer_alpha],
                                       compiled=compiled)  # SAC's lr is constant
        # cached: walking the module tree for clip_grad_norm_ at every step costs
        self._params = [p for opt in self._optimizers.optimizers for group in opt.param_groups for p in group["params"]]
        self._loss = _compiled(self.loss, compiled)
        # SACLoss.in_keys lists the actor's inputs, not the Q networks': with a trainable encoder the
        # actor reads the layout's observations while the Q networks read the state, at t and t+1
        q_obs = [k for k in self.qvalue.in_keys if k != self.loss.tensor_keys.action]
        self._keys = _replay_keys(self.loss, self.aux, *q_obs, *(("next", k) if isinstance(k, str) else ("next", *k) for k in q_obs))
        self.relabel = relabel
        if relabel is None:
            self.buffer = ReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size), batch_size=cfg.batch_size)
        else:  # hindsight relabelling (training/her.py): the goal, its reward terms and boundaries are kept too
            self._keys = list(dict.fromkeys([*self._keys, *relabel.stored_keys()]))
            self.buffer = HandHERReplayBuffer(relabel, size=her_buffer_size(cfg.buffer_size, cfg.frames_per_batch),
                                              batch_size=cfg.batch_size, strategy=cfg.her, her_ratio=cfg.her_ratio)
        self.guard = UpdateGuard()

    @property
    def policy(self):
        return self.actor

    def modules(self) -> dict[str, torch.nn.Module]:
        # The loss module holds the Q networks, their targets and log(alpha).
        return {"actor": self.actor, "loss": self.loss, **({} if self.aux is None else {"representation": self.aux})}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.optimizer_actor, "critic": self.optimizer_critic, "alpha": self.optimizer_alpha}

    def replay_state(self) -> dict:
        """The replay buffer's contents and write cursor (TorchRL's ``state_dict``: tensors and
        numbers, readable with ``weights_only=True``). Without it a resumed run restarts on an empty
        buffer and trains on a handful of fresh transitions until it fills again."""
        return self.buffer.state_dict()

    def load_replay_state(self, state: dict) -> None:
        self.buffer.load_state_dict(state)

    def update(self, batch: TensorDictBase, progress: float, frames: int | None = None) -> dict[str, float]:
        """One batch: store it, then ``utd_ratio`` gradient steps per frame once the warm-up is over.

        ``frames`` (collected so far, this batch included) ends the warm-up at ``init_random_frames``.
        The count, not the buffer's length, decides: the buffer can be smaller than the warm-up
        (the thesis's 10,000 against the reference's 25,600), and a resumed run must not wait again.
        """
        if self.relabel is not None:
            self.relabel.mark(batch)  # before flattening: where each hand's row ends, and today's goal-term weights
        self.buffer.extend(batch.select(*self._keys).reshape(-1))
        seen = len(self.buffer) if frames is None else frames
        if seen < self.cfg.init_random_frames or len(self.buffer) < self.cfg.batch_size:
            return {}
        n = max(1, int(batch.numel() * self.cfg.utd_ratio))
        if self.representation is not None and self.representation.own_lr:  # SAC's rates are constant but for this
            _set_lrs(self.optimizer_actor, self._actor_lrs, self.representation, frames)
        sums = _Stats()
        skipped = 0
        for _ in range(n):
            minibatch = self.buffer.sample()
            out = self._loss(minibatch)
            terms = _loss_terms(out)
            if self.aux is not None:  # the representation's own loss, on the same transitions
                terms.update(_loss_terms(self.aux(minibatch)))
            total = sum(terms.values())  # SACLoss detaches across terms: one backward trains all three
            self._optimizers.zero_grad()
            total.backward()
            norm = torch.nn.utils.clip_grad_norm_(self._params, self.cfg.max_grad_norm or float("inf"), foreach=True)
            if not self.guard.step(norm, self._optimizers):
                skipped += 1
                continue
            if self.target_update is not None:
                self.target_update.step()
            _after_step(self.aux)
            sums.add_step(terms, out, norm)
            # the actor loss is mean(alpha * log pi - min Q) and entropy = -mean(log pi) on the same
            # sample, so the mean of min Q over the batch's policy actions comes for free
            sums.add("health/value_mean", -(out.get("loss_actor") + out.get("alpha") * out.get("entropy")).mean())
        stats = sums.averaged()
        stats["alpha"] = self.loss.log_alpha.exp().item()
        stats["skipped_updates"] = float(skipped)
        return stats


class TQCAgent(SACAgent):
    """TQCLoss (Kuznetsov et al. 2020): SAC whose critics each give ``critic.out_features``
    quantiles of the return; the target drops the top ``top_quantiles_to_drop_per_net`` per network
    of the pooled atoms, which controls the overestimation that SAC's min over two networks does."""

    def __init__(self, cfg: TQCConfig | DictConfig, *args, **kwargs):
        cfg = algo_config(cfg)
        quantiles = int(cfg.critic.out_features)
        nets = int(loss_option(cfg.loss, "num_qvalue_nets"))
        drop = int(loss_option(cfg.loss, "top_quantiles_to_drop_per_net"))
        if not 0 <= drop < quantiles:
            raise UserError(f"algo.loss.top_quantiles_to_drop_per_net={drop} with algo.critic.out_features={quantiles}: "
                            f"drop fewer quantiles than each of the {nets} critics gives (TQC's default: 2 of 25)")
        super().__init__(cfg, *args, **kwargs)


class CrossQAgent(SACAgent):
    """CrossQLoss (Bhatt et al. 2024): SAC without target networks, whose critics normalize with
    batch renormalization (``critic.batch_renorm``) over the current and the next transitions in one
    forward pass. The renormalization is :class:`~torchhand.models.CappedBatchRenorm1d` (TorchRL's
    with its warm-up counter fixed)."""

    def __init__(self, cfg: CrossQConfig | DictConfig, *args, **kwargs):
        cfg = algo_config(cfg)
        if cfg.target_update is not None:
            raise UserError("algo.target_update: CrossQ has no target networks (the critic's batch renormalization "
                            "replaces them); set algo.target_update=null")
        if cfg.critic.batch_renorm is None:
            raise UserError("algo.critic.batch_renorm=null: CrossQ needs its critics normalized (without it the Q "
                            "targets are the live networks' and diverge); give e.g. {momentum: 0.01, warmup_steps: 100000}")
        super().__init__(cfg, *args, **kwargs)


AGENTS = {"ppo": PPOAgent, "sac": SACAgent, "tqc": TQCAgent, "crossq": CrossQAgent}


def make_agent(cfg: DictConfig | AlgoConfig, env, obs_key: str, critic_key: str | None = None, representation=None):
    """The agent for ``env``'s action that ``cfg`` names: a run's config (its ``algo`` group), or
    typed settings (``PPOConfig(...)``, ``SACConfig(...)``, built without Hydra). The actor reads
    ``obs_key``, the critic ``critic_key`` (default: the same). ``representation``
    (training/representation.py): a trainable encoder that writes ``obs_key`` itself, run first by
    the actor (and the critic)."""
    algo = algo_config(cfg.algo if isinstance(cfg, DictConfig) and "algo" in cfg else cfg)
    kind = agent_kind(algo)
    critic_key = critic_key or obs_key

    def width(key):
        if representation is not None and key == obs_key:
            return representation.width
        return int(env.observation_spec[key].shape[-1])

    extra = {}
    if getattr(algo, "her", None):  # the off-policy settings only (algo_config refuses it for PPO)
        if obs_key != keys.STATE or critic_key != keys.STATE or representation is not None:
            what = "env.actor_obs" if obs_key == keys.ACTOR_STATE else "fm=on"
            raise UserError(f"algo.her with {what}: the networks read {obs_key!r}, whose goal part relabelling does not "
                            f"rebuild (it rebuilds 'state'); train with fm=off and env.actor_obs=null, or algo.her=null")
        extra["relabel"] = GoalRelabel(env)
    return AGENTS[kind](algo, env.action_spec, obs_key, width(obs_key), critic_key, width(critic_key),
                        representation=representation, **extra)
