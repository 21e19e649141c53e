"""Typed configs: a wrong type or an out-of-range value fails before anything runs, with one line
per mistake naming the key, the value and what is allowed; the recipes print it without a traceback."""

import itertools

import pytest
from hydra import compose, initialize_config_dir

from torchhand.training import train
from torchhand.training.schema import RULES, ConfigError, problems, validate

from conftest import ALL_OBJECTS, ALL_TASKS, ROOT, run_here

CONF = str(ROOT / "conf")
EXPERIMENTS = sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("exp*.yaml"))


def make_cfg(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=list(overrides))


#: (override, the start of the line the error must contain)
BAD = [
    ("seed=abc", "seed='abc': an integer >= 0"),
    ("seed=-1", "seed=-1: an integer >= 0"),
    ("seed=1.5", "seed=1.5: an integer >= 0"),
    ("total_frames=0", "total_frames=0: an integer >= 1"),
    ("env.num_envs=0", "env.num_envs=0: an integer >= 1 or null"),
    ("env.num_envs=many", "env.num_envs='many': an integer >= 1 or null"),
    ("env.max_delta=0", "env.max_delta=0: a number > 0 and <= 2"),
    ("env.max_delta=3.0", "env.max_delta=3.0: a number > 0 and <= 2"),
    ("env.touch=binary", "env.touch='binary': one of continuous, boolean, log"),
    ("env.backend=mjx", "env.backend='mjx': one of native, gym"),
    ("env.obs_norm=maybe", "env.obs_norm='maybe': true or false"),
    ("algo.optimizer.lr=-1e-3", "algo.optimizer.lr=-0.001: a number >= 0"),
    ("algo.optimizer.lr=nan", "algo.optimizer.lr=nan: a number >= 0"),
    ("algo.gae.gamma=1.5", "algo.gae.gamma=1.5: a number >= 0 and <= 1"),
    ("algo.loss.entropy_coeff=-0.1", "algo.loss.entropy_coeff=-0.1: a number >= 0"),
    ("algo.epochs=0", "algo.epochs=0: an integer >= 1"),
    ("algo.hidden_sizes=[]", "algo.hidden_sizes=[]: a list of integers, each >= 1, at least one"),
    ("algo.hidden_sizes=[256,0]", "algo.hidden_sizes=[256, 0]: a list of integers"),
    ("eval_episodes=0", "eval_episodes=0: an integer >= 1"),
    ("torch_threads=0", "torch_threads=0: an integer >= 1 or null"),
    ("resume=yes", "resume='yes': true or false"),
    ("collector.backend=slurm", "collector.backend='slurm': one of process, ray"),
    ("task.options.max_steps=0", "task.options.max_steps=0: an integer >= 1"),
    ("fm.critic=actor", "fm.critic='actor': one of state, latent"),
]


@pytest.mark.parametrize("override,expected", BAD, ids=[b[0] for b in BAD])
def test_bad_values_are_named_with_what_is_allowed(override, expected):
    with pytest.raises(ConfigError) as err:
        validate(make_cfg(override))
    lines = str(err.value).splitlines()
    assert lines[0] == "1 config value is not allowed:"
    assert lines[1].strip().startswith(expected), lines[1]
    key = override.split("=")[0]
    assert f"e.g. {key}=" in lines[1]  # and an example that is allowed


def test_sac_keys_are_checked_too():
    with pytest.raises(ConfigError, match="algo.utd_ratio=0: a number > 0"):
        validate(make_cfg("algo=sac", "algo.utd_ratio=0"))
    with pytest.raises(ConfigError, match="algo.batch_size=0: an integer >= 1"):
        validate(make_cfg("algo=sac", "algo.batch_size=0"))


def test_every_mistake_is_reported_at_once():
    with pytest.raises(ConfigError) as err:
        validate(make_cfg("seed=abc", "env.num_envs=0", "algo.optimizer.lr=-1"))
    assert str(err.value).splitlines()[0] == "3 config values are not allowed:"


@pytest.mark.parametrize("algo", ["ppo", "sac", "ppo_tuned"])
def test_every_shipped_config_is_valid(algo):
    for task, obj, fm in itertools.product(ALL_TASKS, ALL_OBJECTS, ["on", "off"]):
        assert problems(make_cfg(f"task={task}", f"object={obj}", f"algo={algo}", f"fm={fm}")) == [], (task, obj, fm)
    for extra in ("debug=smoke", "synergy=human", "synergy=full20", *(f"experiment={e}" for e in EXPERIMENTS)):
        assert problems(make_cfg(f"algo={algo}", extra)) == [], extra


def test_every_rule_names_a_key_of_the_config():
    """A rule for a key that no config has would check nothing: each one is found in some config."""
    from omegaconf import OmegaConf

    configs = [make_cfg(f"algo={a}") for a in ("ppo", "sac", "tqc", "crossq")] + [make_cfg("fm=on", "synergy=human")]
    for key in RULES:
        assert any(OmegaConf.select(c, key, default="<absent>") != "<absent>" for c in configs), key


def test_train_refuses_a_bad_config_before_building_anything(tmp_path):
    with pytest.raises(ConfigError, match="env.num_envs=0"):
        train(make_cfg("debug=smoke", "env.num_envs=0", f"run_dir={tmp_path}"))
    assert not any(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("recipe", ["train", "experiment"])
def test_recipes_print_the_message_without_a_traceback(recipe, tmp_path):
    args = ["seed=abc", "env.num_envs=0", f"run_dir={tmp_path}"]
    if recipe == "experiment":
        args = ["experiment=exp2_cube", "budget=smoke", f"experiment_dir={tmp_path}", *args[:2]]
    out = run_here(recipe, *args, check=False)
    assert out.returncode == 2, out.stderr[-2000:]
    # Hydra's record of the failed run is in a throwaway directory, not in outputs/ of the clone
    assert (out.hydra_dir / ".hydra" / "overrides.yaml").is_file() and ROOT not in out.hydra_dir.parents
    assert "Traceback" not in out.stderr
    assert f"{recipe}: 2 config values are not allowed:" in out.stderr
    assert "seed='abc': an integer >= 0" in out.stderr and "env.num_envs=0" in out.stderr


def test_torch_threads_defaults_to_the_environment(monkeypatch):
    """``torch_threads``' default is ``$TORCHHAND_TORCH_THREADS`` (the suite sets 1 for its workers),
    null without it; an override wins; a bad value in the variable fails like a bad override."""
    monkeypatch.setenv("TORCHHAND_TORCH_THREADS", "3")
    assert make_cfg().torch_threads == 3 and make_cfg("torch_threads=2").torch_threads == 2
    assert make_cfg("torch_threads=null").torch_threads is None
    monkeypatch.delenv("TORCHHAND_TORCH_THREADS")
    assert make_cfg().torch_threads is None
    with initialize_config_dir(config_dir=str(ROOT / "conf" / "train_fm"), version_base="1.3"):
        assert compose("train_fm").torch_threads is None
    monkeypatch.setenv("TORCHHAND_TORCH_THREADS", "two")
    with pytest.raises(ConfigError, match=r"torch_threads='two'.*TORCHHAND_TORCH_THREADS"):
        validate(make_cfg())
