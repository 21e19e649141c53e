"""FMSettings and LoggerSettings: the fm and logger groups, read from a run's config once or written
by hand, and the functions that took a config taking either."""

import dataclasses
import importlib

import pytest
from hydra import compose, initialize_config_dir

from torchhand import keys
from torchhand.errors import UserError
from torchhand.objectives import ForwardModelAuxLoss, SelfPredictiveLoss
from torchhand.training import FMSettings, LoggerSettings, fm_settings, logger_settings
from torchhand.training.envs import EnvSettings, env_from_cfg, env_settings, fm_source, policy_keys
from torchhand.training.logging import LOGGERS, make_run_logger
from torchhand.training.representation import actor_key, check_fm, fm_critic, fm_inputs, fm_mode, make_representation

from conftest import ROOT

# the modules, not the package's names (torchhand.training.train is also the function)
logging_module = importlib.import_module("torchhand.training.logging")
train_module = importlib.import_module("torchhand.training.train")


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["run_dir=/tmp/unused", *overrides])


def _differ(a, b) -> set:
    return {f.name for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)}


@pytest.mark.parametrize("fm", ["off", "on"])
def test_the_fm_defaults_are_the_fm_groups(fm):
    """FMSettings() is conf/fm/off.yaml and FMSettings(enabled=True) is on.yaml, key for key, and
    every key of the group is a field (a key added to the YAML files fails here until it is typed)."""
    cfg = _compose(f"fm={fm}")
    assert set(cfg.fm) == {f.name for f in dataclasses.fields(FMSettings)} - {"agent"}
    read, by_hand = fm_settings(cfg), FMSettings(enabled=fm == "on", agent="ppo")
    assert read == by_hand, _differ(read, by_hand)
    for key, value in cfg.fm.items():
        assert getattr(FMSettings(enabled=fm == "on"), key) == value, key


def test_every_logger_group_has_a_backend():
    assert sorted(p.stem for p in (ROOT / "conf" / "logger").glob("*.yaml")) == sorted(LOGGERS)


@pytest.mark.parametrize("backend", LOGGERS)
def test_the_logger_defaults_are_the_logger_groups(backend):
    """LoggerSettings(backend) is conf/logger/<backend>.yaml with the run's name: each file's keys
    are fields with the file's values, and the keys a file lacks keep the defaults."""
    cfg = _compose(f"logger={backend}", "task=lift", "object=egg", "seed=3")
    read, by_hand = logger_settings(cfg), LoggerSettings(backend, name="lift-egg-ppo-seed3")
    assert read == by_hand, _differ(read, by_hand)
    for key, value in cfg.logger.items():
        assert getattr(LoggerSettings(backend), key) == (tuple(value) if key == "tags" else value), key


def test_fm_overrides_reach_the_settings():
    cfg = _compose("algo=sac", "fm=on", "fm.checkpoint=/somewhere/fm.pt", "fm.mode=self_predictive",
                   "fm.inputs=latent+state", "fm.critic=state", "fm.aux_coeff=0.5", "fm.target_tau=0.2",
                   "fm.encoder_lr=1e-5", "fm.encoder_warmup=1000")
    expect = FMSettings(enabled=True, checkpoint="/somewhere/fm.pt", mode="self_predictive", inputs="latent+state",
                        critic="state", aux_coeff=0.5, target_tau=0.2, encoder_lr=1e-5, encoder_warmup=1000, agent="sac")
    read = fm_settings(cfg)
    assert read == expect, _differ(read, expect)
    assert (read.source, read.trainable, read.policy_keys) == ("/somewhere/fm.pt", True, (keys.LATENT_STATE, keys.STATE))
    # algo.agent, not the algo's name, decides whether the critic can share the encoder
    assert fm_settings(_compose("algo=ppo_tuned", "fm=on")).agent == "ppo"


