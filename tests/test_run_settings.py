"""RunSettings: the run's own keys (seed, budget, start, cadences, collector, evaluation), read from
its config once in train() and handed on typed, with the helpers that took the config taking it."""

import dataclasses
import importlib
import os

import pytest
import torch
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

from torchhand import keys, make_env
from torchhand.errors import UserError
from torchhand.training import (
    CollectorSettings,
    EnvSettings,
    PPOConfig,
    RunSettings,
    SACConfig,
    algo_config,
    env_settings,
    run_settings,
)
from torchhand.training.checkpoint import CheckpointMismatch, check_same_recipe
from torchhand.training.config import fit_budget
from torchhand.training.logging import RunLogger, flat_config
from torchhand.training.policy import EVAL_SEED_OFFSET

from conftest import ROOT

# the modules, not the package's names (torchhand.training.train is also the function)
train_module = importlib.import_module("torchhand.training.train")
evaluate_module = importlib.import_module("torchhand.training.evaluate")
settings_module = importlib.import_module("torchhand.training.run_settings")

#: the fields that record the config rather than set anything, and the one the task group holds
RECORDS = ("config", "config_yaml")


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["run_dir=/tmp/unused", *overrides])


def _differ(a, b) -> set:
    return {f.name for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)}


def test_the_defaults_are_the_configs(monkeypatch):
    """RunSettings with only the task's budget and the run directory is the composed config's, field
    by field, and each field is a key of conf/config.yaml with the field's default (a key renamed or
    re-defaulted in the YAML file fails here); the collector and eval groups are fields key for key."""
    monkeypatch.delenv("TORCHHAND_TORCH_THREADS", raising=False)  # the config's default: null
    cfg = _compose("task=lift")
    read = run_settings(cfg)
    by_hand = RunSettings(total_frames=700000, run_dir="/tmp/unused", config=read.config, config_yaml=read.config_yaml)
    assert read == by_hand, _differ(read, by_hand)
    key_of = settings_module._KEYS
    for f in dataclasses.fields(RunSettings):
        if f.name in (*RECORDS, "total_frames", "run_dir", "collector", "schedule"):
            continue
        key = key_of.get(f.name, f.name)
        assert OmegaConf.select(cfg, key, default="missing") == f.default, key
    assert set(cfg.collector) == {f.name for f in dataclasses.fields(CollectorSettings)}
    assert set(cfg.eval) == {"video", "video_episodes"} == {f for f in key_of if key_of[f].startswith("eval.")}
    assert cfg.task.train_options.schedule is None and read.schedule is None
    assert run_settings(read) is read


def test_overrides_reach_the_settings():
    schedule = {"weights.drop": {"start": 0, "end": -10, "frames": 2048}}
    cfg = _compose("task=lift", "seed=7", "total_frames=4096", "stop_frames=2048", "device=cuda:0", "torch_threads=2", "eval_episodes=5",
                   "eval_every=2048", "eval_every_episodes=4", "max_skipped_updates=0", "eval.video=true",
                   "eval.video_episodes=3", "checkpoint_every=1024", "log_every=2", "resume=true",
                   "checkpoint=/a/run/checkpoints/last.pt", "init_from=zoo:lift-cube", "init_widen=true", "progress=false",
                   "collect=true", "collector.num_workers=3", "collector.backend=ray", "collector.sync=false",
                   "task.train_options.schedule={weights.drop: {start: 0, end: -10, frames: 2048}}", "run_dir=/runs/mine")
    read = run_settings(cfg)
    expect = RunSettings(total_frames=4096, run_dir="/runs/mine", stop_frames=2048, seed=7, device="cuda:0", torch_threads=2, eval_episodes=5,
                         eval_every=2048, eval_every_episodes=4, max_skipped_updates=0, video=True, video_episodes=3,
                         checkpoint_every=1024, log_every=2, resume=True, checkpoint="/a/run/checkpoints/last.pt",
                         init_from="zoo:lift-cube", init_widen=True, progress=False, collect=True,
                         collector=CollectorSettings(num_workers=3, backend="ray", sync=False), schedule=schedule,
                         config=read.config, config_yaml=read.config_yaml)
    assert read == expect, _differ(read, expect)
    assert read.update_threads == 2 and not read.collector.in_process and read.end == 2048
    # the record is the config itself: what the checkpoint and the logger wrote from the DictConfig
    assert read.config_yaml == OmegaConf.to_yaml(cfg)
    assert read.config == OmegaConf.to_container(cfg, resolve=True) and flat_config(read.config) == flat_config(cfg)


