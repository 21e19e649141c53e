"""Values, not shapes: synergy tables from their sources, reset and task distributions on enough
samples to bound them statistically, evaluation that is deterministic.

Each expectation here is derived independently of the code under test: Table 3.3 is typed in from
the thesis, the eigengrasps are read from the shipped JSON with ``json`` and mapped by name, Euler
angles are turned into quaternions by MuJoCo's own ``mju_euler2Quat``. Statistical bounds are
stated where they are used; each is at least 5 standard errors wide, so a correct implementation
fails them with probability below 1e-6, while the mutations they guard against (an axis not
randomized, a halved range, a one-signed turn, i.i.d. noise instead of a walk) miss them by far.
"""

import json
import math
from importlib import resources

import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs import TransformedEnv

from torchhand import keys
from torchhand.envs import hand_model, make_base_env
from torchhand.envs.reset import ResetOptions, sample_starts
from torchhand.synergies import make_synergy
from torchhand.tasks import RotateTask, StabilizeTask
from torchhand.testing import RecordingEnv
from torchhand.transforms import SynergyProjection

HAND = hand_model("cube")
NAMES = HAND.actuator_names

# --- synergy tables ---------------------------------------------------------------------------
#: Thesis Table 3.3 and section 3.3.1, typed in: (input actuator, coupled actuator, alpha), in
#: gymnasium-robotics' 0-based names (its A_FFJ2 is the thesis's "Finger 3", A_FFJ1 drives
#: "Finger 2" and "Finger 1" through the tendon, A_LFJ4 is "Little Finger 5", A_THJ1 "Thumb 2",
#: A_THJ0 "Thumb 1").
TABLE_3_3_COUPLINGS = [
    ("robot0:A_FFJ2", "robot0:A_FFJ1", 1.0),
    ("robot0:A_MFJ2", "robot0:A_MFJ1", 1.0),
    ("robot0:A_RFJ2", "robot0:A_RFJ1", 1.0),
    ("robot0:A_LFJ2", "robot0:A_LFJ1", 1.0),
    ("robot0:A_LFJ2", "robot0:A_LFJ4", 0.5),
    ("robot0:A_THJ1", "robot0:A_THJ0", 0.7),
]
#: the seven inputs (Table 3.3 "Used", parents only), in the order the action lists them
TABLE_3_3_INPUTS = ["robot0:A_FFJ2", "robot0:A_MFJ2", "robot0:A_RFJ2", "robot0:A_LFJ2", "robot0:A_THJ4",
                    "robot0:A_THJ3", "robot0:A_THJ1"]
#: removed: both wrist joints, the four finger abductions ("Finger 4"), "Thumb 3"
TABLE_3_3_HELD = ["robot0:A_WRJ1", "robot0:A_WRJ0", "robot0:A_FFJ3", "robot0:A_MFJ3", "robot0:A_RFJ3",
                  "robot0:A_LFJ3", "robot0:A_THJ2"]


def _angles(targets: torch.Tensor) -> np.ndarray:
    """Action units -> radians, from the MuJoCo model's control ranges read here."""
    low, high = HAND.model.actuator_ctrlrange[:, 0], HAND.model.actuator_ctrlrange[:, 1]
    return (low + high) / 2 + targets.double().numpy() * (high - low) / 2


def test_adhoc_matrix_follows_table_3_3():
    syn = make_synergy("adhoc")
    assert list(syn.input_names) == TABLE_3_3_INPUTS
    assert sorted(n for n, h in zip(NAMES, syn.hold.tolist()) if h) == sorted(TABLE_3_3_HELD)
    moving = {p for p in TABLE_3_3_INPUTS} | {c for _, c, _ in TABLE_3_3_COUPLINGS}
    assert moving | set(TABLE_3_3_HELD) == set(NAMES)  # every actuator is an input, coupled or held
    rest = torch.zeros(20)
    for z in torch.linspace(-1, 1, 9):
        action = torch.full((7,), float(z))
        targets = rest * syn.hold + syn.matrix @ action + syn.offset
        angle = _angles(targets)
        for parent, child, alpha in TABLE_3_3_COUPLINGS:
            assert angle[NAMES.index(child)] == pytest.approx(alpha * angle[NAMES.index(parent)], abs=1e-5)
        held = [NAMES.index(n) for n in TABLE_3_3_HELD]
        np.testing.assert_allclose(targets[held].numpy(), 0.0, atol=1e-6)
    # At z = -1 and +1 each group reaches the end of the range where every member can follow:
    # one member of each group sits exactly on a control limit.
    low, high = HAND.model.actuator_ctrlrange.T
    for i, parent in enumerate(TABLE_3_3_INPUTS):
        members = [parent] + [c for p, c, _ in TABLE_3_3_COUPLINGS if p == parent]
        for end in (-1.0, 1.0):
            z = torch.zeros(7)
            z[i] = end
            angle = _angles(syn.matrix @ z + syn.offset)
            gaps = [min(abs(angle[NAMES.index(m)] - low[NAMES.index(m)]), abs(angle[NAMES.index(m)] - high[NAMES.index(m)]))
                    for m in members]
            assert min(gaps) < 1e-5, (parent, end, gaps)


