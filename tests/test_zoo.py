"""The policy zoo: every shipped entry loads and acts, lift-cube beats the random policy, and
checkpoint=zoo:<name> works wherever a checkpoint is taken."""

import json

import pytest
import torch

from torchhand import keys, zoo
from torchhand.training import load_checkpoint, load_policy
from torchhand.training.envs import obs_norm_of
from torchhand.training.evaluate import evaluate_policy

from conftest import run_here, state_tensors, train_here


def test_the_zoo_lists_its_entries_and_names_them_on_a_typo():
    assert "lift-cube" in zoo.available()
    assert set(zoo.metrics()) == set(zoo.available())
    with pytest.raises(ValueError, match="no zoo policy 'lift-cub'; available: .*lift-cube"):
        load_checkpoint("zoo:lift-cub")


@pytest.mark.parametrize("name", zoo.available())
def test_every_entry_loads_small_and_acts_in_its_env(name):
    file = zoo.path(name)
    assert file.stat().st_size < 2 * 2**20
    payload = torch.load(file, weights_only=True)  # plain tensors, numbers and strings only
    assert set(payload["modules"]) <= {"actor", "obs_norm"} and payload["meta"]["zoo"]["name"] == name
    env, policy, _ = load_policy(f"zoo:{name}", seed=0)
    td = env.rollout(20, policy)
    assert torch.isfinite(td["next", keys.REWARD]).all() and td["action"].abs().max() <= 1
    recorded = zoo.metrics()[name]
    assert recorded["task"] == payload["meta"]["task"] and recorded["trained"]["episodes"] >= 100


def test_a_zoo_policy_acts_in_your_own_script_as_recorded():
    """``zoo.load(name)`` gives the policy with the env it was trained for (lift-egg: full20 synergy,
    observation normalization), so a plain ``env.rollout`` reaches the recorded metric: 32
    episodes of lift-egg (recorded 0.901 +- 0.037 over 1000) have a standard error of 0.0066; the
    mean must lie within 3 of them. Without the recorded normalization it scored 0.23; on an env of
    the wrong synergy the actions do not fit at all."""
    lift = zoo.load("lift-egg", num_envs=32)
    assert lift.meta["zoo"]["name"] == "lift-egg" and lift.env.batch_size == torch.Size([32])
    td = lift.env.rollout(100, lift.policy)
    assert td.shape == torch.Size([32, 100])  # one whole episode per hand
    recorded = zoo.metrics()["lift-egg"]["trained"]["metric"]
    se = recorded["std"] / 32**0.5
    assert abs(td["next", "off_palm"].float().mean().item() - recorded["mean"]) <= 3 * se


def test_load_policy_at_the_top_level_takes_paths_and_zoo_names(tmp_path):
    """``torchhand.load_policy``: a run's checkpoint or a zoo name, on another object if asked; the
    frozen normalization stays as loaded while it acts; the old ``policy, meta = zoo.load(...)``
    unpacking still works, with a FutureWarning."""
    import torchhand

    train_here(tmp_path / "run", "task=lift", "object=egg", "debug=smoke", "total_frames=1024", "eval_episodes=1",
               "env.obs_norm=true", "logger=none")
    mine = torchhand.load_policy(tmp_path / "run" / "checkpoints" / "last.pt", object="pen", num_envs=2)
    assert isinstance(mine, torchhand.LoadedPolicy) and mine.meta["object"] == "egg"
    assert mine.env.batch_size == torch.Size([2]) and mine.env.base_env.hand.object == "pen"
    norm = obs_norm_of(mine.env)
    before = state_tensors(norm.state_dict())
    mine.env.rollout(10, mine.policy)
    assert all(torch.equal(state_tensors(norm.state_dict())[k], v) for k, v in before.items())
    with pytest.warns(FutureWarning, match="use its .policy, .env and .meta"):
        policy, meta = zoo.load("lift-cube")
    assert policy is not None and meta["task"] == "lift"
    with pytest.raises(ValueError, match="num_envs=0"):
        torchhand.load_policy("zoo:lift-cube", num_envs=0)


def test_train_checkpoint_zoo_starts_a_run_from_the_shipped_policy(tmp_path):
    """``recipes.train checkpoint=zoo:<name>``: a zoo entry has no critic or optimizer to continue,
    so it starts a new run from the shipped actor as ``init_from=zoo:<name>`` does (with lr=0 the
    actor stays the shipped one)."""
    out = train_here(tmp_path / "run", "task=lift", "object=cube", "debug=smoke", "total_frames=1024", "eval_episodes=1",
                     "checkpoint=zoo:lift-cube", "algo.optimizer.lr=0", "logger=none")
    assert "checkpoint=zoo:lift-cube starts a new run" in out.stdout
    continued = load_checkpoint(tmp_path / "run" / "checkpoints" / "last.pt")["modules"]["actor"]
    shipped = load_checkpoint("zoo:lift-cube")["modules"]["actor"]
    assert all(torch.equal(v, continued[k]) for k, v in shipped.items())


def test_lift_cube_beats_the_random_policy():
    """10 episodes, fixed seed. Recorded over 1000 episodes: 0.761 +- 0.185 off the palm against
    0.037 +- 0.078 for the random policy; the mean of 10 episodes has a standard error of ~0.06, so
    a margin of 0.3 is 7 standard errors inside the recorded gap of 0.72."""
    env, policy, _ = load_policy("zoo:lift-cube", seed=123, episodes=10)
    trained = evaluate_policy(env, policy, 10, "lift")["metric"]["mean"]
    torch.manual_seed(0)
    random = evaluate_policy(env, None, 10, "lift")["metric"]["mean"]
    assert trained >= random + 0.3, (trained, random)


