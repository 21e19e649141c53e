"""Reward terms and tasks on hand-computed cases (scripted observations, no physics)."""

import math

import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from torchhand import keys
from torchhand.envs import hand_model
from torchhand.geometry import quat_angle, quat_from_axis_angle, quat_mul
from torchhand.tasks import TASKS, ExploreTask, LiftTask, RotateTask, StabilizeTask, make_task, rewards
from torchhand.testing import RecordingEnv

HAND = hand_model("cube")
IDENTITY = torch.tensor([1.0, 0.0, 0.0, 0.0])


def turn(axis, degrees, q=IDENTITY):
    return quat_mul(quat_from_axis_angle(axis, torch.tensor(math.radians(degrees))), q)


def pose(quat=IDENTITY, height=None):
    p = torch.zeros(7)
    p[2] = HAND.rest_height if height is None else height
    p[3:] = quat
    return p


class Scripted:
    """A task over RecordingEnv whose next observations the test sets."""

    def __init__(self, task, batch_size=(), rest_ctrl=None):
        self.raw = RecordingEnv(HAND, batch_size=batch_size, rest_ctrl=rest_ctrl)
        self.env = TransformedEnv(self.raw, task)
        self.task = task

    def reset(self, **obs):
        self.raw.overrides = dict(obs)
        self.td = self.env.reset()
        return self.td

    def step(self, action=None, **obs):
        self.raw.overrides = dict(obs)
        self.td["action"] = torch.zeros(self.env.action_spec.shape) if action is None else action
        out = self.env.step(self.td)
        self.td = out["next"].clone()
        return out["next"]


# --- pure terms ---------------------------------------------------------------------------------
def test_dropped_threshold():
    z = torch.tensor([HAND.rest_height, HAND.rest_height - HAND.drop_threshold + 1e-4, HAND.rest_height - HAND.drop_threshold - 1e-4])
    assert rewards.dropped(z, HAND.rest_height, HAND.drop_threshold).tolist() == [False, False, True]


def test_orientation_bins_canonical_sign_and_rounding():
    q = turn("x", 60)
    assert rewards.orientation_bin(q) == rewards.orientation_bin(-q)
    assert rewards.orientation_bin(turn("x", 60)) != rewards.orientation_bin(turn("x", 90))
    # 0.29 rounds to 0.2 and 0.31 to 0.4: cells are 0.2 wide, centred on multiples of 0.2.
    a = turn("x", math.degrees(2 * math.asin(0.29)))
    b = turn("x", math.degrees(2 * math.asin(0.31)))
    assert rewards.orientation_bin(a) != rewards.orientation_bin(b)
    assert rewards.n_orientation_bins() == 11**4


def test_palm_and_height_terms():
    touch = torch.zeros(2, HAND.n_touch)
    touch[0, HAND.palm_index[-1]] = 0.4  # the little-finger metacarpal counts as palm
    touch[1, 40] = 3.0  # a finger sensor does not
    palm = torch.as_tensor(HAND.palm_index)
    assert rewards.palm_term(touch, palm).flatten().tolist() == [-1.0, 1.0]
    assert rewards.height_term(torch.tensor(0.2), 0.25).item() == pytest.approx(-0.05)