#: The shipped file's joint order (its README), Shadow's 1-based names.
SHADOW_ORDER = ["WR_dev", "WR_flex", "TH5", "TH4", "TH3", "TH2", "TH1", "FF4", "FF3", "FF2", "MF4", "MF3", "MF2",
                "RF4", "RF3", "RF2", "LF5", "LF4", "LF3", "LF2"]


def _gym_name(shadow: str) -> str:
    """Shadow's 1-based joint name -> gymnasium-robotics' 0-based actuator name (the README's rule)."""
    if shadow.startswith("WR"):
        return {"WR_dev": "robot0:A_WRJ1", "WR_flex": "robot0:A_WRJ0"}[shadow]
    return f"robot0:A_{shadow[:2]}J{int(shadow[2:]) - 1}"


def test_human_synergies_are_the_shipped_eigengrasps_mapped_by_name():
    raw = json.loads(resources.files("torchhand.synergies").joinpath("contactpose_shadow_eigengrasps.json").read_text())
    expected = torch.zeros(len(raw), 20)
    for i in range(len(raw)):
        for shadow, value in zip(SHADOW_ORDER, raw[str(i)]["joints"]):
            expected[i, NAMES.index(_gym_name(shadow))] = value
    var = [raw[str(i)]["var_ratio"] for i in range(len(raw))]
    assert var == sorted(var, reverse=True)  # components come in order of explained variance
    for k in (1, 6, 20):
        syn = make_synergy("human", num_synergies=k)
        scale = max(1.0, float(expected[:k].abs().sum(0).max()))  # no actuator moves > 1 unit per unit of z
        torch.testing.assert_close(syn.matrix, expected[:k].T / scale, atol=1e-6, rtol=0)
        assert syn.hold.all() and (syn.offset == 0).all()


def test_synergy_pos_is_the_coordinate_of_the_current_posture():
    """Forward, SynergyProjection observes which z the hand's actuator positions correspond to."""
    gen = torch.Generator().manual_seed(3)
    rest = (torch.rand(20, generator=gen) * 2 - 1) * 0.2  # room for z to move every target unclipped
    for name in ("adhoc", "human", "full18"):
        raw = RecordingEnv(HAND, rest_ctrl=rest)
        proj = SynergyProjection(name)
        env = TransformedEnv(raw, proj)
        syn = proj.synergy
        k = syn.num_synergies
        z = torch.rand(k, generator=gen) * 1.6 - 0.8
        raw.overrides = {keys.ACTUATOR_POS: rest * syn.hold + syn.matrix @ z + syn.offset}
        torch.testing.assert_close(env.reset()[keys.SYNERGY_POS], z, atol=1e-5, rtol=0)
        # after a step too: the position that step reached, in synergy coordinates
        raw.overrides = {}
        td = env.reset()
        td[keys.ACTION] = z
        out = env.step(td)["next"]
        torch.testing.assert_close(out[keys.SYNERGY_POS], z, atol=1e-5, rtol=0)


# --- reset distributions ----------------------------------------------------------------------
N_STARTS = 4000


def _starts(seed=0, **options):
    model = HAND.model
    init_qpos = model.qpos0.copy()
    qpos, ctrl = sample_starts(HAND, init_qpos, ResetOptions(**options), np.random.default_rng(seed), N_STARTS)
    return init_qpos, qpos, ctrl


