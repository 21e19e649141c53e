"""Transform contracts (TorchRL style) with a recording env that shows what the base env received."""

import ast

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from torchhand import keys
from torchhand.envs import hand_model, make_base_env
from torchhand.synergies import ADHOC_FIXED, ADHOC_GROUPS, human_eigengrasps, make_synergy
from torchhand.testing import RecordingEnv
from torchhand.transforms import DEFAULT_LAYOUT, DeltaActionClip, StateConcat, SynergyProjection

from conftest import ALL_SYNERGIES, ROOT

HAND = hand_model("cube")
NAMES = HAND.actuator_names
GEN = torch.Generator().manual_seed(0)


def rand_actions(n, k, batch=()):
    return torch.rand((n, *batch, k), generator=GEN) * 2 - 1


def run(env, actions, td=None):
    td = env.reset() if td is None else td
    outs = [td.clone()]
    for a in actions:
        td["action"] = a
        td = env.step(td)["next"].clone()
        outs.append(td)
    return outs


# --- DeltaActionClip ----------------------------------------------------------------------------
def test_delta_contract_and_bounds():
    raw = RecordingEnv(HAND)
    env = TransformedEnv(raw, DeltaActionClip(0.1))
    check_env_specs(env)
    assert env.action_spec.shape == (20,)
    assert (env.action_spec.space.low == -1).all() and (env.action_spec.space.high == 1).all()
    start = torch.linspace(-1.3, 1.3, 20)  # joints can sit slightly outside the control range
    raw.overrides = {keys.ACTUATOR_POS: start}
    td = env.reset()
    torch.testing.assert_close(td[keys.CTRL_TARGET], start.clamp(-1, 1))  # restart from the joints
    raw.overrides = {}
    raw.received.clear()
    actions = rand_actions(60, 20)
    actions[:20] = 1.0  # saturate on the way up
    outs = run(env, actions, td)
    sent = torch.stack(raw.received)
    previous = torch.cat([start.clamp(-1, 1)[None], sent[:-1]])
    expected = (previous + 0.1 * actions).clamp(-1, 1)
    torch.testing.assert_close(sent, expected)
    assert (sent - previous).abs().max() <= 0.1 + 1e-6
    assert (sent.abs() <= 1).all()
    torch.testing.assert_close(outs[-1][keys.CTRL_TARGET], sent[-1])


def test_delta_half_range_in_radians_on_the_real_env():
    env = make_base_env("cube", backend="gym", seed=0)
    env.append_transform(DeltaActionClip(0.1))
    mj = env.base_env._env.unwrapped
    td = env.reset()
    ctrl = [HAND.to_angles(td[keys.CTRL_TARGET].numpy())]
    for a in rand_actions(20, 20):
        td["action"] = a
        td = env.step(td)["next"]
        ctrl.append(mj.data.ctrl.copy())
    steps = torch.as_tensor(np.stack(ctrl)).diff(dim=0).abs()
    assert (steps <= 0.1 * torch.as_tensor(HAND.ctrl_half_range) + 1e-6).all()


def test_delta_partial_reset_keeps_the_others():
    raw = RecordingEnv(HAND, batch_size=(3,))
    env = TransformedEnv(raw, DeltaActionClip(0.2))
    td = env.reset()
    td["action"] = torch.ones(3, 20)
    td = env.step(td)["next"]
    torch.testing.assert_close(td[keys.CTRL_TARGET], torch.full((3, 20), 0.2))
    raw.overrides = {keys.ACTUATOR_POS: torch.full((20,), -0.5)}
    out = env.reset(td.set("_reset", torch.tensor([[True], [False], [False]])))
    assert torch.allclose(out[keys.CTRL_TARGET][0], torch.tensor(-0.5))
    assert torch.allclose(out[keys.CTRL_TARGET][1:], torch.tensor(0.2))


def test_delta_bad_input():
    with pytest.raises(ValueError, match="max_delta=0"):
        DeltaActionClip(0.0)
    env = TransformedEnv(RecordingEnv(HAND), Compose(SynergyProjection("adhoc"), DeltaActionClip(0.1, position_key=keys.ACTUATOR_POS)))
    with pytest.raises(ValueError, match="has 20 entries but the action below it has 7"):
        env.reset()


