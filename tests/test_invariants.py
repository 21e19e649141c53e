"""Invariants a one-line slip breaks without any other test noticing: the index tables agree with
MuJoCo's own names, a partial reset leaves the other hands exactly as they were, a reset depends on
the seed alone, the zoo export keeps what it promises, evaluation statistics are those of the
episodes played, and the configs hold the values the docs (and the thesis) state."""

import json
import math
import re

import mujoco
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs import StepCounter
from torchrl.envs.utils import step_mdp

from torchhand import keys, make_base_env, make_env
from torchhand.envs import hand_model
from torchhand.envs.constants import (
    OBJECT_GEOM,
    OBJECT_JOINT,
    OBJECT_SITE,
    PALM_SENSORS,
    TOUCH_SENSOR_PREFIX,
    WRIST_ACTUATORS,
)
from torchhand.envs.model import RESET_MIN_HEIGHT
from torchhand.tasks import TASKS, rewards
from torchhand.transforms import DeltaActionClip
from torchhand.transforms.walk import transforms_of

from conftest import ALL_OBJECTS, ALL_TASKS, ROOT, per_hand_arrays, state_tensors

CONF = ROOT / "conf"
SENSOR, JOINT, ACTUATOR, SITE = (mujoco.mjtObj.mjOBJ_SENSOR, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                 mujoco.mjtObj.mjOBJ_SITE)


def make_cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("config", overrides=["run_dir=unused", *overrides])  # never written: no training runs here


def name(model, kind, i) -> str:
    return mujoco.mj_id2name(model, kind, int(i)) or ""


# --- 1. index tables against MuJoCo's own names ------------------------------------------------
@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_touch_table_names_each_sensor_at_its_own_address(object):
    """``touch_names[i]`` is the sensor whose reading ``touch_adr[i]`` addresses, by MuJoCo's own
    name of the sensor at that address: the two lists cannot drift apart (a name table out of step
    with the addresses makes every name-based lookup, the palm sensors first, point elsewhere)."""
    hand = hand_model(object)
    m = hand.model
    at_address = {int(m.sensor_adr[s]): s for s in range(m.nsensor)}
    model_touch = [name(m, SENSOR, s) for s in range(m.nsensor) if name(m, SENSOR, s).startswith(TOUCH_SENSOR_PREFIX)]
    assert list(hand.touch_names) == model_touch and len(model_touch) == 92  # every TS_ sensor, in model order
    assert len(hand.touch_adr) == len(hand.touch_names)
    for i, (sensor_name, adr) in enumerate(zip(hand.touch_names, hand.touch_adr)):
        s = at_address[int(adr)]
        assert name(m, SENSOR, s) == sensor_name, f"touch entry {i}: address {adr} is {name(m, SENSOR, s)}"
        assert m.sensor_type[s] == mujoco.mjtSensor.mjSENS_TOUCH and m.sensor_dim[s] == 1
        assert m.sensor(sensor_name).adr[0] == adr
        # a touch sensor reads the site of its name (robot0:TS_x on robot0:T_x)
        assert name(m, SITE, m.sensor_objid[s]) == sensor_name.replace("robot0:TS_", "robot0:T_")


@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_palm_sensors_are_the_sensors_on_the_palm(object):
    """The lift task's palm term reads the sensors that sit on the palm (thesis Figure 3.8: the
    eight pads on the palm body and the little-finger metacarpal's front), found by the body their
    site belongs to, not by the library's tables; a reading put at each sensor's own sensordata
    address pays -1 exactly when that sensor is one of them."""
    from torchhand.tasks import LiftTask

    hand = hand_model(object)
    m = hand.model
    assert [hand.touch_names[i] for i in hand.palm_index] == list(PALM_SENSORS)
    body = {n: name(m, mujoco.mjtObj.mjOBJ_BODY, m.site_bodyid[m.sensor(n).objid[0]]) for n in hand.touch_names}
    on_palm = {n for n, b in body.items() if b == "robot0:palm"} | {n for n, b in body.items()
                                                                     if b == "robot0:lfmetacarpal" and n.endswith("_front")}
    assert on_palm == set(PALM_SENSORS)
    task = LiftTask(hand)
    sensordata = np.zeros((len(hand.touch_names), m.nsensordata))
    for row, n in enumerate(hand.touch_names):
        sensordata[row, m.sensor(n).adr[0]] = 0.7  # sensor n, and only it, touches
    touch = torch.as_tensor(sensordata[:, hand.touch_adr], dtype=torch.float32)  # what the backends observe
    palm = rewards.palm_term(touch, task.palm_index).flatten().tolist()
    assert palm == [-1.0 if n in on_palm else 1.0 for n in hand.touch_names]