def test_an_older_runs_config_keeps_the_defaults_of_the_keys_it_lacks():
    """A run's config from before eval_every, eval.video, collector.sync, init_widen, collect
    (a shipped checkpoint's) reads as those keys' defaults, as train() read it with .get."""
    cfg = OmegaConf.create({"seed": 3, "total_frames": 700416, "run_dir": "old/run", "device": "cpu", "eval_episodes": 1000,
                            "checkpoint_every": 53248, "log_every": 1, "resume": False, "checkpoint": None, "init_from": None,
                            "progress": False, "collector": {"num_workers": 1, "backend": "process"}, "torch_threads": 1,
                            "eval_every": None, "task": {"name": "lift"}})
    read = run_settings(cfg)
    assert (read.eval_every, read.eval_every_episodes, read.max_skipped_updates, read.video, read.video_episodes) == (0, 32, 50, False, 1)
    assert (read.collector.sync, read.init_widen, read.collect, read.schedule) == (True, False, False, None)
    assert (read.seed, read.total_frames, read.eval_episodes, read.checkpoint_every) == (3, 700416, 1000, 53248)


@pytest.mark.parametrize(("override", "message"), [
    ("seed=-1", r"seed=-1: an integer >= 0 \(the run's random seed\), e\.g\. seed=0"),
    ("total_frames=0", r"total_frames=0: an integer >= 1"),
    ("progress=yes", r"progress='yes': true or false"),
    ("torch_threads=0", r"torch_threads=0: an integer >= 1 or null"),
    ("eval.video_episodes=0", r"eval\.video_episodes=0: an integer >= 1"),
    ("collector.backend=mpi", r"collector\.backend='mpi': one of process, ray"),
    ("collector.num_workers=0", r"collector\.num_workers=0: an integer >= 1"),
    ("device=3", r"device=3: a torch device name"),
    ("init_from=7", r"init_from=7: a checkpoint's path, zoo:<name> or null"),
    ("stop_frames=0", r"stop_frames=0: an integer >= 1 or null"),
    ("stop_frames=800000", r"stop_frames=800000 is beyond total_frames=700000: the run would never stop early; "
                           r"give stop_frames <= total_frames \(or null to train to total_frames\)"),
    ("+collector.threads=2", r"collector: unknown keys \['threads'\]; the collector group's keys are \['num_workers', "
                             r"'backend', 'sync'\]"),
    ("+eval.fps=10", r"eval: unknown keys \['fps'\]"),
])
def test_bad_values_fail_naming_the_key(override, message):
    with pytest.raises(UserError, match=message):
        run_settings(_compose("task=lift", override))


def test_hand_written_settings_are_checked_too():
    with pytest.raises(UserError, match=r"(?s)2 config values are not allowed:.*total_frames=0.*log_every=0"):
        RunSettings(total_frames=0, run_dir="x", log_every=0)
    with pytest.raises(UserError, match=r"collector\.sync='no': true or false"):
        CollectorSettings(sync="no")
    with pytest.raises(UserError, match=r"checkpoint_every=-5"):
        RunSettings(total_frames=8, run_dir="x").replace(checkpoint_every=-5)
    with pytest.raises(UserError, match=r"task\.train_options\.schedule=3"):
        RunSettings(total_frames=8, run_dir="x", schedule=3)


def test_update_threads():
    assert train_module.update_threads(RunSettings(total_frames=8, run_dir="x", torch_threads=3)) == 3
    assert RunSettings(total_frames=8, run_dir="x").update_threads == (os.cpu_count() or 1)
    assert train_module.update_threads(OmegaConf.create({"torch_threads": 2})) == 2  # a config still works


class _Built(Exception):
    pass