# --- SynergyProjection --------------------------------------------------------------------------
@pytest.mark.parametrize("synergy", ALL_SYNERGIES)
def test_synergy_contract(synergy):
    env = TransformedEnv(RecordingEnv(HAND, batch_size=(2,)), SynergyProjection(synergy))
    check_env_specs(env)
    k = {"adhoc": 7, "adhoc_wrist": 9, "human": 6, "full18": 18, "full20": 20}[synergy]
    assert env.action_spec.shape == (2, k)
    assert env.reset()[keys.SYNERGY_POS].shape == (2, k)


def adhoc_env(rest=None):
    raw = RecordingEnv(HAND, rest_ctrl=rest)
    return raw, TransformedEnv(raw, SynergyProjection("adhoc"))


def test_adhoc_inputs_move_exactly_their_group():
    raw, env = adhoc_env()
    td = env.reset()
    td["action"] = torch.zeros(7)
    env.step(td)
    base = raw.received[-1]
    for i, (parent, children) in enumerate(ADHOC_GROUPS.items()):
        td["action"] = torch.zeros(7)
        td["action"][i] = 0.7
        env.step(td)
        moved = {NAMES[j] for j in torch.nonzero(raw.received[-1] != base).flatten().tolist()}
        assert moved == {parent, *(c for c, _ in children)}, parent


def test_adhoc_couplings_hold_in_joint_angle_and_held_joints_stay():
    rest = torch.rand(20, generator=GEN) * 2 - 1
    raw, env = adhoc_env(rest)
    run(env, rand_actions(50, 7) * 1.5)  # out-of-range actions too: the projection clips z
    sent = torch.stack(raw.received)
    angles = torch.as_tensor(HAND.to_angles(sent.numpy()))
    for parent, children in ADHOC_GROUPS.items():
        for child, alpha in children:
            torch.testing.assert_close(angles[:, NAMES.index(child)], alpha * angles[:, NAMES.index(parent)], atol=1e-5, rtol=0)
    held = [NAMES.index(n) for n in ADHOC_FIXED]
    torch.testing.assert_close(sent[:, held], rest[held].expand(len(sent), -1))
    assert (sent.abs() <= 1).all()
    # The thumb input spans only where A_THJ0 = 0.7 * A_THJ1 is reachable: A_THJ1 in [-30, 0] deg.
    thj1 = angles[:, NAMES.index("robot0:A_THJ1")]
    assert thj1.max() <= 1e-6 and thj1.min() >= HAND.ctrl_low[NAMES.index("robot0:A_THJ1")] - 1e-6


def test_human_synergies():
    eig = human_eigengrasps()
    assert eig.shape == (20, 20)
    assert (eig[:, 0] == 0).all()  # wrist deviation is 0 in every component (README caveat)
    for k in (1, 6, 20):
        syn = make_synergy("human", num_synergies=k)
        assert syn.matrix.shape == (20, k)
        assert syn.matrix.abs().sum(-1).max() <= 1 + 1e-6  # bound that keeps delta steps bounded
        # Scaled copies of the first k eigengrasps.
        ratio = syn.matrix.T / eig[:k]
        assert torch.allclose(ratio[eig[:k] != 0], ratio[eig[:k] != 0].flatten()[0])
    for bad in (0, 21):
        with pytest.raises(ValueError, match=f"num_synergies={bad} out of range: human synergies have 1 to 20"):
            make_synergy("human", num_synergies=bad)


def test_full_synergies():
    rest = torch.rand(20, generator=GEN) * 2 - 1
    raw = RecordingEnv(HAND, rest_ctrl=rest)
    env = TransformedEnv(raw, SynergyProjection("full18"))
    run(env, rand_actions(5, 18))
    sent = torch.stack(raw.received)
    wrist = torch.as_tensor(HAND.wrist_index)
    torch.testing.assert_close(sent[:, wrist], rest[wrist].expand(5, -1))
    raw = RecordingEnv(HAND)
    env = TransformedEnv(raw, SynergyProjection("full20"))
    actions = rand_actions(5, 20)
    run(env, actions)
    torch.testing.assert_close(torch.stack(raw.received), actions)


