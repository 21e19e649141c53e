"""TorchRL's transform test contract, for every torchhand transform and task (as torchrl's own
``test/transforms`` does): alone on a single env, appended to the base env and wrapped by TorchRL's
``TransformedEnv(..., Compose(...))``, in a batch of hands, under ``SerialEnv`` and ``ParallelEnv``
(2 workers), ``check_env_specs`` each time; for the observation transforms that are a function
of what a replay buffer stores, the same output computed at sample time; and for those with an
inverse, the actions a replay buffer stores through it are the ones the env received. A transform
listed once in :data:`CASES` gets every test, and every transform ``torchhand.transforms`` and
``torchhand.tasks`` export must be listed (:func:`test_every_exported_transform_has_a_case`).

``HandObservation`` (``torchhand/envs/gym_backend.py``) is not a case: it is the gym backend's own
adapter, not a layer users compose. It reads the raw ``observation`` vector of gymnasium-robotics
and the ``rest_ctrl`` and ``sim_reset`` entries that only torchhand's gym env class adds, so it has
nothing to transform over any other env (over the native base env of these cases it finds none of
its keys), and it is not exported. ``make_base_env(backend="gym")`` puts it under every gym env,
where ``check_env_specs`` covers it (tests/test_base_env.py, tests/test_make_env.py) and the
native backend's parity tests (tests/test_native_backend.py) check what it writes.
"""

from __future__ import annotations

import functools

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, ParallelEnv, SerialEnv, Transform, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

import torchhand.tasks
import torchhand.transforms
from torchhand import keys
from torchhand.envs import hand_model, make_base_env
from torchhand.tasks import TASKS, LiftTask, RewardTerm, Task
from torchhand.tasks.base import task_of
from torchhand.transforms import (
    DEFAULT_LAYOUT,
    AppliedAction,
    DeltaActionClip,
    ForwardModelEncoding,
    GoalRelative,
    StableVecNorm,
    StateConcat,
    StateSelect,
    SynergyProjection,
)

from conftest import per_hand_arrays

OBJECT = "egg"


def _state(hand):
    return StateConcat(DEFAULT_LAYOUT)


def _spin(td):
    """A user's reward term (docs/compose.md's): the object's angular speed, ``[*batch, 1]``."""
    return td[keys.OBJECT_VEL][..., 3:].norm(dim=-1, keepdim=True)


#: name -> (what it needs in front of it, the transform), each a function of the env's HandModel
CASES = {
    "AppliedAction": ((), lambda hand: AppliedAction()),
    "StateConcat": ((), _state),
    "GoalRelative": ((lambda hand: TASKS["rotate"](hand),), lambda hand: GoalRelative("z")),
    "StableVecNorm": ((_state,), lambda hand: StableVecNorm(in_keys=[keys.STATE], eps=1e-2)),
    "StateSelect": ((_state,), lambda hand: StateSelect([("touch", 92), ("touch_prev", 92), ("object_pose", 7), ("object_vel", 6),
                                                         ("joint_pos", 24), ("joint_vel", 24)], ["joint_pos", "touch"])),
    "ForwardModelEncoding": ((_state,), lambda hand: ForwardModelEncoding("default")),
    "SynergyProjection": ((), lambda hand: SynergyProjection("adhoc", hand=hand)),
    "DeltaActionClip": ((lambda hand: SynergyProjection("adhoc", hand=hand),), lambda hand: DeltaActionClip(0.1)),
    # as a user composes it: after the task whose reward it adds to
    "RewardTerm": ((lambda hand: LiftTask(hand),), lambda hand: RewardTerm("spin", _spin, weight=-0.05)),
    **{f"task:{name}": ((lambda hand: AppliedAction(),), functools.partial(lambda cls, hand: cls(hand), cls))
       for name, cls in TASKS.items()},
}
#: observation transforms whose output is a function of the stored step: checked from a replay buffer
FROM_STORAGE = {"StateConcat": keys.STATE, "GoalRelative": keys.GOAL_ERROR, "StateSelect": keys.ACTOR_STATE}


