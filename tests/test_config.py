"""Every config composes with Hydra's compose API and builds its env; _target_ nodes fit their constructors."""

import inspect
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import get_method
from omegaconf import OmegaConf

from torchhand import keys
from torchhand.training.config import fit_budget
from torchhand.training.envs import env_from_cfg

from conftest import ALL_OBJECTS, ALL_SYNERGIES, ALL_TASKS, ROOT

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def make_cfg(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=["run_dir=/tmp/unused", *overrides])


@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("synergy", ALL_SYNERGIES)
@pytest.mark.parametrize("object", ALL_OBJECTS)
@pytest.mark.parametrize("task", ALL_TASKS)
def test_every_combination_composes_and_builds_its_env(task, object, synergy, algo):
    cfg = make_cfg(f"task={task}", f"object={object}", f"synergy={synergy}", f"algo={algo}")
    assert cfg.algo.name == algo and cfg.task.name == task
    env = env_from_cfg(cfg, seed=0, batched=algo == "sac")  # both the batched and the single env
    assert env.observation_spec[keys.STATE].shape[-1] == (249 if task == "rotate" else 245)
    assert env.base_env is not None and env.hand.object == object


@pytest.mark.parametrize("object", ALL_OBJECTS)
@pytest.mark.parametrize("task", ALL_TASKS)
def test_ppo_tuned_composes_and_builds_an_agent_for_every_task_and_object(task, object):
    """algo=ppo_tuned with the settings its study chose: a PPO agent with the tuned values, on
    every task x object; the thesis's algo=ppo keeps its own values."""
    from torchhand.training.agents import PPOAgent, make_agent
    from torchhand.training.envs import policy_keys

    cfg = make_cfg(f"task={task}", f"object={object}", "algo=ppo_tuned", "synergy=full20", "env.num_envs=2", "env.obs_norm=false")
    assert cfg.algo.name == "ppo_tuned" and cfg.algo.agent == "ppo" and cfg.algo.anneal_lr is False
    cfg, _ = fit_budget(cfg)
    env = env_from_cfg(cfg, seed=0)
    agent = make_agent(cfg, env, *policy_keys(cfg))
    assert isinstance(agent, PPOAgent) and agent.optimizer.param_groups[0]["lr"] == pytest.approx(2.434e-4, rel=1e-3)
    assert env.action_spec.shape[-1] == 20
    thesis = make_cfg("algo=ppo")
    assert thesis.algo.optimizer.lr == 3.0e-4 and thesis.algo.loss.entropy_coeff == 0.1 and thesis.algo.epochs == 10


#: recipes.train's defaults per task (conf/train.yaml): the tuned recipe where it was measured better
#: than the thesis's settings at the thesis's budget, seed for seed (explore, lift), the thesis's
#: elsewhere. Each is the experiment run that measured it: the default must be that run's settings.
TRAIN_DEFAULTS = {
    "lift": ("exp2_cube", "lift_full20_drop", ("ppo_tuned_lift", "full20", 32, True)),
    "explore": ("exp2_cube", "explore_study", ("ppo_tuned_explore", "full20", 16, True)),
    "rotate": (None, None, ("ppo", "adhoc", 32, True)),
    "stabilize": (None, None, ("ppo", "adhoc", 32, True)),
}


def _without_names(algo):
    return {k: v for k, v in OmegaConf.to_container(algo).items() if k not in ("name", "agent")}