def test_user_matrix_and_errors():
    matrix = torch.zeros(3, 20)
    matrix[0, 3] = matrix[1, 6] = matrix[2, 9] = 1.0
    env = TransformedEnv(RecordingEnv(HAND), SynergyProjection(matrix, num_synergies=2))
    assert env.action_spec.shape == (2,)
    with pytest.raises(ValueError, match="must be k x 20.*got shape \\(3, 18\\)"):
        SynergyProjection(torch.zeros(3, 18))
    with pytest.raises(ValueError, match="num_synergies=4 out of range"):
        SynergyProjection(matrix, num_synergies=4)
    with pytest.raises(ValueError, match="'adhoc' has exactly 7 inputs"):
        SynergyProjection("adhoc", num_synergies=5)
    with pytest.raises(ValueError, match="unknown synergy 'pca'"):
        SynergyProjection("pca")
    stacked = TransformedEnv(RecordingEnv(HAND), Compose(SynergyProjection("adhoc"), SynergyProjection("human")))
    with pytest.raises(ValueError, match="expects 7-D actions"):
        stacked.action_spec


# --- the composition make_env uses --------------------------------------------------------------
@pytest.mark.parametrize("batch", [(), (4,)])
def test_delta_over_adhoc_couplings_and_bound_at_every_step(batch):
    raw = RecordingEnv(HAND, batch_size=batch)
    raw.overrides = {keys.ACTUATOR_POS: torch.rand(20, generator=GEN) * 2 - 1}  # off the synergy set
    env = TransformedEnv(raw, Compose(SynergyProjection("adhoc"), DeltaActionClip(0.1)))
    check_env_specs(env)
    td = env.reset()
    raw.overrides = {}
    raw.received.clear()
    z0 = td[keys.CTRL_TARGET]
    reset_target = SynergyProjection("adhoc")._base(td) + z0 @ SynergyProjection("adhoc").matrix.T
    actions = rand_actions(150, 7, batch)
    actions[:40] = 1.0  # drive every group into its range limit
    run(env, actions, td)
    sent = torch.stack([reset_target.clamp(-1, 1), *raw.received])
    angles = torch.as_tensor(HAND.to_angles(sent.numpy()))
    for parent, children in ADHOC_GROUPS.items():
        for child, alpha in children:
            torch.testing.assert_close(angles[..., NAMES.index(child)], alpha * angles[..., NAMES.index(parent)], atol=1e-5, rtol=0)
    assert sent.diff(dim=0).abs().max() <= 0.1 + 1e-6  # the bound holds on what the env receives
    assert (sent[40] == sent[39]).any()  # and the groups did reach their limits


@pytest.mark.parametrize("synergy", ["human", "full18"])
def test_delta_over_other_synergies_is_bounded(synergy):
    raw = RecordingEnv(HAND)
    env = TransformedEnv(raw, Compose(SynergyProjection(synergy), DeltaActionClip(0.1)))
    k = env.action_spec.shape[-1]
    run(env, rand_actions(60, k))
    assert torch.stack(raw.received).diff(dim=0).abs().max() <= 0.1 + 1e-6


# --- StateConcat --------------------------------------------------------------------------------
def test_state_concat_layout_and_previous_touch():
    raw = RecordingEnv(HAND)
    env = TransformedEnv(raw, StateConcat())
    check_env_specs(env)
    first = torch.rand(92, generator=GEN)
    raw.overrides = {keys.TOUCH: first}
    td = env.reset()
    torch.testing.assert_close(td[keys.TOUCH_PREV], first)
    second = torch.rand(92, generator=GEN)
    raw.overrides = {keys.TOUCH: second}
    td["action"] = torch.zeros(20)
    out = env.step(td)["next"]
    torch.testing.assert_close(out[keys.TOUCH_PREV], first)
    expected = torch.cat([out[k] for k in DEFAULT_LAYOUT])
    torch.testing.assert_close(out[keys.STATE], expected)
    assert out[keys.STATE].shape == (245,)
    assert all(k in out.keys() for k in DEFAULT_LAYOUT)  # the named observations stay


def test_state_concat_errors():
    with pytest.raises(ValueError, match="repeat an entry"):
        StateConcat([keys.TOUCH, keys.TOUCH])
    env = TransformedEnv(RecordingEnv(HAND), StateConcat([keys.TOUCH, keys.GOAL_QUAT]))
    with pytest.raises(ValueError, match="the env has no \\['goal_quat'\\]"):
        env.observation_spec


