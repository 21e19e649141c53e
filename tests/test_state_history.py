"""The state's optional history: the previous step's targets (``prev_action``) and the joint angles
of the last k steps (``joint_history``), read back out of ``state`` by the layout."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs, step_mdp

from torchhand import keys, make_env
from torchhand.errors import UserError
from torchhand.transforms import state_layout_of


def _part(env, td, key):
    """``key``'s slice of ``td["state"]``, found from the env's layout."""
    start = 0
    for name, width in state_layout_of(env):
        if name == key:
            return td[keys.STATE][..., start:start + width]
        start += width
    raise KeyError(key)


def test_the_state_carries_the_last_k_joint_angles_oldest_first_and_the_last_targets():
    env = make_env("rotate", "cube", num_envs=2, seed=0, prev_action=True, joint_history=3)
    assert [k for k, _ in state_layout_of(env)][4:7] == [keys.JOINT_POS_HISTORY, keys.JOINT_VEL, keys.APPLIED_ACTION]
    td = env.reset()
    history = _part(env, td, keys.JOINT_POS_HISTORY)
    assert history.shape[-1] == 72
    for i in range(3):  # at reset, padded with the reset's own angles
        torch.testing.assert_close(history[..., 24 * i:24 * (i + 1)], td[keys.JOINT_POS])
    angles = [td[keys.JOINT_POS]] * 3  # the padding
    for _ in range(3):
        td = env.rand_step(td)
        nxt = td["next"]
        angles.append(nxt[keys.JOINT_POS])
        torch.testing.assert_close(_part(env, nxt, keys.JOINT_POS_HISTORY), torch.cat(angles[-3:], -1))
        # the targets the physics received this step: where the next relative step starts from
        torch.testing.assert_close(_part(env, nxt, keys.APPLIED_ACTION), nxt[keys.APPLIED_ACTION])
        td = step_mdp(td)
    assert not torch.equal(angles[-1], angles[-2])  # the angles moved, so the slices are told apart


def test_a_partial_reset_restarts_the_reset_hands_history_only():
    env = make_env("rotate", "cube", num_envs=2, seed=0, joint_history=2)
    td = env.reset()
    for _ in range(2):
        td = step_mdp(env.rand_step(td))
    before = _part(env, td, keys.JOINT_POS_HISTORY).clone()
    td["_reset"] = torch.tensor([[True], [False]])
    td = env.reset(td)
    after = _part(env, td, keys.JOINT_POS_HISTORY)
    torch.testing.assert_close(after[1], before[1])
    torch.testing.assert_close(after[0], td[keys.JOINT_POS][0].repeat(2))


def test_specs_hold_with_the_history_batched_and_single():
    for num_envs in (None, 3):
        check_env_specs(make_env("lift", "egg", num_envs=num_envs, seed=0, prev_action=True, joint_history=3))


def test_the_default_state_is_the_thesis_one():
    assert state_layout_of(make_env("lift", "cube"))[4] == (keys.JOINT_POS, 24)
    assert sum(w for _, w in state_layout_of(make_env("lift", "cube", prev_action=True, joint_history=3))) == 245 + 48 + 20


@pytest.mark.parametrize(("option", "value"), [("joint_history", 0), ("joint_history", 2.5), ("joint_history", True),
                                                ("prev_action", "yes")])
def test_bad_history_options_say_what_they_take(option, value):
    with pytest.raises(UserError, match=option):
        make_env("lift", "cube", **{option: value})