@pytest.mark.parametrize("task", ALL_TASKS)
def test_recipes_train_defaults_to_the_tuned_recipe_where_it_was_measured_better(task):
    experiment, run, expected = TRAIN_DEFAULTS[task]
    measured = OmegaConf.load(Path(CONF) / "experiment" / f"{experiment}.yaml").plan.runs[run] if run else [f"task={task}"]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        train = compose("train", overrides=["run_dir=/tmp/unused", f"task={task}"])
        thesis = compose("config", overrides=["run_dir=/tmp/unused", f"task={task}"])
        run_cfg = compose("config", overrides=["run_dir=/tmp/unused", *measured])
        picked = compose("train", overrides=["run_dir=/tmp/unused", f"task={task}", "algo=sac", "synergy=human",
                                             "env.num_envs=8", "task.options.weights.drop=-5"])
    assert (train.algo.name, train.synergy.name, train.env.num_envs, train.env.obs_norm) == expected
    # the default is the measured run's recipe: its algo values, action space, hands and reward
    assert _without_names(train.algo) == _without_names(run_cfg.algo)
    assert OmegaConf.to_container(train.synergy) == OmegaConf.to_container(run_cfg.synergy)
    assert OmegaConf.to_container(train.env) == OmegaConf.to_container(run_cfg.env)
    assert OmegaConf.to_container(train.task) == OmegaConf.to_container(run_cfg.task)
    # the experiments' and the tuner's config keeps the thesis's settings for every task
    assert (thesis.algo.name, thesis.synergy.name, thesis.env.num_envs, thesis.env.obs_norm) == ("ppo", "adhoc", 32, True)
    assert thesis.task.options.weights.drop in (-10.0, -20.0)  # eq. 3.5's and stabilize's
    # and what a user picks on the command line wins over either
    assert (picked.algo.name, picked.synergy.name, picked.env.num_envs) == ("sac", "human", 8)
    assert picked.task.options.weights.drop == -5


@pytest.mark.parametrize("object", ALL_OBJECTS)
@pytest.mark.parametrize("task", ALL_TASKS)
def test_fm_on_builds_every_task_and_object(task, object):
    from torchrl.envs.utils import check_env_specs

    cfg = make_cfg(f"task={task}", f"object={object}", "fm=on", "env.num_envs=2")
    env = env_from_cfg(cfg, seed=0)
    check_env_specs(env)
    assert env.observation_spec[keys.LATENT].shape[-1] == 40 + (4 if task == "rotate" else 0)


def _target_nodes(node, path=""):
    if isinstance(node, dict):
        if "_target_" in node:
            yield path, node
        for k, v in node.items():
            yield from _target_nodes(v, f"{path}.{k}" if path else k)


@pytest.mark.parametrize("algo", sorted(p.stem for p in (ROOT / "conf" / "algo").glob("*.yaml")))
def test_target_nodes_match_constructor_signatures(algo):
    cfg = OmegaConf.to_container(make_cfg(f"algo={algo}"), resolve=True)
    nodes = list(_target_nodes(cfg))
    assert nodes, "expected _target_ nodes in the algo config"
    for path, node in nodes:
        target = get_method(node["_target_"])
        params = inspect.signature(target).parameters
        takes_kwargs = any(p.kind is p.VAR_KEYWORD for p in params.values())
        for key in node:
            if key.startswith("_"):
                continue
            assert key in params or takes_kwargs, f"{path}: {node['_target_']} has no argument {key!r}"
            if not takes_kwargs:
                continue
            # **kwargs swallows typos: require the key to be a named parameter all the same.
            assert key in params, f"{path}: {key!r} is not a named argument of {node['_target_']}"


def test_task_defaults_follow_table_4_3():
    frames = {t: make_cfg(f"task={t}").total_frames for t in ALL_TASKS}
    assert frames == {"explore": 1_500_000, "rotate": 800_000, "lift": 700_000, "stabilize": 100_000}
    rotate = make_cfg("task=rotate").task.options
    assert rotate.max_steps == 1000 and rotate.goal_in_state and not rotate.randomize_orientation
    lift = make_cfg("task=lift").task.options
    assert lift.randomize_position and lift.randomize_orientation and lift.max_steps == 100
    ppo = make_cfg("algo=ppo").algo
    assert ppo.loss.entropy_coeff == 0.1 and list(ppo.hidden_sizes) == [256, 256]
    assert make_cfg("algo=sac").algo.buffer_size == 10_000


def test_smoke_config_shrinks_everything():
    cfg = make_cfg("debug=smoke")
    assert cfg.total_frames == 4096 and cfg.eval_episodes == 2