# --- values the mutation run found unpinned (benchmarks/results/mutation_score.json) -----------
def test_delta_clips_out_of_range_actions_and_scales_by_each_half_range():
    """An action outside [-1, 1] moves a target by at most max_delta half ranges, and the step is
    ``max_delta * a * (high - low) / 2`` of the inner action's own bounds (here [0, 4]: half range 2)."""
    from torchrl.data import Bounded

    raw = RecordingEnv(HAND)
    raw.action_spec = Bounded(0.0, 4.0, shape=(20,))
    env = TransformedEnv(raw, DeltaActionClip(0.1))
    raw.overrides = {keys.ACTUATOR_POS: torch.full((20,), 2.0)}  # mid-range: room both ways
    td = env.reset()
    raw.overrides = {}
    torch.testing.assert_close(td[keys.CTRL_TARGET], torch.full((20,), 2.0))
    actions = torch.tensor([0.5, 3.0, -7.0, -1.0]).repeat_interleave(5)
    td["action"] = actions
    sent = env.step(td)["next"][keys.CTRL_TARGET]
    expected = 2.0 + 0.1 * actions.clamp(-1, 1) * 2.0
    torch.testing.assert_close(sent, expected)
    torch.testing.assert_close(raw.received[-1], expected)
    assert sent[5:10].eq(2.2).all() and sent[10:15].eq(1.8).all()  # +3 and -7 count as +1 and -1


def test_delta_needs_a_bounded_action():
    from torchrl.data import Unbounded

    raw = RecordingEnv(HAND)
    raw.action_spec = Unbounded(shape=(20,))
    with pytest.raises(TypeError, match="needs a bounded action below it; got Unbounded"):
        TransformedEnv(raw, DeltaActionClip(0.1)).action_spec


def test_synergy_clips_targets_and_coordinates():
    """Where the rest control plus the synergy displacement leaves [-1, 1], the target is clipped to
    the control range; an actuator position off the synergy set reads as z clipped to [-1, 1]."""
    for sign in (1.0, -1.0):
        rest = torch.full((20,), 0.95 * sign)  # near the limit the displacement pushes towards
        raw = RecordingEnv(HAND, rest_ctrl=rest)
        proj = SynergyProjection("human")
        env = TransformedEnv(raw, proj)
        td = env.reset()
        z = torch.full((6,), sign)
        td["action"] = z * 3.0  # z itself is clamped to [-1, 1] first
        env.step(td)
        expected = (rest + proj.synergy.matrix @ z).clamp(-1.0, 1.0)
        torch.testing.assert_close(raw.received[-1], expected)
        bound = raw.received[-1] * sign
        assert bound.max() == 1.0 and bound.min() < 1.0  # the clip binds on some entries, not all
        for far in (50.0, -50.0):
            raw.overrides = {keys.ACTUATOR_POS: rest + proj.synergy.matrix @ torch.full((6,), far)}
            torch.testing.assert_close(env.reset()[keys.SYNERGY_POS], torch.full((6,), 1.0 if far > 0 else -1.0))


def test_synergy_without_rest_ctrl_uses_the_offset_alone():
    """A base env that does not observe ``rest_ctrl`` (a user's own) gets ``offset + matrix @ z``."""
    from tensordict import TensorDict

    proj = SynergyProjection("adhoc")
    z = torch.linspace(-0.9, 0.9, 7)
    out = proj._inv_call(TensorDict({"action": z}, []))
    torch.testing.assert_close(out["action"], (proj.synergy.offset + proj.synergy.matrix @ z).clamp(-1, 1))
    position = proj.synergy.offset + proj.synergy.matrix @ z
    read = proj._call(TensorDict({keys.ACTUATOR_POS: position}, []))[keys.SYNERGY_POS]
    torch.testing.assert_close(read, z, atol=1e-5, rtol=0)