# --- explore ------------------------------------------------------------------------------------
def test_explore_hand_computed():
    s = Scripted(ExploreTask(HAND))
    td = s.reset(object_pose=pose())
    assert td[keys.N_ORIENTATIONS].item() == 1  # the start counts as visited, unpaid
    assert s.step(object_pose=pose())[keys.REWARD].item() == 0  # same orientation
    out = s.step(object_pose=pose(turn("z", 45)))  # a new cell
    assert out[keys.REWARD].item() == 1 and out[keys.N_ORIENTATIONS].item() == 2
    assert s.step(object_pose=pose(IDENTITY))[keys.REWARD].item() == 0  # repeated
    assert s.step(object_pose=pose(-turn("z", 45)))[keys.REWARD].item() == 0  # -q is q
    out = s.step(object_pose=pose(turn("x", 90)))  # new cell and a 90 degree key: 1 + 3
    assert out[keys.REWARD].item() == 4
    assert out[keys.reward_term("key_90")].item() == 1 and out[keys.reward_term("novelty")].item() == 1
    assert s.step(object_pose=pose(turn("x", 89)))[keys.REWARD].item() == 0  # key paid once, same cell
    out = s.step(object_pose=pose(turn("y", 180)))  # 1 + 6
    assert out[keys.REWARD].item() == 7 and out[keys.reward_term("key_180")].item() == 1
    assert out[keys.N_ORIENTATIONS].item() == 4
    out = s.step(object_pose=pose(turn("z", -90), height=0.0))  # a new orientation, but dropped
    assert out[keys.REWARD].item() == -10
    assert out[keys.TERMINATED].item() and out[keys.DONE].item() and out[keys.DROPPED].item()


def test_explore_keys_are_relative_to_the_reset_orientation():
    start = turn("y", 90)
    s = Scripted(ExploreTask(HAND))
    s.reset(object_pose=pose(start))
    out = s.step(object_pose=pose(turn("z", 90, start)))
    assert out[keys.reward_term("key_90")].item() == 1
    s.reset(object_pose=pose(start))  # a new episode pays again
    assert s.step(object_pose=pose(turn("z", 90, start)))[keys.REWARD].item() == 4


def test_explore_partial_reset_in_a_batch():
    s = Scripted(ExploreTask(HAND), batch_size=(3,))
    s.reset(object_pose=pose())
    s.step(object_pose=pose(turn("z", 45)))
    assert s.td[keys.N_ORIENTATIONS].flatten().tolist() == [2, 2, 2]
    s.raw.overrides = {"object_pose": pose(turn("z", 45))}
    reset = s.env.reset(s.td.set("_reset", torch.tensor([[False], [True], [False]])))
    assert reset[keys.N_ORIENTATIONS].flatten().tolist() == [2, 1, 2]


# --- rotate -------------------------------------------------------------------------------------
def signed_turn(goal, start, axis):
    """Signed angle about ``axis`` that takes ``start`` to ``goal`` (they differ by such a turn)."""
    rel = quat_mul(goal, start * torch.tensor([1.0, -1.0, -1.0, -1.0]))
    component = {"x": 1, "y": 2, "z": 3}[axis]
    return 2 * math.atan2(rel[component].item(), rel[0].item())


@pytest.mark.parametrize("axis", ["z", "x"])
def test_rotate_goal_sampling(axis):
    s = Scripted(RotateTask(HAND, axis=axis, seed=0))
    for _ in range(20):
        td = s.reset(object_pose=pose())
        goal = td[keys.GOAL_QUAT]
        angle = quat_angle(goal, IDENTITY).item()
        assert math.radians(30) - 1e-5 <= angle <= math.pi + 1e-5
        rel = quat_mul(goal, IDENTITY)
        other = [i for i in (1, 2, 3) if i != {"x": 1, "z": 3}[axis]]
        assert rel[other].abs().max() < 1e-6  # a turn about the axis only


def test_rotate_hand_computed():
    s = Scripted(RotateTask(HAND, axis="z", seed=1))
    td = s.reset(object_pose=pose())
    goal = td[keys.GOAL_QUAT].clone()
    theta = signed_turn(goal, IDENTITY, "z")
    sign = math.copysign(1, theta)
    n_keys = math.ceil(abs(math.degrees(theta)) / 30 - 1e-6) - 1
    assert s.step(object_pose=pose())[keys.REWARD].item() == 0
    if n_keys:
        out = s.step(object_pose=pose(turn("z", sign * 30)))  # the first intermediate key
        assert out[keys.REWARD].item() == 1
        assert s.step(object_pose=pose(turn("z", sign * 32)))[keys.REWARD].item() == 0  # once only
    out = s.step(object_pose=pose(goal))
    assert out[keys.REWARD].item() == 20 and out[keys.N_GOALS].item() == 1
    new_goal = out[keys.GOAL_QUAT]
    assert quat_angle(new_goal, goal).item() >= math.radians(30) - 1e-4  # drawn from where it is
    out = s.step(object_pose=pose(goal, height=0.0))
    assert out[keys.REWARD].item() == -10 and out[keys.TERMINATED].item()


