"""Continuing from a checkpoint continues from its weights: ``resume=true``, ``checkpoint=`` and
``init_from=`` load what was saved, shown on the evaluation and on the weights themselves."""

import json
import shutil

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchhand import keys
from torchhand.training import load_checkpoint
from torchhand.training.agents import make_agent
from torchhand.training.envs import env_from_cfg, policy_keys

from conftest import ROOT, train_here

SMOKE = ["task=lift", "object=egg", "debug=smoke", "total_frames=2048", "eval_episodes=4", "algo.frames_per_batch=512"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A short PPO run: its checkpoint, its end-of-training evaluation."""
    run_dir = tmp_path_factory.mktemp("source")
    train_here(run_dir, *SMOKE)
    return run_dir


def _trained_eval(run_dir):
    return json.loads((run_dir / "eval.json").read_text())["results"]["egg"]["trained"]


def _weights(checkpoint, module):
    return load_checkpoint(checkpoint)["modules"][module]


def test_training_moved_the_weights_away_from_their_initialization(trained, tmp_path):
    """The premise of the tests below: the saved policy is not the one a fresh run starts from
    (a fresh run of the same seed starts from the same initialization; with lr = 0 it stays there)."""
    fresh = tmp_path / "fresh"
    train_here(fresh, *SMOKE, "algo.optimizer.lr=0", "total_frames=512")
    moved = [not torch.equal(a, b) for a, b in zip(_weights(trained / "checkpoints" / "last.pt", "actor").values(),
                                                    _weights(fresh / "checkpoints" / "last.pt", "actor").values())]
    assert all(moved)
    assert _trained_eval(fresh) != _trained_eval(trained)


def test_resume_evaluates_the_saved_policy(trained, tmp_path):
    """A run resumed at its final frame count trains no further: its evaluation must be the saved
    policy's, number for number (same evaluation seed, same frozen obs normalization)."""
    again = tmp_path / "resumed"
    shutil.copytree(trained, again)
    (again / "eval.json").unlink()
    train_here(again, *SMOKE, "resume=true")
    assert _trained_eval(again) == _trained_eval(trained)
    # checkpoint=PATH continues that checkpoint the same way (into its own run directory)
    (again / "eval.json").unlink()
    train_here(tmp_path / "unused", *SMOKE, f"checkpoint={again / 'checkpoints' / 'last.pt'}")
    assert _trained_eval(again) == _trained_eval(trained)


def test_resume_continues_the_optimizer_and_the_weights(trained, tmp_path):
    """Resumed with lr = 0 to a larger budget, the weights stay exactly the saved ones (a run that
    ignored the checkpoint would hold its fresh initialization) and the frame count goes on."""
    again = tmp_path / "resumed"
    shutil.copytree(trained, again)
    train_here(again, *SMOKE, "resume=true", "total_frames=3072", "algo.optimizer.lr=0")
    last = load_checkpoint(again / "checkpoints" / "last.pt")
    assert last["meta"]["frames"] == 3072
    saved = load_checkpoint(trained / "checkpoints" / "last.pt")
    for module in ("actor", "critic"):
        for name, value in saved["modules"][module].items():
            assert torch.equal(last["modules"][module][name], value), (module, name)
    # Adam's state came along too: its step count went on from the saved one
    steps = lambda p: next(iter(p["optimizers"]["optimizer"]["state"].values()))["step"].item()  # noqa: E731
    assert steps(last) > steps(saved) > 0


def test_a_resumed_run_anneals_its_learning_rate_on_the_whole_runs_frames(trained, tmp_path):
    """PPO's learning rate falls linearly to 0 over the run, ``lr0 * (1 - frames / total_frames)``,
    the frames counted from the run's start: a run resumed at 2048 frames trains its batch ending
    at 2560 of 3072 frames at a sixth of lr0, as the uninterrupted run would (counting from the
    resume, it would train at five sixths, and end the run at a third of lr0 instead of 0)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    again = tmp_path / "resumed"
    shutil.copytree(trained, again)
    train_here(again, *SMOKE, "resume=true", "total_frames=3072")
    lr0 = float(OmegaConf.load(trained / ".hydra" / "config.yaml").algo.optimizer.lr)
    acc = EventAccumulator(str(again), size_guidance={"scalars": 0})
    acc.Reload()
    logged = {e.step: e.value for e in acc.Scalars("loss/lr")}
    for frames in (2560, 3072):
        assert logged[frames] == pytest.approx(lr0 * (1 - frames / 3072), rel=1e-5, abs=1e-12), (frames, logged)


def test_init_from_starts_from_the_saved_weights(trained, tmp_path):
    """init_from= (a curriculum's next period) starts a new run from the saved policy: with lr = 0
    its weights are exactly the source's; its optimizer starts afresh and its frames from 0."""
    ckpt = trained / "checkpoints" / "last.pt"
    new = tmp_path / "next"
    train_here(new, *SMOKE, f"init_from={ckpt}", "object=pen", "total_frames=512", "algo.optimizer.lr=0")
    last = load_checkpoint(new / "checkpoints" / "last.pt")
    assert last["meta"]["frames"] == 512 and last["meta"]["object"] == "pen"
    saved = load_checkpoint(ckpt)
    for module in ("actor", "critic"):
        for name, value in saved["modules"][module].items():
            assert torch.equal(last["modules"][module][name], value), (module, name)
    steps = lambda p: next(iter(p["optimizers"]["optimizer"]["state"].values()))["step"].item()  # noqa: E731
    assert steps(last) < steps(saved)  # a fresh optimizer: only this run's own steps


@pytest.mark.parametrize("algo", ["ppo_tuned", "sac"])  # the rates that no schedule resets at each update
def test_a_resume_keeps_the_configs_learning_rate_and_the_checkpoints_moments(algo):
    """torch's Optimizer.load_state_dict brings back the saved learning rate; a resume with
    algo.optimizer.lr changed must train at the new one (the moments and step count still continue)."""
    from torchhand import make_env
    from torchhand.training.agents import make_agent
    from torchhand.training.policy import load_policy_into

    saved_agent = make_agent(_compose(f"algo={algo}", "algo.optimizer.lr=1e-3", "algo.compile=false"),
                             make_env("lift", "cube", num_envs=2), "state")
    for opt in saved_agent.optimizers().values():  # a step's worth of moments to carry over
        for group in opt.param_groups:
            for p in group["params"]:
                opt.state[p] = {"step": torch.tensor(7.0), "exp_avg": torch.ones_like(p), "exp_avg_sq": torch.ones_like(p)}
    payload = {"modules": {n: m.state_dict() for n, m in saved_agent.modules().items()},
               "optimizers": {n: o.state_dict() for n, o in saved_agent.optimizers().items()}}
    env = make_env("lift", "cube", num_envs=2)
    agent = make_agent(_compose(f"algo={algo}", "algo.optimizer.lr=0", "algo.compile=false"), env, "state")
    load_policy_into(payload, agent, env, with_optimizers=True)
    for opt in agent.optimizers().values():
        assert all(group["lr"] == 0 for group in opt.param_groups)
        assert all(state["step"].item() == 7 for state in opt.state.values())


def test_init_from_a_policy_of_other_layer_sizes_says_which_algo_to_use(trained, tmp_path):
    out = train_here(tmp_path, *SMOKE, f"init_from={trained / 'checkpoints' / 'last.pt'}", "algo.hidden_sizes=[64,64]",
                     "total_frames=512", check=False)
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert "other layer sizes" in out.stderr and "hidden sizes [256, 256]" in out.stderr and "algo.hidden_sizes=[256,256]" in out.stderr


def test_a_resume_with_another_recipe_names_the_overrides_that_continue_the_run(trained, tmp_path):
    """A resume composes its config afresh, so a changed default (recipes.train's per-task recipe)
    would change the run under it, loudly (another action size) or silently (another entropy
    bonus on the same networks, another normalization or reward weight): it refuses, naming the
    overrides to pass."""
    saved = load_checkpoint(trained / "checkpoints" / "last.pt")["meta"]
    other_synergy = "human" if saved["synergy"] != "human" else "adhoc"
    again = tmp_path / "resumed"
    shutil.copytree(trained, again)
    before = (again / "checkpoints" / "last.pt").read_bytes()
    drop = OmegaConf.create(saved["config"]).task.options.weights.drop
    hands = OmegaConf.create(saved["config"]).env.num_envs
    out = train_here(again, *SMOKE, "resume=true", "total_frames=3072", f"synergy={other_synergy}", "env.obs_norm=false",
                     "task.options.weights.drop=-99", f"env.num_envs={hands + 1}", "env.obs_norm_decay=1.0", check=False)
    assert out.returncode != 0 and "Traceback" not in out.stderr, out.stderr[-2000:]
    assert "env.obs_norm_decay=0.9999" in out.stderr, out.stderr[-2000:]
    assert f"synergy={saved['synergy']}" in out.stderr and "env.obs_norm=true" in out.stderr, out.stderr[-2000:]
    assert f"env.num_envs={hands}" in out.stderr, out.stderr[-2000:]
    assert f"task.options.weights.drop={drop}" in out.stderr, out.stderr[-2000:]
    assert (again / "checkpoints" / "last.pt").read_bytes() == before  # nothing was written
    # another algo config of the same networks (ppo_tuned's sizes set to the saved ones) is caught too
    out = train_here(again, *SMOKE, "resume=true", "algo=ppo_tuned", "algo.hidden_sizes=[256,256]", check=False)
    assert out.returncode != 0 and f"algo={saved['algo']}" in out.stderr, out.stderr[-2000:]
    # the named overrides continue it
    train_here(again, *SMOKE, "resume=true", "total_frames=3072", f"synergy={saved['synergy']}", "env.obs_norm=true")
    assert load_checkpoint(again / "checkpoints" / "last.pt")["meta"]["frames"] == 3072


# --- fm=on: what the actor and the critic read ------------------------------------------------
def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["run_dir=/tmp/unused", "env.num_envs=2", *overrides])


@pytest.mark.parametrize("critic", ["state", "latent"])
def test_fm_on_feeds_the_latent_to_the_actor(critic):
    cfg = _compose("task=lift", "object=egg", "fm=on", f"fm.critic={critic}")
    env = env_from_cfg(cfg, seed=0)
    agent = make_agent(cfg, env, *policy_keys(cfg))
    assert agent.actor.in_keys == [keys.LATENT]
    assert agent.critic.in_keys == [keys.LATENT if critic == "latent" else keys.STATE]
    td = env.reset()
    latent = td[keys.LATENT].clone().requires_grad_(True)
    state = td[keys.STATE].clone().requires_grad_(True)
    inputs = TensorDict({keys.LATENT: latent, keys.STATE: state}, batch_size=td.batch_size)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = agent.actor(inputs.clone())
    (out["loc"].sum() + agent.critic(inputs.clone())["state_value"].sum()).backward()
    # the gradient reaches the latent from the actor; the state only if the critic reads it
    assert latent.grad is not None and latent.grad.abs().sum() > 0
    if critic == "latent":
        assert state.grad is None
    else:
        assert state.grad is not None and state.grad.abs().sum() > 0
    # and the action depends on the latent only
    moved = inputs.clone()
    moved[keys.STATE] = moved[keys.STATE] + 5.0
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        assert torch.equal(agent.actor(inputs.clone())[keys.ACTION], agent.actor(moved)[keys.ACTION])


# --- SAC: the replay buffer comes back with the weights -----------------------------------------
SAC = ["task=stabilize", "object=cube", "algo=sac", "debug=smoke", "algo.utd_ratio=0.05", "algo.init_random_frames=1024",
       "algo.buffer_size=4096", "total_frames=2048", "eval_episodes=2"]


def _replay(run_dir):
    return torch.load(run_dir / "checkpoints" / "replay.pt", map_location="cpu", weights_only=True)


def _rows(saved):
    return TensorDict.from_dict(saved["buffer"]["_storage"]["_storage"], auto_batch_size=True, batch_dims=1)


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory):
    """A short SAC run (2048 frames, 2 batches) whose checkpoints hold its replay buffer."""
    run_dir = tmp_path_factory.mktemp("sac")
    train_here(run_dir, *SAC)
    return run_dir


