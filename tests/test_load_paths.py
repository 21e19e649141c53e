"""Every way a trained policy is loaded to act keeps its observation normalization frozen: a policy
that acts on statistics its own acting moves sees other inputs than it was trained on, and two
evaluations (or videos) of one checkpoint would differ. The training starts (init_from=,
checkpoint=) load the statistics and keep updating them."""

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchhand.training import evaluate as evaluate_module
from torchhand.training import load_checkpoint
from torchhand.training import policy as policy_module
from torchhand.training.envs import env_from_cfg, obs_norm_of

from conftest import ROOT, state_tensors

#: a shipped policy with observation normalization (its statistics are the reference)
ZOO = "zoo:lift-cube"
STEPS = 200


def make_cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["run_dir=unused", *overrides])  # never written: no training runs here


def shipped_statistics():
    stats = state_tensors(load_checkpoint(ZOO)["modules"]["obs_norm"])
    assert any(v.is_floating_point() and v.abs().sum() > 0 for v in stats.values())  # trained, not initial
    return stats


@pytest.fixture
def built_envs(monkeypatch):
    """Every env the loading code builds (``env_from_cfg`` as the policy module calls it)."""
    envs = []

    def recording(*args, **kwargs):
        envs.append(env_from_cfg(*args, **kwargs))
        return envs[-1]

    monkeypatch.setattr(policy_module, "env_from_cfg", recording)
    return envs