def test_rotate_counts_goals_per_episode():
    """``n_goals`` (the rotate metric, goals per episode) starts at 0 in every episode and, in a
    batch, a partial reset restarts only the reset hands' counts."""
    s = Scripted(RotateTask(HAND, axis="z", seed=1))
    goal = s.reset(object_pose=pose())[keys.GOAL_QUAT].clone()
    assert s.step(object_pose=pose(goal))[keys.N_GOALS].item() == 1
    goal = s.reset(object_pose=pose(goal))[keys.GOAL_QUAT].clone()
    assert s.td[keys.N_GOALS].item() == 0
    assert s.step(object_pose=pose(goal))[keys.N_GOALS].item() == 1  # not 2: the last episode's goal is not this one's

    b = Scripted(RotateTask(HAND, axis="z", seed=1), batch_size=(3,))
    goals = b.reset(object_pose=pose())[keys.GOAL_QUAT].clone()  # one goal per hand
    poses = torch.stack([pose(g) for g in goals])
    assert b.step(object_pose=poses)[keys.N_GOALS].flatten().tolist() == [1, 1, 1]
    b.raw.overrides = {"object_pose": poses}
    reset = b.env.reset(b.td.set("_reset", torch.tensor([[False], [True], [False]])))
    assert reset[keys.N_GOALS].flatten().tolist() == [1, 0, 1]


def test_rotate_progress_shaping():
    """``progress`` is the angle to the goal closed over a step (rad), 0 by default in the reward."""
    s = Scripted(RotateTask(HAND, axis="z", seed=1, weights={"progress": 2.0}))
    goal = s.reset(object_pose=pose())[keys.GOAL_QUAT].clone()
    theta = signed_turn(goal, IDENTITY, "z")
    step = math.copysign(math.radians(10), theta)
    out = s.step(object_pose=pose(turn("z", math.degrees(step))))
    assert out[keys.reward_term("progress")].item() == pytest.approx(math.radians(10), abs=1e-4)
    assert out[keys.REWARD].item() == pytest.approx(2.0 * math.radians(10), abs=1e-4)  # no key reached yet
    back = s.step(object_pose=pose())  # turned back: the same angle lost
    assert back[keys.reward_term("progress")].item() == pytest.approx(-math.radians(10), abs=1e-4)
    dropped = s.step(object_pose=pose(turn("z", math.degrees(step)), height=0.0))
    assert dropped[keys.reward_term("progress")].item() == 0  # a drop is not progress
    thesis = Scripted(RotateTask(HAND, axis="z", seed=1))
    thesis.reset(object_pose=pose())
    out = thesis.step(object_pose=pose(turn("z", math.degrees(step))))
    assert out[keys.REWARD].item() == 0 and out[keys.reward_term("progress")].item() != 0


def test_rotate_rejects_bad_options():
    with pytest.raises(ValueError, match="unknown rotation axis 'y'"):
        RotateTask(HAND, axis="y")
    with pytest.raises(ValueError, match="tolerance"):
        RotateTask(HAND, tolerance=1.0)


# --- lift ---------------------------------------------------------------------------------------
def test_lift_hand_computed():
    task = LiftTask(HAND, height_ref=0.3)
    s = Scripted(task)
    s.reset()
    touch = torch.zeros(HAND.n_touch)
    touch[HAND.palm_index[0]] = 1.5
    out = s.step(touch=touch, object_pose=pose(height=0.2))
    assert out[keys.REWARD].item() == pytest.approx(-1 + 10 * (0.2 - 0.3))
    assert not out[keys.OFF_PALM].item()
    finger = torch.zeros(HAND.n_touch)
    finger[30] = 2.0
    out = s.step(touch=finger, object_pose=pose(height=0.22))
    assert out[keys.REWARD].item() == pytest.approx(1 + 10 * (0.22 - 0.3))
    assert out[keys.OFF_PALM].item()
    out = s.step(object_pose=pose(height=0.0))
    assert out[keys.REWARD].item() == -10 and out[keys.DONE].item()