def _mat(q: np.ndarray) -> np.ndarray:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, q)
    return out.reshape(3, 3)


def test_orientation_noise_is_the_thesis_euler_draw():
    """Each start is the initial orientation turned by extrinsic x, y, z angles uniform in
    [-pi, pi] (thesis section 4.2), re-derived here with MuJoCo's own Euler conversion."""
    init_qpos, qpos, _ = _starts(seed=1, randomize_orientation=True)
    obj = HAND.object_qpos_adr
    euler = np.random.default_rng(1).uniform(-np.pi, np.pi, size=(N_STARTS, 3))  # the sampler's first draw
    for i in range(0, N_STARTS, 97):
        turn, expected = np.zeros(4), np.zeros(4)
        mujoco.mju_euler2Quat(turn, euler[i], "XYZ")  # upper case: fixed (extrinsic) axes, MuJoCo eulerseq
        mujoco.mju_mulQuat(expected, turn, init_qpos[obj[3:]])
        got = qpos[i, obj[3:]]
        assert min(np.abs(got - expected).max(), np.abs(got + expected).max()) < 1e-9
    np.testing.assert_array_equal(qpos[:, obj[:3]], np.tile(init_qpos[obj[:3]], (N_STARTS, 1)))  # position untouched


def test_orientation_spread_covers_the_rotation_group():
    """With a, b, c independent and uniform in [-pi, pi], E[Rz(c) Ry(b) Rx(a)] = E[Rz] E[Ry] E[Rx]
    = diag(0,0,1) diag(0,1,0) diag(1,0,0) = 0: every entry of the mean rotation matrix is 0. Each
    entry lies in [-1, 1], so the standard error of its mean is at most 1/sqrt(N) = 0.016; the bound
    0.08 is 5 of them. Without the draw the mean is the identity's entries; randomizing one axis
    only leaves a 1 on the diagonal."""
    init_qpos, qpos, _ = _starts(seed=2, randomize_orientation=True)
    obj = HAND.object_qpos_adr
    inv = np.zeros(4)
    mujoco.mju_negQuat(inv, init_qpos[obj[3:]])
    rel = np.zeros((N_STARTS, 4))
    for i in range(N_STARTS):
        mujoco.mju_mulQuat(rel[i], qpos[i, obj[3:]], inv)
    mats = np.stack([_mat(q) for q in rel])
    assert np.abs(mats.mean(0)).max() < 0.08, mats.mean(0)
    angles = 2 * np.arccos(np.clip(np.abs(rel[:, 0]), 0, 1))
    assert angles.max() > 0.95 * np.pi  # turns up to a half turn are reached
    np.testing.assert_allclose(np.linalg.norm(qpos[:, obj[3:]], axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("axis", ["z", "x"])
def test_a_start_turn_is_a_uniform_turn_about_the_world_axis_only(axis):
    """``start_turn_axis``: each start is the initial orientation turned about the world ``axis``
    (left-multiplied) by an angle uniform in [-pi, pi], and nothing else moves. The turn angles'
    mean is 0 and their std pi/sqrt(3) = 1.81 rad (standard errors for N = 4000: 0.029 and ~0.012;
    bounds 0.15 and 0.06, 5 of them)."""
    init_qpos, qpos, _ = _starts(seed=4, start_turn_axis=axis)
    obj = HAND.object_qpos_adr
    inv, rel = np.zeros(4), np.zeros((N_STARTS, 4))
    mujoco.mju_negQuat(inv, init_qpos[obj[3:]])
    for i in range(N_STARTS):
        mujoco.mju_mulQuat(rel[i], qpos[i, obj[3:]], inv)
    k = "xyz".index(axis)
    rel *= np.where(rel[:, :1] < 0, -1.0, 1.0)  # q and -q are one rotation: take w >= 0
    off = np.delete(rel[:, 1:], k, axis=1)  # a turn about the axis has no other vector part
    assert np.abs(off).max() < 1e-12
    angles = 2 * np.arctan2(rel[:, 1 + k], rel[:, 0])
    assert abs(angles.mean()) < 0.15 and abs(angles.std() - np.pi / np.sqrt(3)) < 0.06
    np.testing.assert_array_equal(qpos[:, obj[:3]], np.tile(init_qpos[obj[:3]], (N_STARTS, 1)))
    same = _starts(seed=4)[1]  # off: the thesis's start, untouched
    np.testing.assert_array_equal(same[:, obj[3:]], np.tile(init_qpos[obj[3:]], (N_STARTS, 1)))
    # after the Euler draw the turn is still about the world axis (on the left), re-derived with MuJoCo's own
    _, both, _ = _starts(seed=5, randomize_orientation=True, start_turn_axis=axis)
    rng = np.random.default_rng(5)
    euler, turns = rng.uniform(-np.pi, np.pi, size=(N_STARTS, 3)), rng.uniform(-np.pi, np.pi, size=N_STARTS)
    for i in range(0, N_STARTS, 97):
        drawn, turn, expected = np.zeros(4), np.zeros(4), np.zeros(4)
        mujoco.mju_euler2Quat(drawn, euler[i], "XYZ")
        mujoco.mju_axisAngle2Quat(turn, np.eye(3)[k], turns[i])
        mujoco.mju_mulQuat(expected, turn, drawn)
        mujoco.mju_mulQuat(expected, expected.copy(), init_qpos[obj[3:]])
        got = both[i, obj[3:]]
        assert min(np.abs(got - expected).max(), np.abs(got + expected).max()) < 1e-9


def test_position_noise_on_every_axis():
    """N(0, 0.005 m) per axis. Standard errors for N = 4000: mean 0.005/sqrt(N) = 7.9e-5 m (bound
    4e-4 m, 5 of them); std about 0.005/sqrt(2N) = 5.6e-5 m (bound 3e-4 m)."""
    init_qpos, qpos, _ = _starts(seed=3, randomize_position=True)
    obj = HAND.object_qpos_adr
    noise = qpos[:, obj[:3]] - init_qpos[obj[:3]]
    assert np.abs(noise.mean(0)).max() < 4e-4, noise.mean(0)
    np.testing.assert_allclose(noise.std(0), 0.005, atol=3e-4)
    corr = np.corrcoef(noise.T)  # independent axes: |r| < 5/sqrt(N) = 0.08
    assert np.abs(corr - np.eye(3)).max() < 0.08
    np.testing.assert_allclose(qpos[:, obj[3:]], np.tile(init_qpos[obj[3:]], (N_STARTS, 1)), atol=1e-12)
    _, qpos, _ = _starts(seed=3, randomize_position=True, position_std=0.02)
    np.testing.assert_allclose((qpos[:, obj[:3]] - init_qpos[obj[:3]]).std(0), 0.02, atol=1.2e-3)


def test_random_wrist_is_uniform_over_its_control_range():
    """U(low, high) per wrist actuator: mean (low+high)/2 with standard error (high-low)/sqrt(12 N)
    (bound: 5 of them), std (high-low)/sqrt(12) within 3 %, and both ends reached."""
    _, qpos, ctrl = _starts(seed=4, initial_wrist="random")
    for w in HAND.wrist_index:
        lo, hi = HAND.ctrl_low[w], HAND.ctrl_high[w]
        x = ctrl[:, w]
        width = hi - lo
        assert abs(x.mean() - (lo + hi) / 2) < 5 * width / math.sqrt(12 * N_STARTS)
        assert x.std() == pytest.approx(width / math.sqrt(12), rel=0.03)
        assert x.min() >= lo and x.max() <= hi and x.min() < lo + 0.01 * width and x.max() > hi - 0.01 * width
        np.testing.assert_array_equal(qpos[:, HAND.hand_qpos_adr[HAND.actuator_joint[w]]], x)  # starts there
    others = np.setdiff1d(np.arange(HAND.nu), HAND.wrist_index)
    np.testing.assert_array_equal(ctrl[:, others], np.tile(HAND.ctrl_center[others], (N_STARTS, 1)))


def test_the_env_resets_to_spread_orientations():
    """End to end on the native backend (settle included): 256 hands, mean rotation matrix
    entries below 0.35 (5 standard errors of 1/16) against 1 without randomization."""
    env = make_base_env("cube", num_envs=128, seed=0, randomize_orientation=True)
    fixed = make_base_env("cube", seed=0).reset()[keys.OBJECT_POSE][3:].double().numpy()
    inv = np.zeros(4)
    mujoco.mju_negQuat(inv, fixed)
    mats = []
    for _ in range(2):
        for q in env.reset()[keys.OBJECT_POSE][:, 3:].double().numpy():
            rel = np.zeros(4)
            mujoco.mju_mulQuat(rel, q / np.linalg.norm(q), inv)
            mats.append(_mat(rel))
    assert np.abs(np.mean(mats, 0)).max() < 0.35


# --- task randomness --------------------------------------------------------------------------
def _signed_turn(goal: torch.Tensor, axis: str) -> torch.Tensor:
    """Signed angle of a rotation about ``axis`` from its quaternion (w, v): 2 atan2(v . axis, w)."""
    i = "xyz".index(axis)
    return 2 * torch.atan2(goal[..., 1 + i], goal[..., 0])


@pytest.mark.parametrize("axis", ["z", "x"])
def test_rotate_goals_turn_both_ways_by_at_least_30_degrees(axis):
    """From the identity, a goal is a turn about the world ``axis`` by +-U(pi/6, pi), either sign
    with probability 1/2. N = 4000: share positive 0.5 +- 0.04 (5 standard errors of 0.0079); mean
    magnitude (pi/6 + pi)/2 +- 0.034 rad (5 of (5 pi/6)/sqrt(12 N))."""
    n = 4000
    env = TransformedEnv(RecordingEnv(HAND, batch_size=(n,)), RotateTask(HAND, axis=axis, seed=7))
    goal = env.reset()[keys.GOAL_QUAT]
    others = [1 + j for j in range(3) if "xyz"[j] != axis]
    assert goal[:, others].abs().max() < 1e-6  # about that axis only
    turn = _signed_turn(goal, axis)
    assert turn.abs().min() >= math.pi / 6 - 1e-4 and turn.abs().max() <= math.pi + 1e-4
    assert abs((turn > 0).float().mean().item() - 0.5) < 0.04
    assert abs(turn.abs().mean().item() - (math.pi / 6 + math.pi) / 2) < 0.034
    # the magnitude is uniform: each fifth of [pi/6, pi] gets 1/5 of the goals (+- 5 sigma = 0.032)
    hist = torch.histc(turn.abs(), bins=5, min=math.pi / 6, max=math.pi) / n
    assert (hist - 0.2).abs().max() < 0.032, hist
    # a new seed, new goals; the same seed, the same ones
    again = TransformedEnv(RecordingEnv(HAND, batch_size=(n,)), RotateTask(HAND, axis=axis, seed=7)).reset()[keys.GOAL_QUAT]
    other = TransformedEnv(RecordingEnv(HAND, batch_size=(n,)), RotateTask(HAND, axis=axis, seed=8)).reset()[keys.GOAL_QUAT]
    assert torch.equal(goal, again) and not torch.equal(goal, other)


def test_rotate_keys_lie_on_the_way_to_the_goal():
    """Key orientations every 30 degrees along the turn, in its direction, only short of the goal."""
    task = RotateTask(HAND, axis="z", seed=1)
    identity = torch.tensor([[1.0, 0.0, 0.0, 0.0]]).expand(500, 4)
    goal, key_q, valid = task._new_goals(identity)
    turn = _signed_turn(goal, "z")
    key_turn = _signed_turn(key_q, "z")  # [500, 5]
    steps = torch.arange(1, 6) * math.pi / 6
    torch.testing.assert_close(key_turn, torch.sign(turn)[:, None] * steps.expand(500, 5), atol=1e-5, rtol=0)
    torch.testing.assert_close(valid, steps[None] < turn.abs()[:, None] - 1e-6)


def test_stabilize_wrist_is_a_random_walk():
    """The wrist target moves by N(0, shake_std) each step, independently of the step before, so its
    displacement after t steps has variance t * shake_std^2 (no clipping here: the walks stay inside
    [-1, 1], checked). 256 hands x 25 steps, 2 wrist actuators: increment std within 3 % (standard
    error 0.9 %), lag-1 correlation of increments below 0.045 (5 of 1/sqrt(12,288)), displacement
    variance at t = 25 within 30 % of 25 sigma^2 (standard error sqrt(2/512) = 6 %). I.i.d. noise
    around the rest control instead of a walk gives a variance of sigma^2, 25 times too small."""
    n, steps, std = 256, 25, 0.05
    raw = RecordingEnv(HAND, batch_size=(n,))
    env = TransformedEnv(raw, StabilizeTask(HAND, shake_std=std, seed=3))
    td = env.reset()
    for _ in range(steps):
        td[keys.ACTION] = torch.zeros(n, 20)
        td = env.step(td)["next"]
    wrist = torch.stack(raw.received)[..., torch.as_tensor(HAND.wrist_index)]  # [steps, n, 2]
    assert wrist.abs().max() < 1  # never clipped: the increments are the draws
    path = torch.cat([torch.zeros(1, n, 2), wrist])  # RecordingEnv's rest control is 0
    inc = path.diff(dim=0)
    assert inc.mean().abs() < 5 * std / math.sqrt(inc.numel())
    assert inc.std().item() == pytest.approx(std, rel=0.03)
    a, b = inc[1:].flatten(), inc[:-1].flatten()
    assert abs(torch.corrcoef(torch.stack([a, b]))[0, 1].item()) < 0.045
    displacement = path[-1]
    assert displacement.var().item() == pytest.approx(steps * std**2, rel=0.3)
    # the policy's own wrist command never reaches the env
    td[keys.ACTION] = torch.ones(n, 20)
    env.step(td)
    assert (raw.received[-1][:, torch.as_tensor(HAND.wrist_index)] < 1).all()


# --- the per-episode reset of the gym backend -----------------------------------------------------
def _reference_reset(model, qpos, ctrl):
    """The documented procedure, step by step from MuJoCo calls: the drawn pose at rest, a fresh
    warm start, the settle (10 env steps of 20 substeps holding the rest control), then the
    settled state's sensors from a zero warm start."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    data.ctrl[:] = ctrl
    mujoco.mj_step(model, data, nstep=10 * 20)
    data.qacc_warmstart[:] = 0.0
    mujoco.mj_forward(model, data)
    return data


def test_reset_sim_starts_every_episode_from_a_clean_state():
    """Whatever the previous episode left in MjData (time, velocities, warm start, controls), the
    next one starts exactly as on fresh data."""
    from torchhand.envs.reset import reset_sim

    model = HAND.model
    options = ResetOptions(randomize_position=True, randomize_orientation=True)
    qpos, ctrl = sample_starts(HAND, model.qpos0.copy(), options, np.random.default_rng(5), 1)
    ref = _reference_reset(model, qpos[0], ctrl[0])
    dirty = mujoco.MjData(model)
    dirty.ctrl[:] = HAND.ctrl_high
    mujoco.mj_step(model, dirty, nstep=300)  # a previous episode: moving, warm-started, late in time
    dirty.qvel[:] += 0.5
    if model.na:
        dirty.act[:] = 0.3
    assert dirty.time > 0 and np.abs(dirty.qacc_warmstart).max() > 0
    ok, rest = reset_sim(HAND, dirty, model.qpos0.copy(), options, np.random.default_rng(5))
    assert ok
    np.testing.assert_array_equal(rest, ctrl[0])
    assert dirty.time == pytest.approx(10 * 20 * model.opt.timestep, abs=1e-12)
    for field in ("qpos", "qvel", "ctrl", "sensordata", "site_xpos"):
        np.testing.assert_array_equal(getattr(dirty, field), getattr(ref, field), err_msg=field)


def test_reset_sim_reports_an_object_that_fell():
    from torchhand.envs.reset import reset_sim

    model = HAND.model
    beside = model.qpos0.copy()
    beside[HAND.object_qpos_adr[0]] += 1.0  # start the object 1 m beside the hand: it falls freely
    ok, _ = reset_sim(HAND, mujoco.MjData(model), beside, ResetOptions(), np.random.default_rng(0))
    assert not ok
    ok, _ = reset_sim(HAND, mujoco.MjData(model), model.qpos0.copy(), ResetOptions(), np.random.default_rng(0))
    assert ok


def test_reset_options_refuse_bad_values_naming_them():
    """Each wrong start option fails with its own message; the edges (a pair of angles, no noise) are allowed."""
    for bad, message in [({"initial_wrist": "left"}, "initial_wrist='left': use None, 'random' or a pair of angles (rad)"),
                         ({"initial_wrist": (0.1, 0.2, 0.3)}, "initial_wrist=(0.1, 0.2, 0.3): give two angles (rad) for (WRJ1, WRJ0)"),
                         ({"initial_wrist": (0.1,)}, "initial_wrist=(0.1,): give two angles (rad) for (WRJ1, WRJ0)"),
                         ({"position_std": -0.01}, "position_std=-0.01 must be >= 0"),
                         ({"start_turn_axis": "w"}, "start_turn_axis='w': one of 'x', 'y', 'z', or None (no turn)")]:
        with pytest.raises(ValueError) as err:
            ResetOptions(**bad)
        assert str(err.value) == message
    ResetOptions(initial_wrist=(0.1, 0.2), position_std=0.0)


def test_a_fixed_wrist_is_held_and_clipped_to_its_control_range():
    """``initial_wrist=(a, b)`` sets the two wrist targets of every start to (a, b), each clipped to
    its actuator's control range (read from the MuJoCo model); the other targets stay at rest."""
    model = HAND.model
    w = HAND.wrist_index
    low, high = model.actuator_ctrlrange[w, 0], model.actuator_ctrlrange[w, 1]
    _, _, ctrl = _starts(seed=0, initial_wrist=(-0.3, 0.2))
    np.testing.assert_array_equal(ctrl[:, w], np.broadcast_to([-0.3, 0.2], ctrl[:, w].shape))
    _, _, far = _starts(seed=0, initial_wrist=(-50.0, 50.0))
    np.testing.assert_array_equal(far[:, w], np.broadcast_to([low[0], high[1]], far[:, w].shape))
    _, _, other = _starts(seed=0, initial_wrist=(50.0, -50.0))
    np.testing.assert_array_equal(other[:, w], np.broadcast_to([high[0], low[1]], other[:, w].shape))
    rest = np.delete(np.arange(model.nu), w)
    np.testing.assert_array_equal(far[:, rest], _starts(seed=0)[2][:, rest])


def test_the_full_synergy_sets_name_their_inputs_and_refuse_a_cut():
    """full20 / full18: one input per actuator (full18 without the two wrist actuators), named after
    them; their sizes are fixed, so num_synergies other than it is refused; the default set is adhoc."""
    from torchhand.envs import hand_model as _hand

    hand = _hand("cube")
    full20, full18 = make_synergy("full20"), make_synergy("full18")
    assert (full20.name, full18.name, make_synergy().name) == ("full20", "full18", "adhoc")
    assert full20.input_names == tuple(hand.actuator_names)
    wrist = {hand.actuator_names[i] for i in hand.wrist_index}
    assert full18.input_names == tuple(n for n in hand.actuator_names if n not in wrist) and len(wrist) == 2
    for name, k in (("full20", 20), ("full18", 18), ("adhoc", 7)):
        make_synergy(name, num_synergies=k)  # its own size is fine
        with pytest.raises(ValueError, match=f"num_synergies=5 out of range: '{name}' has exactly {k} inputs"):
            make_synergy(name, num_synergies=5)


def test_adhoc_synergy_targets_stay_in_range_and_use_all_of_it():
    """Each ad hoc input spans exactly the part of its group's range every coupled actuator can
    follow (``_adhoc``'s docstring): at inputs of -1 and +1 every actuator target (action units,
    [-1, 1]) stays in range, and at each end at least one member of the group reaches its bound.
    Checked on the little finger (LFJ4 at 0.5) and thumb (THJ0 at 0.7) couplings too, where a
    bound divided by the coupling differs from one multiplied by it."""
    from torchhand.synergies import ADHOC_GROUPS, make_synergy

    syn = make_synergy("adhoc")
    k = syn.matrix.shape[1]
    assert k == len(ADHOC_GROUPS)
    for i in range(k):
        members = syn.matrix[:, i].abs() > 0
        for end in (-1.0, 1.0):
            s = torch.zeros(k)
            s[i] = end
            target = (syn.matrix @ s + syn.offset)[members]
            assert (target.abs() <= 1 + 1e-5).all(), (i, end, target)
            assert (target.abs() >= 1 - 1e-5).any(), (i, end, target)  # the range is used to its bound