def test_train_types_the_run_once_and_hands_on_typed_settings(tmp_path, monkeypatch):
    """train() calls run_settings once, beside the other groups', and what it builds from gets the
    typed settings: no helper below it is handed a DictConfig."""
    calls, seen = [], {}
    read = train_module.run_settings

    def counted(cfg):
        calls.append(cfg)
        return read(cfg)

    def recording(name, stop=False):
        original = getattr(train_module, name)

        def wrapper(*args, **kwargs):
            seen[name] = (args, kwargs)
            if stop:
                raise _Built
            return original(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(train_module, "run_settings", counted)
    for name in ("_resolve_start", "make_agent", "_schedule", "make_collector"):
        monkeypatch.setattr(train_module, name, recording(name))
    monkeypatch.setattr(train_module, "_hooks", recording("_hooks", stop=True))
    cfg = _compose("task=lift", "object=egg", "debug=smoke", "env.num_envs=2", f"run_dir={tmp_path}", "logger=none",
                   "seed=4", "total_frames=4000", "eval_every=2048")
    with pytest.raises(_Built):
        train_module.train(cfg)
    assert len(calls) == 1
    rs = seen["_resolve_start"][0][0]
    assert isinstance(rs, RunSettings) and (rs.seed, rs.run_dir, rs.eval_every, rs.progress) == (4, str(tmp_path), 2048, False)
    assert rs.total_frames == 4096  # fit_budget's (whole batches), not the override's: the settings are read after it
    assert isinstance(seen["make_agent"][0][0], PPOConfig) and seen["make_agent"][0][0].frames_per_batch == 1024
    assert seen["_schedule"][0][0] is rs and seen["make_collector"][0][0] is rs and seen["_hooks"][0][0] is rs
    assert isinstance(seen["make_collector"][0][5], EnvSettings) and isinstance(seen["make_collector"][0][6], PPOConfig)
    for name, (args, kwargs) in seen.items():
        assert not any(isinstance(a, DictConfig) for a in (*args, *kwargs.values())), name


def test_a_run_records_the_config_and_hparams_as_before(tmp_path, monkeypatch):
    """A short run end to end: the checkpoint's meta.config is the fitted config's YAML and the
    hparams the fitted config flattened (what train() wrote from the DictConfig), and the final
    evaluation is built from the EnvSettings with the run's seed."""
    logged, evaluated = [], []
    monkeypatch.setattr(RunLogger, "hparams", lambda self, cfg, metrics: logged.append(flat_config(cfg)))
    evaluate_run = train_module.evaluate_run

    def evaluation(settings, *args, **kwargs):
        evaluated.append((settings, kwargs))
        return evaluate_run(settings, *args, **kwargs)

    monkeypatch.setattr(train_module, "evaluate_run", evaluation)
    cfg = _compose("task=lift", "object=egg", "debug=smoke", "env.num_envs=2", "algo.frames_per_batch=64",
                   "total_frames=128", "eval_episodes=1", "task.options.max_steps=8", "seed=2", f"run_dir={tmp_path}",
                   "logger=csv")
    out = train_module.train(cfg)
    fitted, _ = fit_budget(cfg)
    meta = train_module.load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]
    assert out["frames"] == meta["frames"] == meta["total_frames"] == fitted.total_frames == 128
    assert meta["config"] == OmegaConf.to_yaml(fitted)
    assert (meta["object"], meta["algo"], meta["synergy"]) == ("egg", "ppo", "adhoc")
    assert logged == [flat_config(fitted)]
    assert (tmp_path / "csv" / "texts" / "config0.txt").read_text().strip() == OmegaConf.to_yaml(fitted).strip()
    (settings, kwargs), = evaluated
    assert isinstance(settings, EnvSettings) and kwargs == {"episodes": 1, "seed": 2}


def test_make_collector_takes_the_typed_settings(tmp_path):
    """SAC's warm-up left for a resumed run, from the AlgoConfig; workers with obs_norm refused from
    the EnvSettings; the typed call needs both."""
    algo = SACConfig(init_random_frames=96, frames_per_batch=32, compile=False)
    env = make_env("stabilize", "cube", num_envs=8, max_steps=20)
    policy = train_module.make_agent(algo, env, "state").policy
    rs = RunSettings(total_frames=256, run_dir=str(tmp_path))
    collector = train_module.make_collector(rs, env, policy, 256, 64, EnvSettings("stabilize", "cube", obs_norm=False), algo)
    try:
        assert collector.init_random_frames == 32
    finally:
        collector.shutdown()
    workers = rs.replace(collector=CollectorSettings(num_workers=2))
    with pytest.raises(UserError, match="collector.num_workers=2 with env.obs_norm=true"):
        train_module.make_collector(workers, env, policy, 256, 0, EnvSettings("stabilize", "cube"), algo)
    with pytest.raises(TypeError, match="needs the run's settings"):
        train_module.make_collector(rs, env, policy, 256, 0)