def _transforms(name, hand):
    needs, make = CASES[name]
    return [need(hand) for need in needs] + [make(hand)]


def appended(name, num_envs=None, seed=0):
    """The base env with the case's transforms appended one by one (a module-level function: ParallelEnv pickles it)."""
    env = make_base_env(OBJECT, num_envs=num_envs, max_steps=20)
    for transform in _transforms(name, env.hand):
        env.append_transform(transform)
    env.set_seed(seed)
    return env


def wrapped(name, num_envs=None):
    base = make_base_env(OBJECT, num_envs=num_envs, max_steps=20)
    return TransformedEnv(base, Compose(*_transforms(name, base.hand)))


def _exported_transforms() -> list[type]:
    return [obj for module in (torchhand.transforms, torchhand.tasks) for obj in map(module.__dict__.get, module.__all__)
            if isinstance(obj, type) and issubclass(obj, Transform)]


def test_every_exported_transform_has_a_case():
    """A transform exported for users to compose cannot skip the contract: each has a case of its
    own class in CASES (``Task``, the tasks' base class, needs none: each task is a case)."""
    exported = _exported_transforms()
    assert {torchhand.transforms.SynergyProjection, torchhand.tasks.RewardTerm, torchhand.tasks.StabilizeTask} <= set(exported)
    hand = hand_model(OBJECT)
    covered = {type(make(hand)) for _, make in CASES.values()}
    missing = sorted(cls.__name__ for cls in exported if cls not in covered and cls is not Task)
    assert not missing, f"exported transforms without a case in CASES (tests/test_transform_contract.py): {missing}"


def test_every_case_with_an_inverse_is_checked_through_a_replay_buffer():
    hand = hand_model(OBJECT)
    with_inverse = {name for name, (_, make) in CASES.items() if type(make(hand))._inv_call is not Transform._inv_call}
    assert with_inverse == set(INVERSE), f"cases with an _inv_call: {sorted(with_inverse)}; INVERSE lists {sorted(INVERSE)}"


@pytest.mark.parametrize("name", CASES)
def test_alone_on_one_env(name):
    env = appended(name)
    check_env_specs(env)
    td = env.rollout(5)
    assert td.batch_size == torch.Size([5])


@pytest.mark.parametrize("name", CASES)
def test_appended_and_wrapped_give_the_same_specs_and_steps(name):
    check_env_specs(wrapped(name))
    a, w = appended(name), wrapped(name)  # fresh: check_env_specs' rollout moves running statistics
    assert set(a.observation_spec.keys(True, True)) == set(w.observation_spec.keys(True, True))
    assert a.full_action_spec == w.full_action_spec
    a.set_seed(1)
    w.set_seed(1)
    torch.manual_seed(0)
    ra = a.rollout(4)
    torch.manual_seed(0)
    rw = w.rollout(4)
    for key in ra["next"].keys(True, True):
        torch.testing.assert_close(ra["next", key], rw["next", key], msg=f"{name}: next/{key}")


@pytest.mark.parametrize("name", CASES)
def test_in_a_batch_of_hands(name):
    env = appended(name, num_envs=3)
    check_env_specs(env)
    assert env.rollout(4).batch_size == torch.Size([3, 4])


@pytest.mark.parametrize("name", CASES)
def test_under_serial_env(name):
    env = SerialEnv(2, functools.partial(appended, name))
    try:
        check_env_specs(env)
        assert env.rollout(4).batch_size == torch.Size([2, 4])
    finally:
        env.close()


#: in the default run, the two with state across steps (rotate's goals, the integrated targets); the
#: rest in -m slow: each ParallelEnv spawns two interpreters (~20 s of CPU)
PARALLEL_DEFAULT = ("task:rotate", "DeltaActionClip")