@pytest.mark.parametrize(("overrides", "expect"), [
    (["logger=wandb", "logger.project=hand", "logger.group=exp7", "logger.tags=[a,b]", "logger.mode=offline"],
     LoggerSettings("wandb", "rotate-pen-sac-seed4", project="hand", group="exp7", tags=("a", "b"), mode="offline")),
    (["logger=mlflow", "logger.tracking_uri=http://localhost:5000", "logger.experiment=exp"],
     LoggerSettings("mlflow", "rotate-pen-sac-seed4", tracking_uri="http://localhost:5000", experiment="exp")),
])
def test_logger_overrides_reach_the_settings(overrides, expect):
    read = logger_settings(_compose("task=rotate", "object=pen", "algo=sac", "seed=4", *overrides))
    assert read == expect, _differ(read, expect)


#: fm overrides -> (fm_mode, fm_inputs, fm_critic, actor_key, policy_keys, fm_source)
FM_CASES = {
    "off": (["fm=off"], (None, "latent", "state", keys.STATE, (keys.STATE, keys.STATE), None)),
    "frozen": (["fm=on"], ("frozen", "latent", "state", keys.LATENT, (keys.LATENT, keys.STATE), "default")),
    "frozen+state": (["fm=on", "fm.inputs=latent+state", "fm.checkpoint=/a/fm.pt"],
                     ("frozen", "latent+state", "state", keys.LATENT_STATE, (keys.LATENT_STATE, keys.STATE), "/a/fm.pt")),
    "frozen, latent critic": (["fm=on", "fm.critic=latent"],
                              ("frozen", "latent", "latent", keys.LATENT, (keys.LATENT, keys.LATENT), "default")),
    "auxiliary": (["fm=on", "fm.mode=auxiliary"],
                  ("auxiliary", "latent", "latent", keys.LATENT, (keys.LATENT, keys.LATENT), "default")),
    "auxiliary, sac": (["fm=on", "fm.mode=auxiliary", "algo=sac"],
                       ("auxiliary", "latent", "state", keys.LATENT, (keys.LATENT, keys.STATE), "default")),
    "self_predictive, tqc": (["fm=on", "fm.mode=self_predictive", "algo=tqc", "fm.inputs=latent+state"],
                             ("self_predictive", "latent+state", "state", keys.LATENT_STATE,
                              (keys.LATENT_STATE, keys.STATE), "default")),
}


@pytest.mark.parametrize("case", FM_CASES)
def test_the_config_and_the_typed_settings_give_the_same_fm_answers(case):
    overrides, expect = FM_CASES[case]
    cfg = _compose(*overrides)
    typed = fm_settings(cfg)
    assert fm_settings(typed) is typed
    for arg in (cfg, typed):
        check_fm(arg)
        got = (fm_mode(arg), fm_inputs(arg), fm_critic(arg), actor_key(arg), policy_keys(arg), fm_source(arg))
        assert got == expect, type(arg).__name__
    assert typed.policy_keys == expect[4] and typed.source == expect[5]


@pytest.mark.parametrize(("mode", "aux"), [("frozen", None), ("finetune", None), ("auxiliary", ForwardModelAuxLoss),
                                           ("self_predictive", SelfPredictiveLoss)])
def test_the_config_and_the_typed_settings_build_the_same_representation(mode, aux):
    cfg = _compose("task=lift", "object=egg", "env.num_envs=2", "fm=on", f"fm.mode={mode}", "fm.inputs=latent+state",
                   "fm.aux_coeff=0.25", "fm.target_tau=0.05", "fm.encoder_lr=3e-5", "fm.encoder_warmup=500")
    env = env_from_cfg(cfg, seed=0)
    from_cfg, from_typed = make_representation(cfg, env), make_representation(fm_settings(cfg), env)
    if aux is None and mode == "frozen":
        assert from_cfg is None and from_typed is None
        return
    for rep in (from_cfg, from_typed):
        assert (rep.mode, rep.key, rep.shared_with_critic, rep.lr, rep.warmup_frames) == (
            mode, keys.LATENT_STATE, mode != "finetune", 3e-5, 500)
        assert rep.width == from_cfg.width and rep.layout == from_cfg.layout and rep.fm_id == from_cfg.fm_id
        assert (rep.aux is None) if aux is None else isinstance(rep.aux, aux)
        if aux is not None:
            assert rep.aux.coeff == 0.25
    if mode == "self_predictive":
        assert from_cfg.aux.tau == from_typed.aux.tau == 0.05


