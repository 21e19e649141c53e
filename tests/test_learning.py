"""Training learns: a short PPO and a short SAC run change their weights and beat the random policy.

The setting is lift on the egg (100-step episodes, ad hoc synergies, relative control), with the
learning rate raised and the entropy bonus off so that a few minutes of CPU are enough; the task
and its reward are the thesis's. Measured on the project's 2-core machine with these exact
commands (64 evaluation episodes per policy, deterministic trained policy), share of steps off
the palm, trained vs random:

- PPO, 49,152 frames (~70 s): seed 0 0.42 vs 0.035, seed 1 0.37 vs 0.065, seed 2 0.52 vs 0.025.
- SAC, 24,576 frames (~90 s): seed 0 0.29 vs 0.044, seed 1 0.215 vs 0.037, seed 2 0.34 vs 0.043.
- SAC with target_entropy from one hand's spec (cdca304), seed 0, 2026-12-21: 0.389 vs 0.054 on
  mujoco 3.17, 0.259 vs 0.065 on mujoco 4.2; either policy scores the same on the other version's
  physics, which differs only at collision tolerance: the runs part like two seeds (pyproject.toml's
  mujoco comment).

The margins asserted (trained >= random + 0.15 for PPO, + 0.08 for SAC, and a higher episode
reward) are at most half of the smallest measured gap (0.30 and 0.18), and 3-4 standard errors
of a trained mean over 64 episodes (per-episode std 0.22-0.29). A policy that never learned acts like the
initialization (near-zero deltas, the egg stays on the palm: 0.0 off the palm). The runs are
deterministic for a given seed and thread count, so the test is not flaky on one machine; the
margin is what keeps it safe across machines.
"""

import json

import pytest
import torch

from torchhand.training import load_checkpoint

from conftest import train_here

# the thesis's action space and reward whatever recipes.train's lift default is (conf/train.yaml)
COMMON = ["task=lift", "object=egg", "env=default", "synergy=adhoc", "task.options.weights.drop=-10.0", "debug=smoke", "eval_episodes=64", "logger=none", "torch_threads=1", "seed=0"]
PPO = [*COMMON, "algo=ppo", "total_frames=49152", "checkpoint_every=24576", "algo.optimizer.lr=3e-3",
       "algo.loss.entropy_coeff=0", "algo.minibatch_size=256"]
SAC = [*COMMON, "algo=sac", "total_frames=24576", "checkpoint_every=12288", "algo.init_random_frames=2048",
       "algo.utd_ratio=0.125", "algo.optimizer.lr=1e-3"]
MARGIN = {"ppo": 0.15, "sac": 0.08}


# SAC's run is in -m slow (~90 s idle, the longest of the default run): the default run keeps PPO's,
# and SAC's update, loss and buffer paths in the smoke, resume and compile tests
@pytest.fixture(scope="module", params=["ppo", pytest.param("sac", marks=pytest.mark.slow)])
def learned(request, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp(request.param)
    train_here(run_dir, *(PPO if request.param == "ppo" else SAC))
    return request.param, run_dir


def test_training_changes_every_network(learned):
    """Between the middle and the end of the run every trained network moved: the optimizers step."""
    algo, run_dir = learned
    ckpts = sorted((run_dir / "checkpoints").glob("frames_*.pt"))
    assert len(ckpts) == 2
    middle, end = (load_checkpoint(p)["modules"] for p in ckpts)
    if algo == "ppo":
        trained = {"actor": middle["actor"], "critic": middle["critic"]}
    else:  # the loss module holds the Q networks, their targets (which follow them) and log(alpha)
        learned = ("qvalue_network_params.", "target_qvalue_network_params.", "log_alpha")
        trained = {"actor": middle["actor"], "loss": {k: v for k, v in middle["loss"].items() if k.startswith(learned)}}
        assert len(trained["loss"]) == 13  # 6 Q tensors, 6 target tensors, log(alpha)
    for module, state in trained.items():
        for name, value in state.items():
            assert not torch.equal(value, end[module][name]), (module, name)


def test_trained_policy_beats_the_random_one(learned):
    algo, run_dir = learned
    result = json.loads((run_dir / "eval.json").read_text())["results"]["egg"]
    trained, random = result["trained"], result["random"]
    assert trained["episodes"] == random["episodes"] == 64
    assert trained["metric"]["mean"] >= random["metric"]["mean"] + MARGIN[algo], (trained["metric"], random["metric"])
    assert trained["episode_reward"]["mean"] > random["episode_reward"]["mean"]