@pytest.mark.parametrize("name", [n if n in PARALLEL_DEFAULT else pytest.param(n, marks=pytest.mark.slow) for n in CASES])
def test_under_parallel_env(name):
    env = ParallelEnv(2, functools.partial(appended, name), mp_start_method="spawn")
    try:
        check_env_specs(env)
        td = env.rollout(4)
        assert td.batch_size == torch.Size([2, 4])
        for key in td["next"].keys(True, True):
            value = td["next", key]
            if value.is_floating_point():
                assert torch.isfinite(value).all(), f"{name}: next/{key} not finite"
        if name.startswith("task:") and (keys.TASK_STATE, "count") in env.full_state_spec.keys(True, True):
            # the workers go on from the state the parent's tensordict carries, set by hand here
            td = env.reset()
            td[keys.TASK_STATE, "count"] = torch.full_like(td[keys.TASK_STATE, "count"], 5)
            out = env.step(td.set(keys.ACTION, env.action_spec.rand()))
            metric = TASKS[name.removeprefix("task:")].metric_key
            assert (out["next", metric] >= 5).all() and (out["next", keys.TASK_STATE, "count"] >= 5).all()
    finally:
        env.close()


def _garbage(value: torch.Tensor) -> torch.Tensor:
    if value.dtype == torch.bool:
        return ~value
    return value + (7 if not value.is_floating_point() else 1.0)


@pytest.mark.parametrize("name", TASKS)
def test_a_task_goes_on_from_the_state_its_tensordict_carries(name):
    """A task's episode state is ``("task_state", ...)`` in the tensordict and in the env's state
    and observation specs, and the task object keeps none of it: two envs stepped alike from the
    same seed, one of them given another state at step 4 (its input's, scrambled), give the same
    physics; the scrambled one's state and metric go on from what its input carried; and a step
    whose input lacks the state is refused with an error that says what to step from."""
    envs = [appended(f"task:{name}", num_envs=3, seed=3) for _ in range(2)]
    task = task_of(envs[0])
    state_keys = set(task.episode_state_spec(torch.Size([3]), "cpu"))
    generator = torch.Generator().manual_seed(0)
    tds, outs = [env.reset() for env in envs], [[], []]
    for t in range(8):
        if t == 4 and state_keys:
            tds[1].set(keys.TASK_STATE, tds[1][keys.TASK_STATE].apply(_garbage))
        if t == 6:  # a partial reset, as a collector does it: the other hand keeps its state
            tds = [env.reset(td.set("_reset", torch.tensor([[True], [False], [False]]))) for env, td in zip(envs, tds)]
        action = torch.rand(envs[0].action_spec.shape, generator=generator) * 2 - 1
        for i, env in enumerate(envs):
            stepped = env.step(tds[i].set(keys.ACTION, action))
            outs[i].append(stepped["next"].clone())
            tds[i] = step_mdp(stepped)
    for env in envs:
        kept = [path for _, _, path in per_hand_arrays(task_of(env), 3, into_objects=True)]
        assert kept == [], f"the task keeps per-hand state outside the tensordict: {kept}"
    for kept, scrambled in zip(*outs):
        assert torch.equal(kept[keys.OBJECT_POSE], scrambled[keys.OBJECT_POSE])  # same physics
    if not state_keys:
        assert keys.TASK_STATE not in envs[0].full_state_spec.keys() and keys.TASK_STATE not in outs[0][0].keys()
        return
    assert set(envs[0].full_state_spec[keys.TASK_STATE].keys()) == state_keys
    assert set(envs[0].observation_spec[keys.TASK_STATE].keys()) == state_keys
    for t, (kept, scrambled) in enumerate(zip(*outs)):
        assert set(kept[keys.TASK_STATE].keys()) == state_keys
        same = torch.equal(kept[keys.TASK_STATE, "count"], scrambled[keys.TASK_STATE, "count"])
        # before step 4 the two runs are one; from it the scrambled count (+7) goes on in its
        # output, for the hand the reset at step 6 restarted too until then, and for the other after
        assert same == (t < 4), f"{name}: step {t}: the count does not follow the input's state"
    restarted, kept_on = outs[1][6][keys.TASK_STATE, "count"], outs[0][6][keys.TASK_STATE, "count"]
    assert torch.equal(restarted[0], kept_on[0]) and not torch.equal(restarted[1], kept_on[1])
    bare = envs[0].reset().exclude(keys.TASK_STATE)
    with pytest.raises(KeyError, match="step_mdp"):
        envs[0].step(bare.set(keys.ACTION, torch.zeros(envs[0].action_spec.shape)))


