"""The MuJoCo Warp backend (``backend="warp"``) on Warp's CPU device: parity with the native backend,
tasks, partial resets, restarts, seeding, and the errors without MuJoCo Warp or without a GPU.

Every test that steps the physics is ``slow``: the first MuJoCo Warp call of a process compiles
Warp's kernels for this model, which takes minutes the first time on a machine (cold cache) and
seconds afterwards (Warp's kernel cache: ``$TORCHHAND_WARP_CACHE``, else Warp's default). Run them
with ``pytest -m slow tests/test_warp_backend.py`` (docs/testing.md has the timings). They skip
where ``mujoco_warp`` is not installed (``pip install torchhand[warp]``).

**The tolerance** (:data:`TOL`). The native backend is MuJoCo C in float64; MuJoCo Warp computes in
float32 (relative rounding 6e-8 per operation) with its own collision kernels (GJK/EPA for the
egg's ellipsoid, where MuJoCo C uses its native CCD) and a parallel Newton solver. The two are not
bit-identical, and the difference grows through contacts: one env step is 20 substeps, each a
constraint solve whose contact forces are not unique (pyramidal cones, several contacts per
finger pad), so a 1e-7 difference in a contact's position becomes ~1e-4 in a touch reading within
a step. Measured by this test (4 hands, randomized starts; the largest error over the hands; the
touch readings reach ~4): after both backends' own settle of the same seed's starts, and after 5
steps of a relative-control random walk from the same (native's settled) states:

======== ============ ======= =========== ========== ========= =========
object   when         touch   object_pose object_vel joint_pos joint_vel
======== ============ ======= =========== ========== ========= =========
cube     start        9.1e-5  6.7e-5      2.5e-4     1.0e-6    1.2e-5
cube     5 steps      3.0e-4  2.7e-6      5.2e-4     1.3e-6    6.3e-5
egg      start        2.7e-4  1.7e-5      6.4e-5     2.1e-6    4.5e-5
egg      5 steps      4.6e-4  5.1e-6      8.0e-4     2.0e-6    2.0e-4
pen      start        4.3e-5  8.9e-7      4.4e-5     3.0e-7    7.3e-6
pen      5 steps      5.8e-5  2.4e-6      6.7e-5     3.0e-7    7.1e-6
======== ============ ======= =========== ========== ========= =========

Other action sequences go further: a walk from the unrandomized cube start reached 2.3e-3 (touch),
4.1e-5 (pose), 1.2e-2 (object velocity), 4.0e-5 (joints) and 5.6e-3 (joint velocity) at its 5th
step, where a contact came and went. The bounds are ~5-10x the largest of all those; over a longer
horizon the two drift apart as two float64 runs with a 1e-7 perturbation would (chaos through
contacts), so parity is checked for a few steps, as a physics engine's port is. They are far below what a wrong backend gives: one
substep fewer per step, sensors read after the last substep, control targets off by 10 % of their
range, touch addresses off by one, or the pool's starts taken in the wrong order each fail it
(tried by planting each). One deviation stays below them: carrying MuJoCo Warp's warm start over
from the previous env step instead of zeroing it changes nothing measurable here (its Newton solve
converges to the same forces within float32 noise), so the zeroing, kept for fidelity to the
native backend (where it decides bit-parity with gym), is not pinned by this test.
"""

import sys

import mujoco
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchhand import keys, make_base_env, make_env
from torchhand.errors import UserError

from conftest import ALL_OBJECTS, ALL_TASKS, ROOT

N_ENVS = 4
N_STEPS = 5
#: max |warp - native| per observation after N_STEPS steps from the same state (module docstring)
TOL = {
    keys.TOUCH: 2e-2,
    keys.OBJECT_POSE: 3e-4,
    keys.OBJECT_VEL: 1e-1,
    keys.JOINT_POS: 3e-4,
    keys.JOINT_VEL: 5e-2,
    keys.ACTUATOR_POS: 1e-3,  # joint_pos over half ranges of 0.35-1.6 rad
}


@pytest.fixture(scope="module")
def warp():
    return pytest.importorskip("mujoco_warp", reason="backend='warp' needs MuJoCo Warp: pip install torchhand[warp]")


def walk(n_steps, start, seed=0, max_delta=0.1):
    """Actions of a relative-control random walk from ``start`` [N, 20] (what DeltaActionClip sends)."""
    g = torch.Generator().manual_seed(seed)
    a, out = start.clone(), []
    for _ in range(n_steps):
        a = (a + (torch.rand(a.shape, generator=g) * 2 - 1) * max_delta).clamp(-1, 1)
        out.append(a)
    return out


def run(env, td, acts):
    frames = []
    for a in acts:
        td = env.step(td.clone().set("action", a))["next"]
        frames.append(td)
    return torch.stack(frames)


def max_errors(a, b, names=TOL):
    return {k: float((a[k] - b[k]).abs().max()) for k in names}