@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_joint_actuator_and_object_tables_follow_mujocos_names(object):
    """Actuators, the joints they drive, the hand joints' qpos/qvel addresses, the wrist, the object's
    free joint, its site and geom: each table entry is the model's entry of that name."""
    hand = hand_model(object)
    m = hand.model
    assert list(hand.actuator_names) == [name(m, ACTUATOR, a) for a in range(m.nu)]
    hand_joints = [name(m, JOINT, j) for j in range(m.njnt) if name(m, JOINT, j).startswith("robot0:")]
    assert list(hand.hand_joint_names) == hand_joints and len(hand_joints) == 24
    for j, joint in enumerate(hand.hand_joint_names):
        assert hand.hand_qpos_adr[j] == m.joint(joint).qposadr[0] and hand.hand_dof_adr[j] == m.joint(joint).dofadr[0]
    for a, actuator in enumerate(hand.actuator_names):
        driven = name(m, JOINT, m.actuator_trnid[a, 0])
        assert hand.hand_joint_names[hand.actuator_joint[a]] == driven == actuator.replace("robot0:A_", "robot0:")
        np.testing.assert_array_equal([hand.ctrl_low[a], hand.ctrl_high[a]], m.actuator(actuator).ctrlrange)
    assert [hand.actuator_names[i] for i in hand.wrist_index] == list(WRIST_ACTUATORS)
    assert [hand.hand_joint_names[hand.actuator_joint[i]] for i in hand.wrist_index] == ["robot0:WRJ1", "robot0:WRJ0"]
    obj = m.joint(OBJECT_JOINT)
    assert obj.type[0] == mujoco.mjtJoint.mjJNT_FREE
    np.testing.assert_array_equal(hand.object_qpos_adr, np.arange(obj.qposadr[0], obj.qposadr[0] + 7))
    np.testing.assert_array_equal(hand.object_dof_adr, np.arange(obj.dofadr[0], obj.dofadr[0] + 6))
    assert name(m, SITE, hand.object_site) == OBJECT_SITE
    assert hand.object_rbound == m.geom_rbound[m.geom(OBJECT_GEOM).id]


@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_native_observations_are_mujocos_named_entries(object):
    """Each entry of the native backend's observations is the MuJoCo quantity of its name, read
    through MuJoCo's named accessors (``data.joint(name)``, ``model.sensor(name).adr``) on the
    hand's own physics state, after steps with contact, for two hands at once."""
    env = make_base_env(object, num_envs=2, seed=1, randomize_orientation=True)
    base, hand = env.base_env, env.hand
    td = env.reset()
    generator = torch.Generator().manual_seed(0)
    for _ in range(6):
        td = env.step(td.set("action", torch.rand(2, 20, generator=generator) * 2 - 1))["next"]
    assert (td[keys.TOUCH] > 0).any()  # contacts: the touch comparison means something
    m, data = hand.model, mujoco.MjData(hand.model)
    for i in range(2):
        base.to_mjdata(i, data)
        touch = [base.sensordata[i, m.sensor(n).adr[0]] for n in hand.touch_names]
        np.testing.assert_array_equal(td[keys.TOUCH][i].numpy(), np.float32(touch))
        joint_pos = [data.joint(n).qpos[0] for n in hand.hand_joint_names]
        np.testing.assert_array_equal(td[keys.JOINT_POS][i].numpy(), np.float32(joint_pos))
        np.testing.assert_array_equal(td[keys.JOINT_VEL][i].numpy(), np.float32([data.joint(n).qvel[0] for n in hand.hand_joint_names]))
        np.testing.assert_array_equal(td[keys.OBJECT_POSE][i].numpy(), np.float32(data.joint(OBJECT_JOINT).qpos))
        np.testing.assert_array_equal(td[keys.OBJECT_VEL][i].numpy(), np.float32(data.joint(OBJECT_JOINT).qvel))
        driven = [data.joint(name(m, JOINT, m.actuator_trnid[a, 0])).qpos[0] for a in range(m.nu)]
        low, high = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
        units = (np.array(driven) - (high + low) / 2) / ((high - low) / 2)
        np.testing.assert_allclose(td[keys.ACTUATOR_POS][i].numpy(), units, atol=1e-6)