def test_adhoc_wrist_is_adhoc_and_the_wrist_moved_from_its_rest():
    """adhoc_wrist's first 7 inputs act as adhoc's; its last two move only the wrist actuators,
    one action unit per unit from the episode's rest control (which, at 0, they keep)."""
    rest = torch.linspace(-0.4, 0.4, 20)
    raw_a, env_a = adhoc_env(rest)
    raw_w = RecordingEnv(HAND, rest_ctrl=rest)
    env_w = TransformedEnv(raw_w, SynergyProjection("adhoc_wrist"))
    wrist = [NAMES.index(n) for n in ("robot0:A_WRJ1", "robot0:A_WRJ0")]
    z = torch.linspace(-0.6, 0.6, 7)
    env_a.step(env_a.reset().set("action", z))
    env_w.step(env_w.reset().set("action", torch.cat([z, torch.zeros(2)])))
    assert torch.allclose(raw_w.received[-1], raw_a.received[-1])
    assert torch.allclose(raw_w.received[-1][wrist], rest[wrist])
    env_w.step(env_w.reset().set("action", torch.cat([z, torch.tensor([0.3, -0.2])])))
    moved = torch.nonzero(raw_w.received[-1] != raw_a.received[-1]).flatten().tolist()
    assert moved == wrist
    assert torch.allclose(raw_w.received[-1][wrist], rest[wrist] + torch.tensor([0.3, -0.2]))


def test_synergy_width_error_names_both_widths():
    stacked = TransformedEnv(RecordingEnv(HAND), Compose(SynergyProjection("adhoc"), SynergyProjection("human")))
    with pytest.raises(ValueError, match="SynergyProjection maps to 20 actuators but the env below it expects 7-D actions"):
        stacked.action_spec


def test_synergy_names_and_inputs():
    assert make_synergy("adhoc").name == "adhoc"
    for name in ("adhoc", "adhoc_wrist", "human", "full18", "full20"):
        assert make_synergy(name).hold.dtype == torch.bool, name
    human = make_synergy("human", num_synergies=3)
    assert human.name == "human" and human.input_names == ("human_0", "human_1", "human_2")
    user = make_synergy(torch.eye(20)[:2])
    assert user.name == "matrix" and user.input_names == ("matrix_0", "matrix_1")
    assert make_synergy("full18", num_synergies=18).num_synergies == 18  # its one allowed k is accepted
    with pytest.raises(ValueError, match="'full18' has exactly 18 inputs"):
        make_synergy("full18", num_synergies=6)
    with pytest.raises(ValueError, match="choose one of: 'adhoc', 'adhoc_wrist', 'human', 'full18', 'full20', or pass a k x 20 matrix"):
        make_synergy("pca")


def test_state_concat_reads_nested_observations():
    """Nested observation keys (a task's ``reward_terms``) can be part of the state, and the error
    for a missing key lists every observation leaf, nested ones spelled as tuples."""
    from torchhand.tasks import LiftTask

    env = TransformedEnv(RecordingEnv(HAND), Compose(LiftTask(HAND), StateConcat([keys.TOUCH, ("reward_terms", "height")])))
    check_env_specs(env)
    td = env.reset()
    torch.testing.assert_close(td[keys.STATE], torch.cat([td[keys.TOUCH], td["reward_terms", "height"]]))
    bad = TransformedEnv(RecordingEnv(HAND), Compose(LiftTask(HAND), StateConcat([keys.TOUCH, keys.GOAL_QUAT])))
    with pytest.raises(ValueError) as err:
        bad.observation_spec
    listed = ast.literal_eval(str(err.value).split("its observations are ")[1])
    assert "('reward_terms', 'height')" in listed and "touch" in listed
    assert "reward_terms" not in listed  # leaves only: the nested Composite itself is not an observation


def test_spec_bounds_of_the_policy_side():
    """What the policy sees: actions in [-1, 1] over both transforms, ``synergy_pos`` in [-1, 1]."""
    env = TransformedEnv(RecordingEnv(HAND), Compose(SynergyProjection("adhoc"), DeltaActionClip(0.1)))
    for spec in (env.action_spec, env.observation_spec[keys.SYNERGY_POS], env.base_env.action_spec):
        assert (spec.space.low == -1).all() and (spec.space.high == 1).all(), spec
    syn_only = TransformedEnv(RecordingEnv(HAND), SynergyProjection("adhoc"))
    assert (syn_only.action_spec.space.low == -1).all() and (syn_only.action_spec.space.high == 1).all()
    target = env.observation_spec[keys.CTRL_TARGET]
    assert target.shape == (7,) and (target.space.low == -1).all() and (target.space.high == 1).all()


def test_state_layout_needs_a_state_concat():
    from torchhand.transforms import state_layout_of

    with pytest.raises(ValueError, match="this env has no StateConcat transform: build it with torchhand.make_env or append StateConcat"):
        state_layout_of(TransformedEnv(RecordingEnv(HAND), SynergyProjection("adhoc")))