# --- without the physics: the errors --------------------------------------------------------------
def test_missing_package_names_the_fix(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)  # `import mujoco_warp` raises ImportError
    from torchhand.envs.warp_backend import WarpUnavailable

    with pytest.raises(WarpUnavailable, match=r"pip install torchhand\[warp\]") as err:
        make_base_env("cube", backend="warp", num_envs=2)
    assert isinstance(err.value, ImportError) and isinstance(err.value, UserError)


def test_native_only_options_are_refused():
    with pytest.raises(ValueError, match="num_threads=2 sets the native backend's rollout threads"):
        make_base_env("cube", backend="warp", num_envs=2, num_threads=2)


def test_cuda_without_a_gpu_is_a_clear_error(warp):
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("this machine has a CUDA device")
    from torchhand.envs.warp_backend import WarpUnavailable

    with pytest.raises(WarpUnavailable, match="device='cuda': Warp finds no CUDA device"):
        make_base_env("cube", backend="warp", num_envs=2, device="cuda")


def _compose(*overrides):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("train", overrides=["run_dir=unused", *overrides])


def test_warp_gpu_config_composes_and_validates():
    from torchhand.training.config import fit_budget
    from torchhand.training.schema import validate

    cfg = _compose("env=warp_gpu", "device=cuda")  # python -m recipes.train env=warp_gpu device=cuda
    assert cfg.env.backend == "warp" and cfg.env.num_envs == 4096 and cfg.env.device == "cuda"
    validate(cfg)
    fitted, _ = fit_budget(cfg.copy())
    assert fitted.algo.frames_per_batch % 4096 == 0  # whole env steps of the batch, as for native


# --- on Warp's CPU device ----------------------------------------------------------------------------
@pytest.mark.slow
def test_specs_and_batch(warp):
    env = make_base_env("egg", backend="warp", num_envs=2, seed=0)
    check_env_specs(env)
    assert env.batch_size == (2,) and env.action_spec.shape == (2, 20)
    native = make_base_env("egg", num_envs=2)
    assert env.observation_spec == native.observation_spec and env.action_spec == native.action_spec
    one = make_base_env("egg", backend="warp", seed=0)  # one unbatched hand, like the other backends
    assert one.batch_size == torch.Size([]) and one.rollout(2)[keys.TOUCH].shape == (2, 92)


@pytest.mark.slow
@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_parity_with_native(warp, object):
    options = dict(num_envs=N_ENVS, seed=0, randomize_position=True, randomize_orientation=object != "pen")
    native = make_base_env(object, **options)
    wenv = make_base_env(object, backend="warp", **options)
    td_n, td_w = native.reset(), wenv.reset()
    # 1. the same seed draws the same starts, and both settle them alike
    assert torch.equal(td_w[keys.REST_CTRL], td_n[keys.REST_CTRL])
    start = max_errors(td_w, td_n)
    # 2. the same actions from the same state (the native hands' settled states loaded into Warp)
    data = mujoco.MjData(native.hand.model)
    for i in range(N_ENVS):
        native.base_env.to_mjdata(i, data)
        data.sensordata[:] = native.base_env.sensordata[i]
        wenv.base_env.load_mjdata(i, data, rest_ctrl=native.base_env.rest_ctrl[i])
    acts = walk(N_STEPS, td_n[keys.REST_CTRL])
    a, b = run(wenv, td_n, acts), run(native, td_n, acts)
    steps = max_errors(a, b)
    print(object, "start", start, "steps", steps)
    for key, tol in TOL.items():
        assert start[key] <= tol and steps[key] <= tol, (key, start[key], steps[key], tol)
    assert (b[keys.TOUCH] > 0.1).any()  # contacts: the touch comparison means something
    moved = (b[keys.JOINT_POS][-1] - td_n[keys.JOINT_POS]).abs().max()
    assert moved > 30 * TOL[keys.JOINT_POS]  # the hands moved far more than the tolerance
    assert not a[keys.SIM_RESET].any() and not b[keys.SIM_RESET].any()


@pytest.mark.slow
def test_the_training_config_builds_a_warp_env(warp):
    from torchhand.training.envs import env_from_cfg

    cfg = _compose("env=warp_gpu", "device=cpu", "env.num_envs=2")
    env = env_from_cfg(cfg, seed=0)
    assert env.base_env.__class__.__name__ == "WarpHandEnv" and env.batch_size == (2,)
    td = env.rollout(2, break_when_any_done=False)
    assert torch.isfinite(td["next", keys.STATE]).all()


@pytest.mark.slow
@pytest.mark.parametrize("task", ALL_TASKS)
def test_every_task_runs_on_warp(warp, task):
    env = make_env(task, "pen", backend="warp", num_envs=2, seed=0, max_steps=2)
    check_env_specs(env)
    td = env.rollout(3, break_when_any_done=False)  # across an episode end
    assert torch.isfinite(td["next", keys.REWARD]).all() and torch.isfinite(td["next", keys.STATE]).all()