@pytest.mark.parametrize("algo", ["ppo", "sac", "tqc", "crossq"])
def test_short_runs_fit_their_budget(algo):
    cfg, notes = fit_budget(make_cfg(f"algo={algo}", "total_frames=4096"))
    assert cfg.total_frames == 4096
    assert cfg.algo.frames_per_batch <= 2048 and cfg.checkpoint_every <= 4096
    if algo != "ppo":
        assert cfg.algo.init_random_frames <= 1024 and cfg.algo.batch_size <= 1024
    assert cfg.total_frames % cfg.algo.frames_per_batch == 0
    cfg, notes = fit_budget(make_cfg(f"algo={algo}", "total_frames=1000"))
    assert cfg.total_frames % cfg.algo.frames_per_batch == 0 and cfg.total_frames >= 1000


def test_fm_on_with_a_missing_or_wrong_checkpoint_fails_clearly(tmp_path):
    cfg = make_cfg("fm=on", f"fm.checkpoint={tmp_path / 'missing.pt'}")
    with pytest.raises(FileNotFoundError, match="missing.pt.*recipes.train_fm"):
        env_from_cfg(cfg)
    with pytest.raises(ValueError, match="fm.critic='q'"):
        env_from_cfg(make_cfg("fm=on", "fm.critic=q"))


def test_cluster_launchers_compose():
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("config", overrides=["hydra/launcher=slurm"], return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert "SlurmLauncher" in launcher._target_ and launcher.timeout_min == 720 and launcher.cpus_per_task == 4



def test_a_recipe_file_is_read_into_each_group_and_checked(tmp_path):
    """conf/recipe/<task>.yaml: an option name, values on top of the thesis's option or of another,
    task values; anything else is refused with the key and the fix."""
    from torchhand.conf import read_recipe
    from torchhand.errors import UserError

    good = tmp_path / "good.yaml"
    good.write_text("algo: sac\nenv: {num_envs: 8}\nsynergy: {option: full20}\ntask: {options: {max_steps: 50}}\n")
    assert read_recipe(good) == {"algo": {"option": "sac", "values": {}},
                                 "synergy": {"option": "full20", "values": {}},
                                 "env": {"option": "default", "values": {"num_envs": 8}},
                                 "task": {"options": {"max_steps": 50}}}
    unset = tmp_path / "unset.yaml"
    unset.write_text("algo: sac\n")
    assert read_recipe(unset)["synergy"] == {"option": "adhoc", "values": {}}  # the thesis's
    for text, match in [("algos: sac\n", r"unknown recipe key\(s\) \['algos'\]"),
                        ("algo: ppo_tunned\n", r"algo: 'ppo_tunned' is not an option of conf/algo"),
                        ("env: [1, 2]\n", "env is an option of conf/env or a mapping"),
                        ("task: lift\n", "task is a mapping of values"),
                        ("- algo\n", "a recipe is a mapping")]:
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(UserError, match=match):
            read_recipe(bad)


def test_each_shipped_recipe_file_is_what_recipes_train_composes():
    """Every conf/recipe/<task>.yaml reaches recipes.train's config: the algo, synergy and env it
    names, its values and its task values (the measured runs behind them: the test above)."""
    from torchhand.conf import CONF_DIR, read_recipe

    files = sorted((CONF_DIR / "recipe").glob("*.yaml"))
    assert {f.stem for f in files} == {"lift", "explore"}
    for path in files:
        recipe = read_recipe(path)
        with initialize_config_dir(config_dir=CONF, version_base="1.3"):
            cfg = compose("train", overrides=["run_dir=/tmp/unused", f"task={path.stem}"])
        with initialize_config_dir(config_dir=CONF, version_base="1.3"):
            plain = compose("config", overrides=["run_dir=/tmp/unused", f"task={path.stem}",
                                                 *(f"{g}={recipe[g]['option']}" for g in ("algo", "synergy", "env"))])
        for group in ("algo", "synergy", "env"):
            node = OmegaConf.to_container(cfg[group])
            expected = OmegaConf.to_container(OmegaConf.merge(plain[group], recipe[group]["values"]))
            assert node == expected, (path.stem, group)
        assert OmegaConf.to_container(cfg.task) == OmegaConf.to_container(OmegaConf.merge(plain.task, recipe["task"]))
