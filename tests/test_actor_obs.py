"""An asymmetric actor-critic (``env.actor_obs``): the actor reads some entries of the state
(``actor_state``, StateSelect), the critic all of it; trained, checkpointed and reloaded as a user
runs it, and refused where it cannot work."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchhand import keys, make_env
from torchhand.training import load_checkpoint, load_policy
from torchhand.transforms import StateSelect, state_layout_of

from conftest import train_here

PROPRIO = ["touch", "touch_prev", "joint_pos", "joint_vel", "goal_quat"]  # no object pose or velocity


def test_the_actor_state_is_the_named_entries_of_the_state_in_the_order_given():
    env = make_env("rotate", "cube", num_envs=2, seed=0)
    env.append_transform(StateSelect(state_layout_of(env), ["goal_quat", "touch"]))
    check_env_specs(env)
    td = env.rand_step(env.reset())["next"]
    state = td[keys.STATE]  # touch 0:92, touch_prev, object_pose 184:191, object_vel, joint_pos, joint_vel, goal_quat 245:249
    torch.testing.assert_close(td[keys.ACTOR_STATE], torch.cat([state[..., 245:249], state[..., :92]], -1))
    torch.testing.assert_close(td[keys.ACTOR_STATE][..., :4], td[keys.GOAL_QUAT])


@pytest.mark.parametrize("entries, phrase", [(["object_speed"], "['object_speed'] are not in it"),
                                             (["touch", "touch"], "an entry is named twice"),
                                             ([], "name at least one")])
def test_a_bad_selection_names_the_state_entries(entries, phrase):
    env = make_env("rotate", "cube", seed=0)
    with pytest.raises(ValueError, match=r"actor_obs=.*entries of the state, each once") as err:
        StateSelect(state_layout_of(env), entries)
    assert phrase in str(err.value) and "goal_quat" in str(err.value)


def test_recipes_train_gives_the_actor_the_selection_and_the_critic_the_state(tmp_path):
    train_here(tmp_path, "task=rotate", f"env.actor_obs=[{','.join(PROPRIO)}]", "debug=smoke", "total_frames=2048",
               "eval_episodes=2")
    payload = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    first = lambda sd: next(v for k, v in sd.items() if k.endswith("weight"))  # noqa: E731
    assert first(payload["modules"]["actor"]).shape[-1] == 92 + 92 + 24 + 24 + 4
    assert first(payload["modules"]["critic"]).shape[-1] == 249
    assert payload["meta"]["obs_key"] == keys.ACTOR_STATE and payload["meta"]["actor_obs"] == PROPRIO
    # reloaded as a user does: the env is rebuilt with the selection, and the policy acts on it
    env, policy, _ = load_policy(tmp_path / "checkpoints" / "last.pt", seed=1)
    td = env.rollout(5, policy)
    assert td[keys.ACTOR_STATE].shape[-1] == 236 and torch.isfinite(td[keys.ACTION]).all()


@pytest.mark.parametrize("extra, phrase", [(["env.actor_obs=[object_speed]"], "env.actor_obs=['object_speed']"),
                                           (["fm=on", "env.actor_obs=[touch]"], "with fm=on"),
                                           (["algo=sac", "algo.her=future", "task.options.weights.key_orientation=0",
                                             "env.actor_obs=[touch,goal_quat]"], "algo.her with env.actor_obs")])
def test_recipes_train_refuses_what_cannot_work_naming_it(tmp_path, extra, phrase):
    out = train_here(tmp_path, "task=rotate", "debug=smoke", *extra, check=False)
    assert out.returncode == 2 and phrase in out.stderr and "Traceback" not in out.stderr, out.stderr[-2000:]