def test_lift_default_height_ref_is_above_rest():
    task = LiftTask(HAND)
    assert task.height_ref == pytest.approx(HAND.rest_height + 0.1)


# --- stabilize ----------------------------------------------------------------------------------
def test_stabilize_drives_the_wrist_and_penalises_drops():
    rest = torch.zeros(HAND.nu)
    rest[torch.as_tensor(HAND.wrist_index)] = torch.tensor([0.5, -0.5])
    s = Scripted(StabilizeTask(HAND, shake_std=0.05, seed=0), rest_ctrl=rest)
    td = s.reset()
    torch.testing.assert_close(td[keys.WRIST_TARGET], torch.tensor([0.5, -0.5]))
    wrist = [td[keys.WRIST_TARGET]]
    for _ in range(5):
        out = s.step(action=torch.ones(HAND.nu))
        sent = s.raw.received[-1]
        assert (sent[2:] == 1).all()  # the policy keeps the fingers
        torch.testing.assert_close(sent[torch.as_tensor(HAND.wrist_index)], out[keys.WRIST_TARGET])
        wrist.append(out[keys.WRIST_TARGET])
        assert out[keys.REWARD].item() == 0
    steps = torch.stack(wrist).diff(dim=0)
    assert (steps != 0).all() and steps.abs().max() < 0.3  # a random walk, not the policy's 1.0
    out = s.step(object_pose=pose(height=0.0))
    assert out[keys.REWARD].item() == -20 and out[keys.TERMINATED].item()


def test_stabilize_keeps_the_shaken_wrist_in_the_action_range():
    """The walk adds noise to the wrist's target; at the end of its range (the wrist held at +1
    and -1) the target sent to the hand stays in [-1, 1], where the noise would take it past:
    the base env's action spec, and a target MuJoCo would clip differently per actuator."""
    rest = torch.zeros(HAND.nu)
    rest[torch.as_tensor(HAND.wrist_index)] = torch.tensor([1.0, -1.0])
    s = Scripted(StabilizeTask(HAND, shake_std=0.5, seed=0), rest_ctrl=rest)
    s.reset()
    sent = []
    for _ in range(20):
        s.step(action=rest.clone())
        sent.append(s.raw.received[-1][torch.as_tensor(HAND.wrist_index)])
    sent = torch.stack(sent)
    assert sent.abs().max() <= 1.0
    assert (sent[:, 0] == 1.0).any() and (sent[:, 1] == -1.0).any()  # the noise pushed past both ends


# --- weights and the registry -------------------------------------------------------------------
def test_weights_from_config():
    s = Scripted(ExploreTask(HAND, weights={"novelty": 0.5, "drop": -1.0}))
    s.reset(object_pose=pose())
    assert s.step(object_pose=pose(turn("z", 45)))[keys.REWARD].item() == 0.5
    with pytest.raises(ValueError, match="unknown reward terms \\['speed'\\]"):
        ExploreTask(HAND, weights={"speed": 1.0})


@pytest.mark.parametrize("name", sorted(TASKS))
def test_every_task_contract(name):
    env = TransformedEnv(RecordingEnv(HAND, batch_size=(2,)), make_task(name, HAND))
    check_env_specs(env)
    td = env.rollout(4)
    task = TASKS[name]
    for term in task.default_weights:
        assert td["next", keys.reward_term(term)].shape == (2, 4, 1)
    assert torch.isfinite(td["next", keys.REWARD]).all()
    if task.metric_key != keys.STEP_COUNT:
        assert task.metric_key in td["next"].keys()


def test_unknown_task():
    with pytest.raises(ValueError, match="unknown task 'juggle'"):
        make_task("juggle", HAND)