def test_the_env_reads_the_fm_group_through_the_settings():
    """A frozen encoding is the env's; a trainable one is the policy's, and the env then has none."""
    assert env_settings(_compose("fm=on", "fm.inputs=latent+state")).fm == "default"
    assert env_settings(_compose("fm=on", "fm.inputs=latent+state")).fm_latent_state
    assert env_settings(_compose("fm=on", "fm.mode=finetune", "fm.inputs=latent+state")).fm is None
    assert env_settings(_compose("fm=off")).fm is None


def test_the_config_and_the_typed_settings_open_the_same_logger(tmp_path, monkeypatch):
    """make_run_logger hands RunLogger the same backend, options and name from either; a real CSV
    logger writes where it should."""
    cfg = _compose("task=lift", "object=egg", "seed=3", "logger=wandb", "logger.tags=[smoke]", "logger.mode=offline")
    opened = []
    monkeypatch.setattr(logging_module, "RunLogger", lambda *args, **kwargs: opened.append((args, kwargs)))
    make_run_logger(cfg, tmp_path, purge_step=2048)
    make_run_logger(logger_settings(cfg), tmp_path, purge_step=2048)
    assert opened[0] == opened[1]
    args, kwargs = opened[0]
    assert args == (tmp_path, True, 2048) and kwargs["backend"] == "wandb" and kwargs["name"] == "lift-egg-ppo-seed3"
    assert (kwargs["options"]["project"], kwargs["options"]["tags"], kwargs["options"]["mode"]) == ("torchhand", ["smoke"],
                                                                                                     "offline")
    monkeypatch.undo()
    settings = logger_settings(_compose("logger=csv"))
    assert logger_settings(settings) is settings
    for i, arg in enumerate((_compose("logger=csv"), settings)):
        logger = make_run_logger(arg, tmp_path / str(i))
        assert logger.backend == "csv"
        logger.scalars({"train/reward": 1.5}, step=8)
        logger.close()
        assert (tmp_path / str(i) / "csv" / "scalars" / "train" / "reward.csv").read_text() == "8,1.5\n"


def test_bad_choices_fail_when_read():
    with pytest.raises(UserError, match="logger: unknown keys \\['entity'\\]"):
        logger_settings(_compose("logger=wandb", "+logger.entity=me"))
    with pytest.raises(ValueError, match="logger='neptune': choose one of"):
        LoggerSettings("neptune")
    with pytest.raises(ValueError, match="logger.mode='airplane'"):
        logger_settings(_compose("logger=wandb", "logger.mode=airplane"))
    with pytest.raises(UserError, match="fm.mode='bogus': choose one of frozen, finetune"):
        fm_settings(_compose("fm=on", "fm.mode=bogus"))
    with pytest.raises(UserError, match="fm.critic='q'"):
        FMSettings(enabled=True).replace(critic="q")
    # fm off reads none of the group's other keys (an older run's config loads whatever they hold)
    assert fm_settings(_compose("fm=off", "fm.mode=bogus")).policy_keys == (keys.STATE, keys.STATE)


class _Built(Exception):
    pass


def test_train_builds_from_the_typed_settings(tmp_path, monkeypatch):
    """train() turns the groups into settings once and hands those on: the env is built from
    EnvSettings and the representation from FMSettings (the config's fm overrides in them)."""
    seen = {}
    build = train_module.env_from_cfg

    def env_from(settings, **kwargs):
        seen["env"] = settings
        return build(settings, **kwargs)

    def representation(fm, env):
        seen["fm"] = fm
        raise _Built

    monkeypatch.setattr(train_module, "env_from_cfg", env_from)
    monkeypatch.setattr(train_module, "make_representation", representation)
    cfg = _compose("task=lift", "object=egg", "debug=smoke", "env.num_envs=2", f"run_dir={tmp_path}", "logger=none",
                   "fm=on", "fm.mode=auxiliary", "fm.aux_coeff=0.5")
    with pytest.raises(_Built):
        train_module.train(cfg)
    assert isinstance(seen["env"], EnvSettings) and seen["env"].num_envs == 2 and seen["env"].fm is None
    assert seen["fm"] == FMSettings(enabled=True, mode="auxiliary", aux_coeff=0.5, agent="ppo")