@pytest.mark.parametrize("name", sorted(FROM_STORAGE))
def test_as_a_replay_buffer_transform(name):
    """Stored raw (without the transform), sampled through it: the same output as the env's."""
    env = appended(name)
    td = env.rollout(6)
    out_key = FROM_STORAGE[name]
    raw = td.exclude(out_key).reshape(-1)
    transform = CASES[name][1](env.hand)
    rb = ReplayBuffer(storage=LazyTensorStorage(16), transform=transform, batch_size=6)
    rb.extend(raw)
    sample = rb.sample()
    index = sample["index"] if "index" in sample.keys() else None
    assert out_key in sample.keys()
    if index is None:  # the sampler draws with replacement: match rows by their stored step count
        by_step = {int(s): v for s, v in zip(td[keys.STEP_COUNT].reshape(-1), td[out_key].reshape(6, -1))}
        for s, v in zip(sample[keys.STEP_COUNT].reshape(-1), sample[out_key].reshape(6, -1)):
            torch.testing.assert_close(v, by_step[int(s)])
    assert isinstance(sample, TensorDict)


def _projected(projection, targets, sample):
    """The projection's forward over 20 targets: their synergy coordinates."""
    return projection(TensorDict({keys.ACTUATOR_POS: targets, keys.REST_CTRL: sample[keys.REST_CTRL]}, targets.shape[:-1]))[keys.SYNERGY_POS]


def _passes_the_action_on(sample, given, layers, noise):
    torch.testing.assert_close(sample[keys.ACTION], given[keys.ACTION])


def _projects_the_synergies(sample, given, layers, noise):
    projection, z = layers[-1], given[keys.ACTION].clamp(-1, 1)  # z clamped, not the targets one by one
    base = projection.hold * sample[keys.REST_CTRL] + projection.offset
    torch.testing.assert_close(sample[keys.ACTION], (base + z @ projection.matrix.T).clamp(-1, 1))
    # forward(inverse(z)) == z: no clip of the targets binds for "adhoc"
    torch.testing.assert_close(_projected(projection, sample[keys.ACTION], sample), z)


def _integrates_the_deltas(sample, given, layers, noise):
    projection, clip = layers
    target = sample[keys.CTRL_TARGET]  # the inverse's copy holds the new targets
    torch.testing.assert_close(_projected(projection, sample[keys.ACTION], sample), target)
    # the new synergy targets moved from the stored ones by max_delta * action in [-1, 1] (half
    # range 1: the projection's actions are in [-1, 1]), wherever a bound did not stop them
    free = (target > -1) & (target < 1)
    assert free.float().mean() > 0.5
    moved = (target - given[keys.CTRL_TARGET]) / clip.max_delta
    torch.testing.assert_close(moved[free], given[keys.ACTION].clamp(-1, 1)[free])


def _shakes_the_wrist(sample, given, layers, noise):
    wrist = layers[-1].wrist_index
    others = [i for i in range(sample[keys.ACTION].shape[-1]) if i not in wrist.tolist()]
    torch.testing.assert_close(sample[keys.ACTION][..., others], given[keys.ACTION][..., others])
    shaken = (given[keys.WRIST_TARGET] + noise * layers[-1].shake_std).clamp(-1.0, 1.0)
    torch.testing.assert_close(sample[keys.ACTION][..., wrist], shaken)
    assert not torch.allclose(shaken, given[keys.ACTION][..., wrist])