def test_sac_resume_refills_the_replay_buffer(sac_run, tmp_path):
    """A resumed SAC run goes on with the transitions it had collected: the buffer saved beside
    last.pt is loaded, its rows kept in place and the new ones written after them (an empty-buffer
    resume would count 2048 writes and hold the new rows first)."""
    shutil.copytree(sac_run, tmp_path / "run")
    run_dir = tmp_path / "run"
    saved = _replay(run_dir)
    assert saved["frames"] == 2048 and saved["buffer"]["_writer"]["_write_count"] == 2048
    before = _rows(saved)[:2048]
    out = train_here(run_dir, *SAC, "total_frames=4096", "resume=true")
    assert "empty replay buffer" not in out.stderr
    after = _replay(run_dir)
    assert after["frames"] == 4096 and after["buffer"]["_writer"]["_write_count"] == 4096
    rows = _rows(after)
    for key in before.keys(include_nested=True, leaves_only=True):
        assert torch.equal(rows[:2048][key], before[key]), key
    assert not torch.equal(rows[2048:3072]["state"], before["state"][:1024])  # new transitions, not a copy


@pytest.mark.slow  # the refusal itself is test_load_replay_refuses_what_it_cannot_use (no process)
def test_sac_resume_with_another_runs_buffer_warns_and_goes_on(sac_run, tmp_path):
    """A buffer that is not last.pt's (a kill between the two writes) is not loaded: the run says
    so and continues on an empty buffer."""
    shutil.copytree(sac_run, tmp_path / "run")
    run_dir = tmp_path / "run"
    path = run_dir / "checkpoints" / "replay.pt"
    torch.save({**_replay(run_dir), "frames": 1024}, path)
    out = train_here(run_dir, *SAC, "total_frames=4096", "resume=true")
    assert "resuming at 2048 frames with an empty replay buffer" in out.stderr and "saved at 1024 frames" in out.stderr
    assert _replay(run_dir)["buffer"]["_writer"]["_write_count"] == 2048  # only this run's batches


def test_load_replay_refuses_what_it_cannot_use(tmp_path):
    """No file, a truncated one, one of other frames, one that is no buffer: ``(None, why)``."""
    from torchhand.training.checkpoint import load_replay, save_replay

    path = tmp_path / "replay.pt"
    assert load_replay(path, 10) == (None, f"no replay buffer was saved ({path} is missing)")
    save_replay(path, 10, {"_writer": {"_cursor": 3}})
    assert load_replay(path, 10) == ({"_writer": {"_cursor": 3}}, None)
    assert load_replay(path, 11)[1] == f"{path} was saved at 10 frames, the checkpoint at 11"
    path.write_bytes(path.read_bytes()[:40])
    assert load_replay(path, 10)[0] is None and "is unreadable" in load_replay(path, 10)[1]
    torch.save({"frames": 10}, path)
    assert load_replay(path, 10) == (None, f"{path} is not a torchhand replay buffer")
    assert not list(tmp_path.glob(".*.tmp"))  # the atomic write left no temp file