def test_state_layout_found_at_any_depth():
    from torchhand.transforms import state_layout_of

    inner = TransformedEnv(RecordingEnv(HAND), StateConcat([keys.TOUCH, keys.ACTUATOR_POS]))  # a single transform
    assert state_layout_of(inner) == [("touch", 92), ("actuator_pos", 20)]
    outer = TransformedEnv(inner, SynergyProjection("adhoc"))  # wrapped again by user code
    assert state_layout_of(outer) == [("touch", 92), ("actuator_pos", 20)]


ORDER_WARNING = (
    "DeltaActionClip sits below SynergyProjection (appended before it): it would integrate the "
    "20 projected targets as deltas, so the synergy couplings hold only in increments, not in "
    "absolute joint angle, and the per-step bound applies before the projection. Append "
    "SynergyProjection first and DeltaActionClip after it (make_env's order; docs/concepts.md)."
)


def test_the_order_warning_is_said_once_with_its_fix():
    """Wrong order: one UserWarning with the whole message however often the specs are read and the
    env steps; the right order: none (tests/test_compose.py runs both orders end to end)."""
    import warnings

    from torchrl.envs import RewardSum

    env = make_base_env("pen")
    env.append_transform(DeltaActionClip(0.1))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env.append_transform(SynergyProjection("adhoc"))
        env.action_spec, env.full_action_spec, env.input_spec
        env.rollout(3)
        env.append_transform(RewardSum())  # the specs are rebuilt: the projection's checks run again
        env.action_spec
        env.rollout(3)
    said = [w for w in caught if "SynergyProjection" in str(w.message)]
    assert [(w.category, str(w.message)) for w in said] == [(UserWarning, ORDER_WARNING)]


def test_synergy_projection_keys_defaults_and_buffers():
    """The keys it reads and writes (the public contract of the transform), the default synergy set
    (the thesis's ad hoc one), and float32 buffers whatever the synergy table's dtypes."""
    t = SynergyProjection()
    assert (t.in_keys, t.out_keys, t.in_keys_inv, t.out_keys_inv) == ([keys.ACTUATOR_POS], [keys.SYNERGY_POS], [keys.ACTION], [keys.ACTION])
    adhoc = make_synergy("adhoc")
    assert t.num_synergies == 7 and torch.equal(t.matrix, adhoc.matrix.to(torch.float32))
    assert {name: buf.dtype for name, buf in t.named_buffers()} == {name: torch.float32 for name, _ in t.named_buffers()}
    env = make_base_env("pen")
    env.append_transform(SynergyProjection("adhoc"))
    inner = make_base_env("pen").full_action_spec[keys.ACTION]
    spec = env.full_action_spec[keys.ACTION]
    assert (spec.dtype, spec.device, spec.shape[-1]) == (inner.dtype, inner.device, 7)
    obs = env.observation_spec[keys.SYNERGY_POS]
    assert obs.device == env.observation_spec.device and obs.shape[-1] == 7


def test_delta_action_clip_keys_defaults_bounds_and_outer_spec():
    """The transform's keys, the thesis's default bound (0.1), max_delta in (0, 2] (2: one step
    crosses the whole range), and the action it offers is [-1, 1] whatever the inner bounds."""
    from torchrl.data import Bounded

    t = DeltaActionClip()
    assert t.max_delta == 0.1
    assert (t.in_keys, t.out_keys, t.in_keys_inv, t.out_keys_inv) == ([], [keys.CTRL_TARGET], [keys.ACTION], [keys.ACTION])
    DeltaActionClip(2.0)
    for bad in (0.0, 2.5, -0.1):
        with pytest.raises(ValueError, match=f"max_delta={bad}"):
            DeltaActionClip(bad)
    raw = RecordingEnv(HAND)
    raw.action_spec = Bounded(0.0, 4.0, shape=(20,), dtype=torch.float64)
    env = TransformedEnv(raw, DeltaActionClip(0.1))
    spec = env.full_action_spec[keys.ACTION]
    assert spec.space.low.eq(-1).all() and spec.space.high.eq(1).all() and spec.dtype == torch.float64
    target = env.observation_spec[keys.CTRL_TARGET]
    assert target.shape == raw.action_spec.shape and target.dtype == torch.float64
    assert target.space.low.eq(0).all() and target.space.high.eq(4).all()