class NoGLRenderer:
    """Stands in for ``mujoco.Renderer`` (no OpenGL needed): the touch-site table is the subject."""

    def __init__(self, model, height, width):
        self.shape = (height, width, 3)

    def update_scene(self, data, camera=None):
        pass

    def render(self):
        return np.zeros(self.shape, np.uint8)

    def close(self):
        pass


@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_the_renderer_lights_the_site_of_each_touching_sensor(object, monkeypatch):
    """``HandRenderer`` colours the site of the sensor that reads a contact, by MuJoCo's names:
    a reading at one sensor's sensordata address lights that sensor's own site and no other."""
    from torchhand import render

    monkeypatch.setattr(render.mujoco, "Renderer", NoGLRenderer)
    env = make_env("lift", object, seed=0)
    renderer = render.HandRenderer(env, width=8, height=8)
    m, hand = renderer.model, env.hand
    env.reset()
    renderer.frame(torch.zeros(hand.n_touch))
    dark = m.site_rgba.copy()
    for n in (*PALM_SENSORS[:2], "robot0:TS_fftip_front_left", "robot0:TS_lfmetacarpal_front", hand.touch_names[-1]):
        sensordata = np.zeros(m.nsensordata)
        sensordata[m.sensor(n).adr[0]] = 1.0
        renderer.frame(torch.as_tensor(sensordata[hand.touch_adr]))
        lit = {name(m, SITE, s) for s in range(m.nsite) if not np.array_equal(m.site_rgba[s], dark[s])}
        site = n.replace("robot0:TS_", "robot0:T_")
        assert lit == {site} and np.array_equal(m.site_rgba[m.site(site).id], render.TOUCH_ON), n
    renderer.close()


# --- 2. a partial reset keeps the other hands -------------------------------------------------
MASK = torch.tensor([[True], [False], [True], [False]])
KEEP = ~MASK.flatten()


def hand_buffers(env, *, physics=True):
    """Every per-hand buffer of ``env``: the base env's physics (``physics``) and each transform's."""
    n = env.batch_size[0]
    out = per_hand_arrays(vars(env.base_env), n, type(env.base_env).__name__) if physics else []
    for t in transforms_of(env):
        out += per_hand_arrays(vars(t), n, type(t).__name__)
    return out


def scramble(env, seed):
    """Give each transform's per-hand buffers a history a fresh reset would not recompute (bools
    flipped at random, counts raised, floats swapped between hands), the same way in every run: a
    reset that wipes the buffers of the hands it should keep then shows, even a few steps in."""
    scramble_buffers(hand_buffers(env, physics=False), seed)


def scramble_buffers(buffers, seed):
    generator = torch.Generator().manual_seed(seed)
    for container, k, _ in buffers:
        v = torch.as_tensor(container[k])
        if v.dtype == torch.bool:
            new = v ^ (torch.rand(v.shape, generator=generator) < 0.5)
        elif not v.is_floating_point():
            new = v + torch.randint(1, 5, v.shape, generator=generator, dtype=v.dtype)
        else:
            new = v.roll(1, dims=0)
        container[k] = new


def scramble_task_state(td, seed):
    """The same for the tasks' episode state, which the tensordict carries (the task object keeps
    none): the next calls read it from there."""
    if keys.TASK_STATE in td.keys():
        state = dict(td[keys.TASK_STATE].items())
        scramble_buffers([(state, k, k) for k in state], seed)
        td.set(keys.TASK_STATE, TensorDict(state, batch_size=td.batch_size))


