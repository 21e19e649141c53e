"""A checkpoint's policy: loading it into an agent and into the env it was trained for. Its own
module so that the training loop, evaluation, ``recipes.collect`` and ``recipes.render`` all import
it and nothing imports the training loop back. Evaluation (of a run, of a checkpoint) is
:mod:`torchhand.training.evaluate`'s.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import OmegaConf

from torchhand.errors import UserError, named
from torchhand.training.agents import make_agent
from torchhand.training.checkpoint import CheckpointMismatch, check_compatible, load_checkpoint
from torchhand.training.envs import env_from_cfg, env_settings, layout, obs_norm_of, policy_keys
from torchhand.training.representation import fm_settings, make_representation

EVAL_SEED_OFFSET = 10_000  # evaluation episodes never replay training ones
#: intermediate evaluations (``eval_every``: what ``keep_best`` and a tuner select on) play
#: episodes seeded ``seed + VALIDATION_SEED_OFFSET (+ EVAL_SEED_OFFSET)``, never the final evaluation's
VALIDATION_SEED_OFFSET = 5_000


def load_policy_into(payload: dict, agent, env, *, with_optimizers: bool) -> None:
    """Load a checkpoint's networks (and optimizers) into ``agent`` and its obs norm into ``env``.

    Without optimizers (a policy to act with, or a new run's start) only the actor is required.
    """
    if "actor" not in payload["modules"]:
        raise UserError("the checkpoint has no actor: it is not a controller checkpoint (a forward model?)")
    for name, module in agent.modules().items():
        if name not in payload["modules"] and not with_optimizers:
            continue  # a zoo policy has its actor only: the rest starts fresh (init_from=zoo:<name>)
        try:
            module.load_state_dict(payload["modules"][name])
        except RuntimeError as err:
            if "size mismatch" not in str(err):
                raise
            meta = payload.get("meta", {})
            saved = OmegaConf.create(meta["config"]).algo.get("hidden_sizes") if meta.get("config") else None
            raise CheckpointMismatch(
                f"the checkpoint's {name} network has other layer sizes than this run's "
                f"(checkpoint: algo={meta.get('algo')!r}, hidden sizes {list(saved) if saved else 'unknown'}; "
                f"this run: hidden sizes {list(agent.cfg.hidden_sizes)}); train with the algo it was "
                f"trained with (algo={meta.get('algo')})"
                + (f" or algo.hidden_sizes=[{','.join(map(str, saved))}]" if saved else "")
            ) from err
    norm = obs_norm_of(env)
    if norm is not None and "obs_norm" in payload["modules"]:
        norm.load_state_dict(payload["modules"]["obs_norm"])
    if with_optimizers:
        for name, opt in agent.optimizers().items():
            # the moments continue; the learning rate is the config's (torch's load_state_dict would
            # bring back the checkpoint's, so a resume with algo.optimizer.lr=... changed nothing
            # unless the rate is annealed, which sets it at every update)
            rates = [group["lr"] for group in opt.param_groups]
            opt.load_state_dict(payload["optimizers"][name])
            for group, lr in zip(opt.param_groups, rates):
                group["lr"] = lr


def load_policy(
    checkpoint: str | Path, *, object: str | None = None, seed: int = 0, batched: bool = False, episodes: int | None = None,
    num_envs: int | None = None, key: str = "checkpoint",
):
    """A checkpoint's policy and an env for it (its task, synergy and frozen obs normalization).

    Returns ``(env, policy, payload)``; ``object`` defaults to the one it was trained on;
    ``batched=True`` builds the config's batch of hands, ``episodes`` a batch sized for evaluating
    that many episodes (at most the config's ``env.num_envs``), ``num_envs`` that many hands.
    ``key``: the command's name for the checkpoint, which an error message names (``policy`` in
    ``recipes.collect``).
    """
    with named(key, checkpoint):  # the commands' key for it: the message names what to change
        payload = load_checkpoint(checkpoint)
    cfg = OmegaConf.create(payload["meta"]["config"])
    cfg.seed = seed
    if num_envs is not None and (isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1):
        raise UserError(f"num_envs={num_envs!r}: an integer >= 1 (hands stepped together), or None for one hand")
    settings, fm = env_settings(cfg), fm_settings(cfg)
    if num_envs is None and episodes is not None:
        num_envs = settings.eval_hands(episodes)
    batched = batched or (num_envs or 1) > 1
    env = env_from_cfg(settings, object=object or cfg.object.name, seed=seed, batched=batched, num_envs=num_envs)
    representation = make_representation(fm, env)
    check_compatible(payload["meta"], layout(env, cfg.task.name, representation))
    agent = make_agent(cfg, env, *policy_keys(fm, settings), representation=representation)
    load_policy_into(payload, agent, env, with_optimizers=False)
    norm = obs_norm_of(env)
    if norm is not None:
        norm.freeze()
    return env, agent.policy, payload


@dataclass(frozen=True)
class LoadedPolicy:
    """A trained policy with the env it was trained for, ready to act: ``env.rollout(100, policy)``.

    ``env`` is ``make_env`` with the run's recorded task, synergy, control, touch mode, state
    layout and forward-model encoding, and its observation normalization loaded from the
    checkpoint and frozen; ``policy`` acts deterministically (the mode of its tanh-Gaussian) unless
    an exploration type is set (a collector sets ``RANDOM``); ``meta`` is the checkpoint's metadata
    (task, object, algo, synergy, frames, the resolved config, ``zoo`` for a shipped policy);
    ``payload`` the whole checkpoint.
    """

    policy: object
    env: object
    meta: dict
    payload: dict = field(repr=False)

    def __iter__(self):
        # torchhand.zoo.load returned (policy, meta) before it returned the env as well:
        # unpacking a result keeps working, with a warning
        warnings.warn("unpacking a loaded policy as (policy, meta) is deprecated: use its .policy, .env and .meta",
                      FutureWarning, stacklevel=2)
        return iter((self.policy, self.meta))


def load(checkpoint: str | Path, *, object: str | None = None, seed: int = 0, num_envs: int | None = None) -> LoadedPolicy:
    """The policy of ``checkpoint`` (a path or ``zoo:<name>``) in the env it was trained for
    (``object``: another object than its own; ``num_envs``: that many hands stepped together,
    default one). ``torchhand.load_policy`` and ``torchhand.zoo.load`` are this function.

    Examples:
        >>> import torchhand
        >>> loaded = torchhand.load_policy("zoo:lift-egg", num_envs=4)
        >>> loaded.meta["task"], loaded.env.batch_size
        ('lift', torch.Size([4]))
        >>> loaded.env.rollout(3, loaded.policy)["action"].shape  # the 20 actuator targets it was trained on
        torch.Size([4, 3, 20])
    """
    env, policy, payload = load_policy(checkpoint, object=object, seed=seed, num_envs=num_envs)
    return LoadedPolicy(policy=policy, env=env, meta=payload["meta"], payload=payload)


#: moved to torchhand.training.evaluate (the one home for evaluation); importable here as before
_MOVED = ("eval_env", "evaluate_run", "evaluate_checkpoint", "EvaluationExists")


def __getattr__(name):
    if name in _MOVED:
        warnings.warn(f"torchhand.training.policy.{name} moved to torchhand.training.evaluate.{name}", FutureWarning,
                      stacklevel=2)
        from torchhand.training import evaluate  # evaluate imports this module: resolved at use, not at import

        return getattr(evaluate, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