# --- StableVecNorm ------------------------------------------------------------------------------
def _vec_norm(cls):
    """With the training env's settings (training/envs.py)."""
    return cls(in_keys=["state"], decay=0.9999, eps=1e-2, reduce_batch_dims=True)


def _with_stats(norm, loc, second_moment):
    norm.load_state_dict({"initialized": torch.tensor(True), "_extra_state": {
        "loc.-|-.state": loc, "var.-|-.state": second_moment, "count.-|-.state": torch.tensor(759232)}})
    return norm.freeze()


def test_stable_vec_norm_survives_the_statistics_that_stopped_rotate():
    """Dim 197 (the first wrist joint, held near -0.1745 rad) of the rotate seed-1 run at ~767k
    frames: E[x**2] had rounded 1.9e-9 below E[x]**2, and VecNormV2 made all 32 hands' state NaN
    while every raw state was finite. StableVecNorm normalizes it, as a zero-variance entry."""
    from torchrl.envs import VecNormV2

    from torchhand.transforms import StableVecNorm

    loc = torch.tensor([-0.17450131475925446, 1.0])
    second_moment = torch.tensor([0.03045070730149746, 2.0])  # the second entry: an ordinary one, var 1
    raw = torch.stack([torch.linspace(-0.17478736, -0.17419760, 32), torch.linspace(-1.0, 3.0, 32)], -1)
    assert second_moment[0] < loc[0] ** 2  # the fixture still shows the rounding that happened
    td = TensorDict({"state": raw}, [32])
    stock = _with_stats(_vec_norm(VecNormV2), loc, second_moment)._step(td.clone(), td.clone())["state"]
    assert torch.isnan(stock[:, 0]).all(), "TorchRL's VecNormV2 no longer gives NaN here: StableVecNorm may be retired"
    stable = _with_stats(_vec_norm(StableVecNorm), loc, second_moment)._step(td.clone(), td.clone())["state"]
    assert torch.isfinite(stable).all()
    torch.testing.assert_close(stable[:, 0], (raw[:, 0] - loc[0]) / 1e-2)  # zero variance: the eps floor
    torch.testing.assert_close(stable[:, 1], stock[:, 1], rtol=0, atol=0)  # the ordinary entry: bit for bit


def test_stable_vec_norm_matches_vec_norm_bit_for_bit_while_the_variance_is_positive():
    """Updates and outputs of both on the same stream: the only change is the clamp."""
    from torchrl.envs import VecNormV2

    from torchhand.transforms import StableVecNorm

    gen = torch.Generator().manual_seed(0)
    stock, stable = _vec_norm(VecNormV2), _vec_norm(StableVecNorm)
    for _ in range(50):
        td = TensorDict({"state": torch.randn(8, 5, generator=gen) * 3 + 1}, [8])
        a, b = stock._step(td.clone(), td.clone())["state"], stable._step(td.clone(), td.clone())["state"]
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    torch.testing.assert_close(stock._var["state"], stable._var["state"], rtol=0, atol=0)


def test_training_envs_normalize_with_stable_vec_norm():
    from hydra import compose, initialize_config_dir

    from torchhand.training.envs import env_from_cfg, obs_norm_of
    from torchhand.transforms import StableVecNorm

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["task=rotate", "object=cube", "env.num_envs=2", "env.obs_norm=true"])
    assert isinstance(obs_norm_of(env_from_cfg(cfg, seed=0)), StableVecNorm)


def test_encode_puts_the_code_first_and_the_appended_observations_after_it():
    """The policy's input layout, fixed for every checkpoint that reads a code: ``[code, appended]``
    (rotate's goal after the code), the code from the layout's observations in their order."""
    from torchhand.transforms.forward_model import encode

    enc = torch.nn.Linear(5, 3)
    a, b, goal = torch.randn(4, 2), torch.randn(4, 3), torch.randn(4, 4, dtype=torch.float64)
    out = encode(enc, [a, b], [goal])
    torch.testing.assert_close(out[:, :3], enc(torch.cat([a, b], -1)))
    torch.testing.assert_close(out[:, 3:], goal.float())
    assert out.dtype == torch.float32
    torch.testing.assert_close(encode(enc, [a, b]), enc(torch.cat([a, b], -1)))
