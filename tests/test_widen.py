"""init_widen=true: a run starts from a policy of fewer action inputs (adhoc -> adhoc_wrist); the
old inputs act as before, the new ones start at a zero mean; what cannot be widened is refused."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchhand import keys, make_env
from torchhand.checkpoint_io import CheckpointMismatch
from torchhand.training import load_checkpoint, make_agent
from torchhand.training.algo_config import PPOConfig
from torchhand.training.widen import env_inputs, widen_payload

from conftest import train_here

SMOKE = ("debug=smoke", "task=rotate", "object=cube")


@pytest.fixture(scope="module")
def adhoc_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("adhoc")
    train_here(run, *SMOKE, "synergy=adhoc", "eval_episodes=1")
    return run / "checkpoints" / "last.pt"


def _actor_out(actor, td):
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        out = actor(td.clone())
    return out["loc"], out["scale"]


def test_the_widened_actor_acts_as_the_old_one_and_holds_the_new_inputs(adhoc_run):
    payload = load_checkpoint(adhoc_run)
    env7, env9 = (make_env("rotate", "cube", num_envs=3, seed=0, synergy=s) for s in ("adhoc", "adhoc_wrist"))
    old, new = (make_agent(PPOConfig(), e, keys.STATE) for e in (env7, env9))
    old.actor.load_state_dict(payload["modules"]["actor"])
    wide = widen_payload(payload, env_inputs(env9), object="cube")
    new.actor.load_state_dict(wide["modules"]["actor"])
    assert wide["meta"]["action_dim"] == 9 and payload["meta"]["action_dim"] == 7  # the loaded payload is not changed
    td = env7.reset()
    td2 = td.clone()
    td2[keys.STATE] = td[keys.STATE] + torch.randn_like(td[keys.STATE])  # another state
    (loc7, scale7), (loc9, scale9) = _actor_out(old.actor, td), _actor_out(new.actor, td)
    assert torch.allclose(loc9[..., :7], loc7, atol=1e-6) and torch.allclose(scale9[..., :7], scale7, atol=1e-6)
    assert torch.equal(loc9[..., 7:], torch.zeros_like(loc9[..., 7:]))  # the wrist: a zero delta, held
    _, scale9b = _actor_out(new.actor, td2)
    assert torch.allclose(scale9[..., 7:], scale9b[..., 7:])  # a constant exploration scale
    assert torch.allclose(scale9[..., 7:], torch.full_like(scale9[..., 7:], 0.05), atol=1e-4)  # a quiet start


def test_a_run_widens_only_when_asked_and_only_to_a_set_that_contains_the_old(adhoc_run, tmp_path):
    out = train_here(tmp_path / "no", *SMOKE, "synergy=adhoc_wrist", f"init_from={adhoc_run}", check=False)
    assert out.returncode != 0 and "init_widen=true" in out.stderr, out.stderr[-1500:]
    train_here(tmp_path / "yes", *SMOKE, "synergy=adhoc_wrist", f"init_from={adhoc_run}", "init_widen=true", "eval_episodes=1")
    assert (tmp_path / "yes" / "checkpoints" / "last.pt").is_file()
    with pytest.raises(CheckpointMismatch, match="not all among"):
        widen_payload(load_checkpoint(adhoc_run), ("robot0:A_WRJ1", "robot0:A_WRJ0"), object="cube")