def act(env, policy, steps=STEPS):
    """``steps`` steps of the deterministic policy (episodes restart as they end)."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return env.rollout(steps, policy, break_when_any_done=False)


def assert_statistics(env, expected, where):
    norm = obs_norm_of(env)
    assert norm is not None, f"{where}: the env has no observation normalization"
    now = state_tensors(norm.state_dict())
    assert now.keys() == expected.keys()
    for k, v in expected.items():
        assert torch.equal(now[k], v), f"{where}: acting moved the normalization's {k}"


def test_load_policy_unbatched_and_batched(built_envs):
    """``load_policy`` (videos, ``recipes.collect``, user code): one hand, and a batch sized for an
    evaluation, each after acting for a few hundred steps."""
    expected = shipped_statistics()
    for kwargs in ({}, {"episodes": 4}):
        env, policy, _ = policy_module.load_policy(ZOO, seed=3, **kwargs)
        act(env, policy, STEPS if not kwargs else STEPS // 4)
        assert_statistics(env, expected, f"load_policy({kwargs})")
    assert len(built_envs) == 2 and built_envs[1].batch_size == (4,)


def test_evaluate_checkpoint(built_envs, tmp_path):
    """``evaluate_checkpoint`` (``recipes.evaluate``): its trained and random episodes (the random
    policy on an env of its own) leave the statistics as shipped."""
    evaluate_module.evaluate_checkpoint(ZOO, episodes=2, out=tmp_path / "eval.json")
    assert len(built_envs) == 2
    for env in built_envs:
        assert_statistics(env, shipped_statistics(), "evaluate_checkpoint")


def test_zoo_load_and_torchhand_load_policy(built_envs):
    """``torchhand.zoo.load`` and ``torchhand.load_policy``: the policy with the env it was trained
    for (its normalization), one hand and a batch."""
    import torchhand
    from torchhand import zoo

    for where, loaded in (("zoo.load", zoo.load(ZOO.removeprefix("zoo:"), seed=1)),
                          ("torchhand.load_policy", torchhand.load_policy(ZOO, seed=2, num_envs=4))):
        assert loaded.meta["zoo"]["name"] == "lift-cube" and any(env is loaded.env for env in built_envs)
        act(loaded.env, loaded.policy, STEPS // loaded.env.batch_size.numel())
        assert_statistics(loaded.env, shipped_statistics(), where)


def test_the_render_path(built_envs, tmp_path, monkeypatch):
    """``recipes.render`` (``render_from_cfg``): two episodes of the zoo policy rendered (MuJoCo's
    renderer stubbed out: the normalization, not the pixels, is the subject)."""
    from test_invariants import NoGLRenderer

    from torchhand import render

    monkeypatch.setattr(render.mujoco, "Renderer", NoGLRenderer)
    cfg = OmegaConf.create({"checkpoint": ZOO, "object": None, "seed": 0, "episodes": 2, "max_steps": 100, "task": "lift",
                            "width": 16, "height": 16, "camera": None, "out": str(tmp_path), "name": None, "mp4": False,
                            "gif": True, "gif_stride": 50, "fps": 25})
    render.render_from_cfg(cfg)
    assert len(built_envs) == 1
    assert_statistics(built_envs[0], shipped_statistics(), "render_from_cfg")


def test_eval_env_of_a_training_run():
    """``eval_env`` (the training's intermediate and final evaluations): the training env's
    statistics, frozen, whatever the evaluation plays."""
    cfg = make_cfg("task=lift", "object=egg", "env.num_envs=4", "env.obs_norm=true")
    train = env_from_cfg(cfg, seed=0)
    train.rollout(10, break_when_any_done=False)
    expected = state_tensors(obs_norm_of(train).state_dict())
    env = evaluate_module.eval_env(cfg, train, episodes=4)
    env.rollout(STEPS // 4, break_when_any_done=False)
    assert_statistics(env, expected, "eval_env")
    assert_statistics(train, expected, "eval_env (the training env)")


class _Loaded(Exception):
    """Stops ``train`` right after it loaded its start: what it loaded is the subject."""


def _stop_after_loading(monkeypatch, seen):
    """``train``'s ``load_policy_into``, then: the statistics it put in the training env, and
    whether a few steps of training collection still move them; then stop the run."""
    import importlib

    train_module = importlib.import_module("torchhand.training.train")  # the package re-exports train() by that name
    original = train_module.load_policy_into

    def loading(payload, agent, env, **kwargs):
        original(payload, agent, env, **kwargs)
        norm = obs_norm_of(env)
        seen["loaded"] = state_tensors(norm.state_dict())
        seen["frozen"] = bool(getattr(norm, "frozen", False))
        env.rollout(3, break_when_any_done=False)
        seen["after"] = state_tensors(norm.state_dict())
        raise _Loaded

    monkeypatch.setattr(train_module, "load_policy_into", loading)


def _assert_training_start(seen, expected):
    assert seen["loaded"].keys() == expected.keys()
    for k, v in expected.items():
        assert torch.equal(seen["loaded"][k], v), f"the run did not start from the checkpoint's {k}"
    assert not seen["frozen"], "the training env's normalization is frozen: training would never update it"
    assert any(not torch.equal(seen["after"][k], v) for k, v in expected.items() if v.is_floating_point())


def test_init_from_starts_a_run_from_the_checkpoints_statistics(tmp_path, monkeypatch):
    """``init_from=zoo:<name>`` (a curriculum's next stage): the new run's normalization starts at
    the shipped statistics and, being a training, goes on updating them."""
    from torchhand.training.train import train

    cfg = OmegaConf.create(load_checkpoint(ZOO)["meta"]["config"])
    cfg.run_dir, cfg.init_from, cfg.env.num_envs, cfg.progress = str(tmp_path / "run"), ZOO, 2, False
    seen = {}
    _stop_after_loading(monkeypatch, seen)
    with pytest.raises(_Loaded):
        train(cfg)
    _assert_training_start(seen, shipped_statistics())


def test_checkpoint_continues_a_run_with_its_statistics(tmp_path, monkeypatch):
    """``checkpoint=PATH`` (continue a run): its statistics are loaded and keep updating."""
    from torchhand.training import algo_config, env_settings, run_settings, save_checkpoint
    from torchhand.training.agents import make_agent
    from torchhand.training.envs import policy_keys
    from torchhand.training.train import Run, _payload, train

    cfg = make_cfg("task=lift", "object=egg", "env.num_envs=2", "env.obs_norm=true", "debug=smoke", "logger=none",
                   "progress=false")
    env = env_from_cfg(cfg, seed=0)
    env.rollout(6, break_when_any_done=False)
    agent = make_agent(cfg, env, *policy_keys(cfg))
    typed = run_settings(cfg), env_settings(cfg), algo_config(cfg.algo)
    path = save_checkpoint(tmp_path / "run" / "checkpoints" / "last.pt", _payload(*typed, Run(tmp_path / "run"), agent, env, frames=12))
    cfg.run_dir, cfg.checkpoint = str(tmp_path / "run"), str(path)
    seen = {}
    _stop_after_loading(monkeypatch, seen)
    with pytest.raises(_Loaded):
        train(cfg)
    _assert_training_start(seen, state_tensors(load_checkpoint(path)["modules"]["obs_norm"]))
