"""Typed agent settings (torchhand.training.algo_config): the same defaults as conf/algo/*.yaml, an
agent built from them without Hydra trains like one built from the composed config, and bad keys
say what is wrong."""

from __future__ import annotations

import dataclasses
import functools

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from torchhand import make_env
from torchhand.errors import UserError
from torchhand.training.agents import make_agent
from torchhand.training.algo_config import CONFIGS, CriticSettings, PPOConfig, SACConfig, algo_config, loss_option

from conftest import ROOT


def _algo(name: str, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=[f"algo={name}", "run_dir=/tmp/unused", *overrides]).algo


def _comparable(value):
    """Factories compare by what they build and with what; everything else as it is."""
    if isinstance(value, functools.partial):
        return (value.func, {k: list(v) if isinstance(v, (list, tuple)) else v for k, v in value.keywords.items()})
    if isinstance(value, CriticSettings):
        return dataclasses.asdict(value)
    return value


@pytest.mark.parametrize("kind", CONFIGS)
def test_the_typed_defaults_are_the_yaml_files(kind):
    """``PPOConfig()`` is ``algo=ppo`` (and so on): one place cannot drift from the other unseen."""
    typed, composed = CONFIGS[kind](), algo_config(_algo(kind))
    assert type(composed) is type(typed)
    for f in dataclasses.fields(typed):
        assert _comparable(getattr(composed, f.name)) == _comparable(getattr(typed, f.name)), f"{kind}: {f.name}"
    # and every key of the YAML file is a field: nothing in it is dropped on the way
    assert set(OmegaConf.to_container(_algo(kind))) - {"agent"} <= {f.name for f in dataclasses.fields(typed)}


def test_an_override_reaches_the_typed_settings():
    cfg = algo_config(_algo("ppo_tuned", "algo.epochs=3", "algo.loss.entropy_coeff=0.5"))
    assert type(cfg) is PPOConfig and cfg.name == "ppo_tuned" and cfg.epochs == 3
    assert cfg.loss.keywords["entropy_coeff"] == 0.5 and cfg.hidden_sizes == (512, 256)


def _env():
    return make_env("lift", "egg", num_envs=2, seed=0)


@pytest.mark.parametrize("kind", ["ppo", "sac"])
def test_an_agent_built_without_hydra_is_the_composed_one(kind):
    """The same settings, typed or composed, give the same networks and the same first update."""
    small = {"frames_per_batch": 64, **({"minibatch_size": 32, "epochs": 1} if kind == "ppo" else
                                         {"init_random_frames": 0, "batch_size": 32, "buffer_size": 128, "utd_ratio": 0.25})}
    typed = dataclasses.replace(CONFIGS[kind](), compile=False, **small)
    composed = _algo(kind, "algo.compile=false", *(f"algo.{k}={v}" for k, v in small.items()))
    agents = []
    for cfg in (typed, composed):
        torch.manual_seed(0)
        env = _env()
        agents.append((make_agent(cfg, env, "state"), env))
    (a, env_a), (b, env_b) = agents
    for (name, pa), (_, pb) in zip(a.actor.named_parameters(), b.actor.named_parameters()):
        assert torch.equal(pa, pb), name
    torch.manual_seed(1)
    with torch.no_grad():  # as a collector gathers it
        batch = env_a.rollout(32, a.policy, break_when_any_done=False)
    stats = []
    for agent in (a, b):
        torch.manual_seed(2)
        stats.append(agent.update(batch.clone(), progress=0.0, frames=64))
    assert stats[0] and stats[0] == stats[1]


def test_bad_typed_and_composed_settings_say_what_is_wrong():
    with pytest.raises(UserError, match=r"unknown keys \['epoch'\] for a ppo agent"):
        algo_config(OmegaConf.create({"name": "ppo", "epoch": 3}))
    with pytest.raises(UserError, match="hindsight relabelling needs a replay buffer"):
        algo_config(OmegaConf.create({"name": "ppo", "her": "future"}))
    with pytest.raises(ValueError, match="unknown algo 'ddpg'"):
        algo_config(OmegaConf.create({"name": "ddpg"}))
    with pytest.raises(UserError, match="top_quantiles_to_drop_per_net=25"):
        make_agent(CONFIGS["tqc"](loss=functools.partial(CONFIGS["tqc"]().loss, top_quantiles_to_drop_per_net=25)), _env(), "state")


def test_loss_option_reads_the_given_value_then_the_class_default():
    assert loss_option(SACConfig().loss, "num_qvalue_nets") == 2
    assert loss_option(SACConfig().loss, "fixed_alpha") is False  # SACLoss's own default