def _snapshot(env, td):
    carried = dict(td[keys.TASK_STATE].items()) if keys.TASK_STATE in td.keys() else {}
    return {**{path: torch.as_tensor(container[k]).clone() for container, k, path in hand_buffers(env)},
            **{f"task_state.{k}": v.clone() for k, v in carried.items()}}


def play(build, reset_some: bool, *, before=3, after=2, freeze=None):
    """``before`` steps, then (``reset_some``) a partial reset of the hands in MASK as a collector
    does it, then ``after`` steps; the same actions either way. Returns the tensordict the policy
    sees after the reset point, the per-hand buffers there, and the steps after it."""
    env = build()
    generator = torch.Generator().manual_seed(0)
    acts = [torch.rand(env.action_spec.shape, generator=generator) * 2 - 1 for _ in range(before + after)]
    td = env.reset()
    for a in acts[:before]:
        td = step_mdp(env.step(td.set(keys.ACTION, a)))
    if freeze is not None:
        freeze(env)
    scramble(env, seed=1)
    scramble_task_state(td, seed=2)
    if reset_some:
        td = env.reset(td.set("_reset", MASK.clone()))
    at_reset, buffers = td.clone(), _snapshot(env, td)
    steps = []
    for a in acts[before:]:
        stepped = env.step(td.set(keys.ACTION, a))
        steps.append(stepped["next"].clone())
        td = step_mdp(stepped)
    return at_reset, buffers, steps


def assert_others_kept(build, task, freeze=None):
    (reset_td, reset_buf, reset_steps), (ref_td, ref_buf, ref_steps) = (play(build, True, freeze=freeze),
                                                                        play(build, False, freeze=freeze))
    assert reset_buf.keys() == ref_buf.keys()
    own = [p for p in reset_buf if not p.startswith("NativeHandEnv")]
    # stabilize and lift keep nothing per hand across steps (lift's metric is a function of the step)
    assert own or task in ("stabilize", "lift"), "no per-hand buffer found: the comparison would mean nothing"
    for path, value in reset_buf.items():
        assert torch.equal(value[KEEP], ref_buf[path][KEEP]), f"{path}: the reset changed hands it did not reset"
    for key in ref_td.keys(True, True):
        if key != "_reset":
            assert torch.equal(reset_td[key][KEEP], ref_td[key][KEEP]), f"{key} after the reset"
    for t, (a, b) in enumerate(zip(reset_steps, ref_steps)):
        for key in b.keys(True, True):
            assert torch.equal(a[key][KEEP], b[key][KEEP]), f"{key} at step {t + 1} after the reset"
    # and the masked hands were restarted: a new episode, a new physics state
    assert (reset_td[keys.STEP_COUNT][~KEEP] == 0).all() and (ref_td[keys.STEP_COUNT][~KEEP] > 0).all()
    state = reset_buf["NativeHandEnv.state"]
    assert all(not torch.equal(state[i], ref_buf["NativeHandEnv.state"][i]) for i in np.flatnonzero(~KEEP))


@pytest.mark.parametrize("object", ALL_OBJECTS)
@pytest.mark.parametrize("task", ALL_TASKS)
def test_a_partial_reset_keeps_every_other_hand_as_it_was(task, object):
    """TorchRL's collectors reset only the hands whose episode ended (``_reset`` mask). The hands
    that go on must be untouched: their physics, every transform's per-hand buffers (the task's
    episode state: visited cells, goals, counts; relative control's targets; the previous
    touch) and everything the next steps write for them are those of a run without that reset."""
    assert_others_kept(lambda: make_env(task, object, num_envs=4, seed=7, randomize_orientation=True, max_steps=50), task)


@pytest.mark.parametrize("task", ALL_TASKS)
def test_a_partial_reset_keeps_the_other_hands_of_a_training_env(task):
    """The same for the training env of ``env_from_cfg`` with every optional transform: the frozen
    observation normalization (its statistics are shared by the batch; frozen, each hand's
    normalized state is its own), the forward model's code and the code beside the state."""
    from torchhand.training.envs import env_from_cfg, obs_norm_of

    cfg = make_cfg(f"task={task}", "object=cube", "env.num_envs=4", "env.obs_norm=true", "fm=on", "fm.inputs=latent+state",
                   "task.options.max_steps=50")
    assert_others_kept(lambda: env_from_cfg(cfg, seed=3), task, freeze=lambda env: obs_norm_of(env).freeze())