#: the cases whose transform has an inverse (an ``_inv_call``: what the env below receives), checked
#: through a replay buffer: name -> (the keys besides ``action`` that the inverse writes into its
#: copy, the observations the layers' forward computes from a stored step, what the inverse maps a
#: sampled row's action to)
INVERSE = {
    "AppliedAction": ((), (), _passes_the_action_on),
    "SynergyProjection": ((), (keys.SYNERGY_POS,), _projects_the_synergies),
    "DeltaActionClip": ((keys.CTRL_TARGET,), (keys.SYNERGY_POS,), _integrates_the_deltas),
    "task:stabilize": ((), (), _shakes_the_wrist),
}


@pytest.mark.parametrize("name", sorted(INVERSE))
def test_inverse_through_a_replay_buffer(name):
    """A rollout stored step by step in a ``ReplayBuffer`` whose transform is the case's layers (its
    ``extend`` runs their inverse, its ``sample`` their forward, as TorchRL's action transforms are
    tested): the stored actions are the ones the base env received, the inverse's own keys hold what
    the env's step wrote, a sample gives back the stored rows with the observations the env had
    (those the layers compute recomputed from the stored step), and each sampled action is what the
    inverse maps the policy's action to."""
    steps, num_envs = 6, 2
    env = make_base_env(OBJECT, num_envs=num_envs, max_steps=20)
    layers = _transforms(name, env.hand)
    for transform in [AppliedAction(), *layers]:  # the first: records what reached the physics
        env.append_transform(transform)
    env.set_seed(0)
    torch.manual_seed(0)
    td = env.reset()
    # the stabilize wrist's noise comes from the task's generator: the buffer's copy replays it
    # from the same state, and the expected noise is drawn from that state once more
    generators = {i: t.generator.get_state() for i, t in enumerate(layers) if isinstance(getattr(t, "generator", None), torch.Generator)}

    def policy(td):  # past the action's bounds at times, as an unsquashed policy's can be
        return td.set(keys.ACTION, env.action_spec.rand() * 1.5)

    td = env.rollout(steps, policy, tensordict=td, auto_reset=False, break_when_any_done=False)
    assert (td[keys.ACTION].abs() > 1).any()
    # clones: they keep what the env taught them (DeltaActionClip's bounds, from the spec below it)
    copies = [t.clone() for t in layers]
    noise = None
    for i, state in generators.items():
        copies[i].generator = torch.Generator()
        copies[i].generator.set_state(state)
        draws = torch.Generator()
        draws.set_state(state)
        width = len(copies[i].wrist_index)
        noise = torch.cat([torch.randn((num_envs, width), generator=draws) for _ in range(steps)])
    rb = ReplayBuffer(storage=LazyTensorStorage(num_envs * steps), transform=Compose(*copies))
    written, recomputed, maps_to = INVERSE[name]
    for t in range(steps):  # as a collector's steps come, so that the noise is drawn in the env's order
        rb.extend(td[:, t].exclude(*recomputed))
    rows = torch.cat([td[:, t] for t in range(steps)])

    stored = rb.storage[:]
    torch.testing.assert_close(stored[keys.ACTION], rows["next", keys.APPLIED_ACTION], msg=f"{name}: stored action")
    for key in written:
        torch.testing.assert_close(stored[key], rows["next", key], msg=f"{name}: stored {key}")
    assert not set(recomputed) & set(stored.keys())

    sample, info = rb.sample(8, return_info=True)
    index = info["index"]
    torch.testing.assert_close(sample[keys.ACTION], stored[keys.ACTION][index])
    for key in rows.keys(True, True):
        if key not in (keys.ACTION, *written):
            torch.testing.assert_close(sample[key], rows[key][index], msg=f"{name}: sampled {key}")
    maps_to(sample, rows[index], copies, None if noise is None else noise[index])