def test_explore_cube_beats_the_random_policy():
    """10 episodes, fixed seed. Recorded over 1000 episodes: 17.92 +- 4.44 distinct orientations
    against 5.64 +- 2.18 for the random policy (20 actuators); the difference of two 10-episode
    means has a standard error of ~1.6, so a margin of 4 is ~5 standard errors inside the
    recorded gap of 12.3."""
    env, policy, _ = load_policy("zoo:explore-cube", seed=123, episodes=10)
    trained = evaluate_policy(env, policy, 10, "explore")["metric"]["mean"]
    torch.manual_seed(0)
    random = evaluate_policy(env, None, 10, "explore")["metric"]["mean"]
    assert trained >= random + 4.0, (trained, random)


@pytest.mark.slow
def test_rotate_cube_reaches_five_goals_per_episode():
    """32 episodes of 1000 steps (one round of 32 hands, ~1 min), fixed seed. Recorded over 200
    episodes: 12.62 +- 3.12 goals per episode; the mean of 32 has a standard error of ~0.55, so 5.0
    (the rotate issue's aim) is ~14 standard errors below the recorded mean and ~90 above the random
    policy's 0.05."""
    env, policy, _ = load_policy("zoo:rotate-cube", seed=123, episodes=32)
    trained = evaluate_policy(env, policy, 32, "rotate")["metric"]["mean"]
    assert trained >= 5.0, trained


def test_zoo_evaluation_goes_to_outputs_zoo_by_default(tmp_path, monkeypatch):
    """PROVENANCE.md's recompute commands (no out=): the results land in outputs/zoo/<name>/,
    made if missing, never in the installed package."""
    monkeypatch.chdir(tmp_path)
    run_here("evaluate", "checkpoint=zoo:lift-cube", "episodes=2")
    assert json.loads((tmp_path / "outputs" / "zoo" / "lift-cube" / "eval.json").read_text())["results"]["cube"]["trained"]["episodes"] == 2


def test_zoo_checkpoints_in_the_recipes(tmp_path):
    out = run_here("evaluate", "checkpoint=zoo:lift-cube", "episodes=2", f"out={tmp_path / 'eval.json'}")
    assert "policy trained on cube" in out.stdout
    assert json.loads((tmp_path / "eval.json").read_text())["results"]["cube"]["trained"]["episodes"] == 2
    # continue training from it (a new run: the actor and obs normalization come from the zoo)
    train_here(tmp_path / "more", "task=lift", "object=cube", "debug=smoke", "total_frames=1024", "eval_episodes=1",
               "init_from=zoo:lift-cube", "algo.optimizer.lr=0", "logger=none")
    continued = load_checkpoint(tmp_path / "more" / "checkpoints" / "last.pt")["modules"]["actor"]
    shipped = load_checkpoint("zoo:lift-cube")["modules"]["actor"]
    assert all(torch.equal(v, continued[k]) for k, v in shipped.items())
    run_here("collect", f"out={tmp_path / 'data'}", "policy=zoo:lift-cube", "objects=[cube]", "frames=64", "progress=false")


def test_export_ships_the_actor_with_its_normalization_and_acts_as_the_run(tmp_path):
    """``torchhand.zoo.export``: the entry holds the run's actor and its observation statistics (a
    policy fed observations normalized by other statistics acts differently), loads with
    ``weights_only=True``, and gives the run's own actions on the same episode."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    train_here(tmp_path / "run", "task=lift", "object=egg", "debug=smoke", "total_frames=1024", "eval_episodes=1",
               "env.obs_norm=true", "logger=none")
    ckpt = tmp_path / "run" / "checkpoints" / "last.pt"
    file = zoo.export(ckpt, "mine", evaluation={"episodes": 1}, out_dir=tmp_path / "zoo")
    shipped, saved = torch.load(file, weights_only=True), load_checkpoint(ckpt)
    assert set(shipped["modules"]) == {"actor", "obs_norm"}
    assert json.loads((tmp_path / "zoo" / "metrics.json").read_text()) == {"mine": {"episodes": 1}}

    ours, theirs = state_tensors(shipped["modules"]), state_tensors(saved["modules"]["obs_norm"], "obs_norm.")
    assert {k: v for k, v in ours.items() if k.startswith("obs_norm.")}.keys() == theirs.keys()
    assert all(torch.equal(ours[k], v) for k, v in theirs.items())
    actions = []
    for source in (ckpt, file):
        env, policy, _ = load_policy(source, seed=5)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            actions.append(env.rollout(10, policy)["action"])
    assert torch.equal(*actions)


@pytest.mark.slow
@pytest.mark.parametrize("name", zoo.available())
def test_recorded_metrics_match_a_re_evaluation(name):
    """The recorded evaluation, recomputed the way PROVENANCE.md says: within 3 standard errors."""
    recorded = zoo.metrics()[name]
    n = recorded["trained"]["episodes"]
    env, policy, payload = load_policy(f"zoo:{name}", seed=recorded["eval_seed"], episodes=n)
    again = evaluate_policy(env, policy, n, recorded["task"])["metric"]
    se = recorded["trained"]["metric"]["std"] / n**0.5
    assert abs(again["mean"] - recorded["trained"]["metric"]["mean"]) <= 3 * se + 1e-9