# --- 5. the native reset, the zoo export, evaluation statistics, the configs' constants --------
RESET_OPTIONS = {"randomize_position": True, "randomize_orientation": True, "initial_wrist": "random"}


def _start(env):
    td = env.reset()
    out = {k: td[k].clone() for k in (keys.TOUCH, keys.OBJECT_POSE, keys.OBJECT_VEL, keys.JOINT_POS, keys.JOINT_VEL,
                                       keys.ACTUATOR_POS, keys.REST_CTRL)}
    if hasattr(env.base_env, "state"):  # the native backend's full physics state and raw sensors
        out.update(state=torch.as_tensor(env.base_env.state.copy()), sensordata=torch.as_tensor(env.base_env.sensordata.copy()))
    return out


@pytest.mark.parametrize("backend", ["native", "gym"])
@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_an_episode_start_depends_on_the_seed_alone(object, backend):
    """A reset after an episode of violent actions (seeded otherwise) and reseeding starts exactly as
    a fresh env with that seed does: no velocity, time, touch reading or rest control of the
    previous episode leaks into the next, and the seed decides everything."""
    kwargs = {"num_envs": 2} if backend == "native" else {}
    fresh = _start(make_base_env(object, backend=backend, seed=11, **RESET_OPTIONS, **kwargs))
    used = make_base_env(object, backend=backend, seed=5, **RESET_OPTIONS, **kwargs)
    td = used.reset()
    for sign in (1.0, -1.0, 1.0, -1.0, 1.0):
        td = used.step(td.set(keys.ACTION, torch.full(used.action_spec.shape, sign)))["next"]
    assert td[keys.JOINT_VEL].abs().max() > 0.1  # moving when the next episode starts
    used.set_seed(11)
    again = _start(used)
    for key, value in fresh.items():
        assert torch.equal(again[key], value), f"{key} of the start after an episode differs from a fresh start"


def test_a_start_whose_object_fell_during_the_settle_is_drawn_again():
    """gymnasium-robotics retries a reset whose object fell during the settle; the native backend
    does too, hand by hand: with a position noise wide enough that some pens fall, every start has
    the object on the palm, and more starts than hands were drawn."""
    from torchhand.envs.reset import ResetOptions, sample_starts

    env = make_base_env("pen", num_envs=16, seed=0, randomize_position=True, position_std=0.05)
    z = env.reset()[keys.OBJECT_POSE][:, 2]
    assert (z > RESET_MIN_HEIGHT).all(), z
    once = np.random.default_rng(0)
    sample_starts(env.hand, env.base_env._init_qpos, ResetOptions(randomize_position=True, position_std=0.05), once, 16)
    assert env.base_env.rng.bit_generator.state != once.bit_generator.state  # some starts were drawn again


