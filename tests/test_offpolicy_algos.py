"""TQC and CrossQ beside SAC: the CrossQ critic's batch renormalization with its warm-up counter
capped (TorchRL 0.15's grows without end), the configs each loss refuses, and a run of each
through recipes.train that checkpoints, resumes and evaluates as SAC's does."""

import json

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.modules import BatchRenorm1d

from torchhand import make_env
from torchhand.errors import UserError
from torchhand.models import CappedBatchRenorm1d
from torchhand.training import load_checkpoint, load_policy
from torchhand.training.agents import make_agent

from conftest import ROOT, train_here


def _cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["task=stabilize", "run_dir=/tmp/unused", *overrides])


def _env():
    return make_env("stabilize", "cube", num_envs=8, max_steps=20)


def _renormalized_outputs(norm, calls):
    """The norm's output mean on a batch of mean 3 and std 0.5 at each call, its running statistics
    held at (0, 1) (momentum 0): after the warm-up, renormalization maps it back to mean ~3."""
    torch.manual_seed(0)
    x = 3 + 0.5 * torch.randn(256, 1)
    with torch.no_grad():
        return [float(norm(x).mean()) for _ in range(calls)]


def test_the_warm_up_counter_stops_at_warmup_steps_and_the_output_stays_renormalized():
    capped = _renormalized_outputs(CappedBatchRenorm1d(1, momentum=0.0, warmup_steps=4), 16)
    assert capped[:4] == pytest.approx([0.0] * 4, abs=1e-5)  # the warm-up: plain batch normalization
    assert capped[4:] == pytest.approx([capped[4]] * 12, abs=1e-4) and capped[4] == pytest.approx(3.0, abs=0.1)
    # torchrl's own: after two warm-ups the correction doubles, after three it triples
    drifting = _renormalized_outputs(BatchRenorm1d(1, momentum=0.0, warmup_steps=4), 16)
    if drifting[12] == pytest.approx(capped[12], abs=1e-3):
        pytest.fail("torchrl's BatchRenorm1d caps its counter now: CappedBatchRenorm1d can go (docs/algorithms.md)")


def test_crossq_refuses_target_networks_and_an_unnormalized_critic():
    with pytest.raises(UserError, match="algo.target_update=null"):
        make_agent(_cfg("algo=crossq", "+algo.target_update={_target_: torchrl.objectives.SoftUpdate, _partial_: true, eps: 0.99}",
                        "algo.buffer_size=64"), _env(), "state")
    with pytest.raises(UserError, match="batch_renorm"):
        make_agent(_cfg("algo=crossq", "algo.critic.batch_renorm=null", "algo.buffer_size=64"), _env(), "state")


def test_tqc_refuses_dropping_every_quantile():
    with pytest.raises(UserError, match="top_quantiles_to_drop_per_net=25 with algo.critic.out_features=25"):
        make_agent(_cfg("algo=tqc", "algo.loss.top_quantiles_to_drop_per_net=25", "algo.buffer_size=64"), _env(), "state")


def test_the_crossq_critic_is_renormalized_and_tqcs_gives_quantiles():
    crossq = make_agent(_cfg("algo=crossq", "algo.buffer_size=64"), _env(), "state")
    assert sum(isinstance(m, CappedBatchRenorm1d) for m in crossq.qvalue.modules()) == 3 and crossq.target_update is None
    tqc = make_agent(_cfg("algo=tqc", "algo.buffer_size=64"), _env(), "state")
    assert tqc.qvalue.module[-1].out_features == 25 and tqc.target_update is not None


def _run(algo):
    return ["task=stabilize", "object=cube", f"algo={algo}", "debug=smoke", "algo.utd_ratio=0.02", "algo.batch_size=64",
            "algo.init_random_frames=1024", "algo.buffer_size=4096", "total_frames=2048", "eval_episodes=2", "logger=none"]


@pytest.mark.parametrize("algo", ["tqc", "crossq"])
def test_a_run_checkpoints_resumes_with_its_buffer_and_evaluates(algo, tmp_path):
    """As SAC: recipes.train trains, saves last.pt and the replay buffer, resumes with both, and its
    evaluation and load_policy (the zoo's and recipes.evaluate's loader) take the checkpoint."""
    train_here(tmp_path, *_run(algo))
    first = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    out = train_here(tmp_path, *_run(algo), "total_frames=3072", "resume=true")
    assert "empty replay buffer" not in out.stderr
    last = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert first["meta"]["frames"] == 2048 and last["meta"]["frames"] >= 3072 and last["meta"]["algo"] == algo
    moved = [k for k, v in first["modules"]["loss"].items() if v.is_floating_point() and not torch.equal(v, last["modules"]["loss"][k])]
    assert any(k.startswith("qvalue_network_params") for k in moved)
    result = json.loads((tmp_path / "eval.json").read_text())["results"]["cube"]
    assert result["trained"]["episodes"] == result["random"]["episodes"] == 2
    env, policy, payload = load_policy(str(tmp_path / "checkpoints" / "last.pt"))
    with torch.no_grad():
        assert env.rollout(3, policy)["action"].shape[-1] == env.action_spec.shape[-1]