def test_a_schedule_needs_the_envs_in_this_process():
    rs = RunSettings(total_frames=8, run_dir="x", schedule={"max_turn": {"start": 1.0, "end": 2.0, "frames": 8}})
    assert train_module._schedule(rs.replace(schedule=None), None, 0) is None
    with pytest.raises(UserError, match="collector.num_workers=1 and collector.sync=true"):
        train_module._schedule(rs.replace(collector=CollectorSettings(sync=False)), None, 0)


def test_evaluate_run_takes_the_env_settings_and_the_seed(monkeypatch):
    seen = []
    monkeypatch.setattr(evaluate_module, "eval_env", lambda settings, train_env, **kw: seen.append((settings, kw)))
    monkeypatch.setattr(evaluate_module, "trained_vs_random",
                        lambda env, policy, episodes, task, *, random_seed=0, random_env=None: seen.append((task, random_seed)))
    settings = EnvSettings("rotate", "pen")
    evaluate_module.evaluate_run(settings, None, None, episodes=3, seed=5)
    # two envs made alike: the trained policy's and the random one's
    assert seen == [(settings, {"seed": 5, "object": None, "episodes": 3})] * 2 + [("rotate", EVAL_SEED_OFFSET + 5)]
    with pytest.raises(TypeError, match="seed"):
        evaluate_module.evaluate_run(settings, None, None, episodes=3)


def test_eval_env_from_the_settings_is_the_configs():
    """eval_env(EnvSettings, seed=) builds the env eval_env(cfg) does: the same hands, seeded alike."""
    cfg = _compose("task=lift", "object=egg", "env.num_envs=4", "seed=3", "env.obs_norm=false")  # the raw state
    train = env_settings(cfg).make(seed=3, training=True)
    a = evaluate_module.eval_env(cfg, train, episodes=4)
    b = evaluate_module.eval_env(env_settings(cfg), train, seed=3, episodes=4)
    c = evaluate_module.eval_env(env_settings(cfg), train, seed=4, episodes=4)
    assert a.batch_size == b.batch_size == (4,)
    first = [env.reset()[keys.STATE] for env in (a, b, c)]  # each env's first episode starts
    assert torch.equal(first[0], first[1]) and not torch.equal(first[1], first[2])
    with pytest.raises(TypeError, match="seed"):
        evaluate_module.eval_env(env_settings(cfg), train)


def _meta(algo="ppo", num_envs=32, palm=1.0):
    config = {"env": {"obs_norm": True, "num_envs": num_envs}, "task": {"options": {"weights": {"palm": palm}}}}
    return {"algo": algo, "synergy": "adhoc", "config": yaml.safe_dump(config)}


@pytest.mark.parametrize(("meta", "message"), [
    (_meta(), None),
    (_meta(algo="sac"), "algo=sac"),
    (_meta(num_envs=16), "env.num_envs=16"),
    (_meta(palm=2.0), "task.options.weights.palm=2.0"),
])
def test_check_same_recipe_from_the_typed_settings_as_from_the_config(meta, message):
    cfg = _compose("task=lift", "task.options.weights={palm: 1.0}", "env.num_envs=32", "env.obs_norm=true")
    typed = env_settings(cfg)
    for check in (lambda: check_same_recipe(meta, cfg), lambda: check_same_recipe(meta, typed, algo="ppo"),
                  lambda: check_same_recipe(meta, typed, algo=algo_config(cfg.algo))):
        if message is None:
            check()
        else:
            with pytest.raises(CheckpointMismatch, match=f"add to the command:\n  {message}"):
                check()
    with pytest.raises(TypeError, match="algo"):
        check_same_recipe(meta, typed)