def test_zoo_export_keeps_the_runs_meta_and_the_other_entries(tmp_path):
    """``zoo.export`` of a full training checkpoint: the entry holds the actor and the observation
    statistics, value for value, no critic, optimizer or generator state; its meta is the run's,
    unchanged, plus its zoo name and source; ``metrics.json`` keeps the entries already shipped;
    the source checkpoint is left as it was."""
    from torchhand import zoo
    from torchhand.training import algo_config, env_settings, load_checkpoint, run_settings, save_checkpoint
    from torchhand.training.agents import make_agent
    from torchhand.training.envs import env_from_cfg, policy_keys
    from torchhand.training.train import Run, _payload

    cfg = make_cfg("task=lift", "object=egg", "env.num_envs=2", "env.obs_norm=true")
    env = env_from_cfg(cfg, seed=0)
    env.rollout(4, break_when_any_done=False)  # statistics away from their start
    agent = make_agent(cfg, env, *policy_keys(cfg))
    typed = run_settings(cfg), env_settings(cfg), algo_config(cfg.algo)
    source = save_checkpoint(tmp_path / "run" / "checkpoints" / "last.pt", _payload(*typed, Run(tmp_path / "run"), agent, env, frames=96))
    saved = load_checkpoint(source)
    assert {"critic", "obs_norm"} <= set(saved["modules"]) and saved["optimizers"] and saved["rng"]
    out = tmp_path / "zoo"
    out.mkdir()
    (out / "metrics.json").write_text(json.dumps({"shipped-before": {"episodes": 1000}}))

    file = zoo.export(source, "mine", evaluation={"episodes": 3}, out_dir=out)
    shipped = torch.load(file, weights_only=True)
    assert json.loads((out / "metrics.json").read_text()) == {"shipped-before": {"episodes": 1000}, "mine": {"episodes": 3}}
    assert set(shipped) == {"version", "meta", "modules"} and set(shipped["modules"]) == {"actor", "obs_norm"}
    assert {k: v for k, v in shipped["meta"].items() if k != "zoo"} == saved["meta"]
    assert shipped["meta"]["zoo"] == {"name": "mine", "source": str(source)}
    ours, theirs = state_tensors(shipped["modules"]), state_tensors({k: saved["modules"][k] for k in ("actor", "obs_norm")})
    assert ours.keys() == theirs.keys() and all(torch.equal(ours[k], v) for k, v in theirs.items())
    again = state_tensors(load_checkpoint(source)["modules"])
    assert all(torch.equal(again[k], v) for k, v in state_tensors(saved["modules"]).items())


def _episode(values):
    td = {"next": {k: torch.as_tensor(v).reshape(-1, 1) for k, v in values.items()}}
    return TensorDict(td, batch_size=[len(next(iter(values.values())))])


@pytest.mark.parametrize("task", ALL_TASKS)
def test_each_tasks_episode_metric_is_its_documented_reduction(task):
    """Per episode, on hand-made metric series: lift's share of steps off the palm (the mean over the
    steps), explore's distinct orientations and rotate's goals at the episode's end (they count up),
    stabilize's length (its step count at the end)."""
    from torchhand.training.evaluate import episode_metric

    series = {"lift": [False, True, True, False, True], "explore": [1, 2, 2, 4, 5], "rotate": [0, 0, 1, 1, 2],
              "stabilize": [1, 2, 3, 4, 5]}[task]
    expected = {"lift": 3 / 5, "explore": 5, "rotate": 2, "stabilize": 5}[task]
    assert episode_metric(task, _episode({TASKS[task].metric_key: series})) == pytest.approx(expected)


@pytest.mark.parametrize("task", ALL_TASKS)
def test_evaluation_statistics_are_those_of_the_episodes_it_played(task):
    """``evaluate_policy`` on 3 hands for 5 episodes (two rounds, the second counting 2 hands):
    recomputed from the steps it took, independently of its own bookkeeping: each counted hand's
    first episode (up to its first ``done``), its length, the sum of its rewards (not the episode
    reward's accumulator), the task's metric from its reward terms (explore: 1 + new cells; rotate:
    goals reached; lift: share of steps off the palm; stabilize: the length), and the mean,
    population std, min and max over the 5 episodes. A drop threshold of 0.5 mm makes episodes end
    at different steps, some hands before others in a round."""
    from torchhand.training.evaluate import evaluate_policy

    env = make_env(task, "cube", num_envs=3, seed=0, max_steps=12, drop_threshold=0.0005)
    rounds = []
    reset, step = env.reset, env.step

    def full_reset(td=None, **kwargs):
        if td is None:  # a round starts; the partial resets between its steps get the tensordict
            rounds.append([])
        return reset(td, **kwargs)

    def recorded_step(td):
        out = step(td)
        rounds[-1].append(out["next"].clone())
        return out

    env.reset, env.step = full_reset, recorded_step
    result = evaluate_policy(env, None, episodes=5, task=task)
    assert result["episodes"] == 5 and len(rounds) == 2
    lengths, returns, metrics, off_palm_changes = [], [], [], False
    for steps, counted in zip(rounds, (3, 2)):
        steps = torch.stack(steps)  # [T, hands]
        for hand in range(counted):
            done = steps[keys.DONE][:, hand].flatten()
            n = int(done.nonzero()[0, 0]) + 1 if done.any() else len(done)
            ep = steps[:n, hand]
            lengths.append(n)
            if task == "lift":  # within an episode: the share of steps is not the last step's value
                off_palm_changes |= bool((ep[keys.OFF_PALM] != ep[keys.OFF_PALM][0]).any())
            returns.append(ep[keys.REWARD].double().sum().item())
            if task == "explore":
                metrics.append(1 + ep[keys.reward_term("novelty")].sum().item())
            elif task == "rotate":
                metrics.append(ep[keys.reward_term("goal")].sum().item())
            elif task == "lift":
                metrics.append(ep[keys.OFF_PALM].double().mean().item())
            else:
                metrics.append(float(n))
    assert min(lengths) < max(lengths) == 12  # dropped and timed-out episodes: the counting is exercised
    assert off_palm_changes or task != "lift"
    for field, values in (("episode_length", lengths), ("episode_reward", returns), ("metric", metrics)):
        v = np.array(values, dtype=np.float64)
        expected = {"mean": v.mean(), "std": v.std(), "min": v.min(), "max": v.max()}
        assert result[field] == pytest.approx(expected, rel=1e-5, abs=1e-6), field