@pytest.mark.slow
def test_lift_reward_and_termination_agree(warp):
    envs = [make_env("lift", "cube", backend=backend, num_envs=N_ENVS, seed=3) for backend in ("native", "warp")]
    starts = [e.reset() for e in envs]
    g = torch.Generator().manual_seed(0)
    acts = [torch.rand(N_ENVS, envs[0].action_spec.shape[-1], generator=g) * 2 - 1 for _ in range(N_STEPS)]
    b, a = (run(e, td, acts) for e, td in zip(envs, starts))
    assert torch.equal(a[keys.TERMINATED], b[keys.TERMINATED]) and torch.equal(a[keys.DONE], b[keys.DONE])
    assert torch.equal(a["off_palm"], b["off_palm"])
    torch.testing.assert_close(a[keys.REWARD], b[keys.REWARD], atol=2e-3, rtol=0)
    for term in ("palm", "height", "drop"):
        torch.testing.assert_close(a[keys.reward_term(term)], b[keys.reward_term(term)], atol=2e-3, rtol=0)
    assert b[keys.reward_term("height")].abs().max() > 0.01  # the rewards are not all zero


@pytest.mark.slow
def test_partial_reset_leaves_the_other_hands(warp):
    envs = [make_base_env("egg", backend="warp", num_envs=N_ENVS, seed=1, randomize_orientation=True) for _ in range(2)]
    tds = [e.reset() for e in envs]
    assert torch.equal(tds[0][keys.OBJECT_POSE], tds[1][keys.OBJECT_POSE])  # same seed, same starts
    acts = walk(3, tds[0][keys.REST_CTRL])
    tds = [run(e, td, acts)[-1] for e, td in zip(envs, tds)]
    for key in TOL:  # worlds are independent and Warp's CPU device deterministic: bit for bit
        assert torch.equal(tds[0][key], tds[1][key]), key
    mask = torch.tensor([[False], [True], [False], [False]])
    after = envs[0].reset(tds[0].clone().set("_reset", mask))
    others = [0, 2, 3]
    assert torch.equal(after[keys.OBJECT_POSE][others], tds[1][keys.OBJECT_POSE][others])
    assert not torch.equal(after[keys.OBJECT_POSE][1], tds[1][keys.OBJECT_POSE][1])
    assert after[keys.STEP_COUNT][1].item() == 0 and after[keys.STEP_COUNT][0].item() == 3
    more = walk(2, tds[1][keys.ACTUATOR_POS], seed=5)
    x, y = run(envs[0], after, more), run(envs[1], tds[1], more)
    for key in TOL:  # the other hands go on exactly as without the reset
        assert torch.equal(x[key][:, others], y[key][:, others]), key


@pytest.mark.slow
def test_graphs_replay_the_same_physics(warp):
    """The captured graphs (the default) give the physics of MuJoCo Warp's kernels launched one by one."""
    envs = [make_base_env("cube", backend="warp", num_envs=2, seed=2, randomize_orientation=True) for _ in range(2)]
    envs[1].base_env.use_graph = False
    tds = [e.reset() for e in envs]
    acts = walk(3, tds[0][keys.REST_CTRL], seed=3)
    a, b = (run(e, td, acts) for e, td in zip(envs, tds))
    for key in TOL:
        assert torch.equal(tds[0][key], tds[1][key]) and torch.equal(a[key], b[key]), key
    assert envs[0].base_env._graphs and not envs[1].base_env._graphs


@pytest.mark.slow
def test_unstable_hand_restarts_alone(warp):
    env = make_base_env("pen", backend="warp", num_envs=3, seed=0)
    td = env.reset()
    env.base_env._tensors["qvel"][2, 0] = float("nan")  # hand 2's physics blows up
    out = env.step(td.set("action", td[keys.REST_CTRL]))["next"]
    assert out[keys.SIM_RESET].flatten().tolist() == [False, False, True]
    assert out[keys.TRUNCATED].flatten().tolist() == [False, False, True]
    assert torch.isfinite(out[keys.JOINT_VEL]).all() and env.base_env.sim_resets == 1


@pytest.mark.slow
def test_seed_and_episode_ends(warp):
    env = make_env("lift", "egg", backend="warp", num_envs=2, seed=4, max_steps=3)
    td = env.rollout(7, break_when_any_done=False)  # crosses episode ends: automatic partial resets
    assert torch.isfinite(td["next", keys.STATE]).all() and td["next", keys.DONE].sum() >= 4
    env.reset(td[:, -1]["next"].clone().set("_reset", torch.tensor([[True], [False]])))  # leaves a settled start in the pool
    again = make_env("lift", "egg", backend="warp", num_envs=2, seed=0, max_steps=3)
    env.set_seed(4), again.set_seed(4)  # the same seed: the same starts, whatever came before
    torch.manual_seed(0)
    first = env.rollout(4, break_when_any_done=False)
    torch.manual_seed(0)
    second = again.rollout(4, break_when_any_done=False)
    assert torch.equal(first["next", keys.STATE], second["next", keys.STATE])