def _docs_table(text: str, header: str) -> list[list[str]]:
    """The body rows of the first Markdown table under the heading ``header`` (before the next
    heading), cells stripped of spaces and backquotes."""
    rows = []
    for line in text.split(header, 1)[1].splitlines()[1:]:
        if line.startswith("#"):
            break
        if line.startswith("|"):
            rows.append([c.strip().strip("`") for c in line.strip().strip("|").split("|")])
        elif rows:
            break
    return rows[2:]


def test_task_defaults_and_weights_are_the_documented_ones():
    """docs/tasks.md states each task's defaults (its Table 4.3 table: randomization, episode length,
    goal observed, thesis frames) and its reward weights (one table per task): the configs the
    recipes compose and the task classes (what ``make_env`` uses) hold exactly those values."""
    text = (ROOT / "docs" / "tasks.md").read_text()
    yes = {"yes": True, "no": False}
    defaults = {row[0]: row for row in _docs_table(text, "## Task defaults (thesis Table 4.3, Table 4.1)")}
    assert sorted(defaults) == ALL_TASKS
    for task, (_, position, orientation, length, goal, frames) in defaults.items():
        cfg = make_cfg(f"task={task}")
        options, env_defaults = cfg.task.options, TASKS[task].env_defaults
        assert options.randomize_position is yes[position] is env_defaults["randomize_position"], task
        assert options.randomize_orientation is yes[orientation] is env_defaults["randomize_orientation"], task
        steps = int(re.match(r"\d+", length).group())
        assert options.max_steps == steps == env_defaults["max_steps"], task
        assert options.get("goal_in_state", False) is yes[goal.split()[0]], task
        assert cfg.total_frames == int(float(frames)), task
        if "random wrist" in length:
            assert options.initial_wrist == "random" == env_defaults["initial_wrist"]
    for task in ALL_TASKS:
        section = re.search(rf"^## {task}\b.*$", text, re.MULTILINE).group()
        weights = {row[0]: float(row[1].split()[0]) for row in _docs_table(text, section)}
        assert weights == OmegaConf.to_container(make_cfg(f"task={task}").task.options.weights) == TASKS[task].default_weights, task


#: values docs/configs.md (and the thesis's Table 4.1, where it gives them) state for the configs
#: that experiments and the tuner compose (conf/config.yaml): (config, key, value, docs phrase)
DOCUMENTED = [
    ("algo=ppo", "algo.hidden_sizes", [256, 256], "2 hidden layers of 256"),
    ("algo=ppo", "algo.loss.entropy_coeff", 0.1, "PPO entropy\ncoefficient 0.1"),
    ("algo=ppo", "algo.epochs", 10, "10 epochs"),
    ("algo=ppo", "algo.loss.clip_epsilon", 0.2, "clip 0.2"),
    ("algo=ppo", "algo.gae.gamma", 0.99, "GAE 0.99/0.95"),
    ("algo=ppo", "algo.gae.lmbda", 0.95, "GAE 0.99/0.95"),
    ("algo=ppo", "algo.optimizer.lr", 3e-4, "Adam 3e-4 annealed"),
    ("algo=ppo", "algo.anneal_lr", True, "Adam 3e-4 annealed"),
    ("algo=ppo", "algo.max_grad_norm", 0.5, "gradient norm 0.5"),
    ("algo=ppo", "algo.frames_per_batch", 4096, "PPO collects 4096 frames"),
    ("algo=ppo", "algo.minibatch_size", 512, "minibatches of 512"),
    ("algo=sac", "algo.hidden_sizes", [256, 256], "2 hidden layers of 256"),
    ("algo=sac", "algo.buffer_size", 10000, "SAC replay buffer 10000"),
    ("algo=sac", "algo.utd_ratio", 1.0, "one update per frame"),
    ("algo=sac", "algo.batch_size", 256, "batch 256"),
    ("algo=sac", "algo.target_update.eps", 0.995, "Polyak 0.995"),
    ("algo=sac", "algo.loss.alpha_init", 1.0, "alpha from 1.0"),
    ("algo=sac", "algo.frames_per_batch", 1024, "SAC collects 1024 frames"),
    ("algo=ppo", "env.num_envs", 32, "`env.num_envs=32`"),
    ("algo=ppo", "env.obs_norm", True, "The state is normalized"),
]


@pytest.mark.parametrize(("group", "key", "value", "phrase"), DOCUMENTED, ids=[f"{g}:{k}" for g, k, _, _ in DOCUMENTED])
def test_algorithm_and_env_defaults_are_the_documented_ones(group, key, value, phrase):
    """A config value the docs quote (docs/configs.md, "Algorithm defaults") is the composed one."""
    docs = re.sub(r"\s+", " ", (ROOT / "docs" / "configs.md").read_text())
    assert re.sub(r"\s+", " ", phrase) in docs, f"docs/configs.md no longer says {phrase!r}: update this table"
    got = OmegaConf.select(make_cfg(group), key)
    got = OmegaConf.to_container(got) if OmegaConf.is_config(got) else got
    assert got == value, f"{group} {key}={got}, docs/configs.md: {phrase!r}"


def test_relative_control_tolerances_and_the_shake_are_the_thesis_values():
    """``max_delta`` 0.1 (thesis section 3.4), explore's key tolerance 20 degrees, rotate's 15
    degrees, the stabilize wrist's N(0, 0.05) walk: the config, ``make_env``/the task constructors
    and the built env agree on each, so no path (config, Python API) trains with another value."""
    import inspect

    from torchhand.make import make_env as make

    cfg = {t: make_cfg(f"task={t}") for t in ALL_TASKS}
    assert cfg["lift"].env.max_delta == 0.1 == inspect.signature(make).parameters["max_delta"].default
    assert inspect.signature(DeltaActionClip).parameters["max_delta"].default == 0.1
    assert next(t for t in transforms_of(make_env("lift", "cube")) if isinstance(t, DeltaActionClip)).max_delta == 0.1
    assert cfg["explore"].task.options.key_tolerance == pytest.approx(math.radians(20))
    assert cfg["rotate"].task.options.tolerance == pytest.approx(math.radians(15))
    assert cfg["stabilize"].task.options.shake_std == 0.05
    hand = hand_model("cube")
    built = {t: TASKS[t](hand) for t in ("explore", "rotate", "stabilize")}
    assert built["explore"].key_tolerance == pytest.approx(math.radians(20))
    assert built["rotate"].tolerance == pytest.approx(math.radians(15)) and built["rotate"].axis == cfg["rotate"].task.options.axis == "z"
    assert built["stabilize"].shake_std == 0.05
    limit = next(t for t in transforms_of(make_env("rotate", "cube")) if isinstance(t, StepCounter)).max_steps
    assert limit == cfg["rotate"].task.options.max_steps == 1000
