"""fm.mode and fm.inputs (issue 18): what the encoder is, what trains it, what the policy reads,
and that every mode's checkpoints resume and evaluate."""

import json

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchhand import keys
from torchhand.envs.constants import OBJECTS
from torchhand.models.forward_model import make_forward_model
from torchhand.objectives import ForwardModelAuxLoss, ForwardModelLoss, SelfPredictiveLoss
from torchhand.training import load_checkpoint
from torchhand.training.agents import make_agent
from torchhand.training.envs import env_from_cfg, layout, policy_keys
from torchhand.training.representation import FM_MODES, make_representation
from torchhand.training.schema import ConfigError, validate
from torchhand.transforms import ForwardModelEncoding

from conftest import ROOT, TASKS, run_here, train_here

TRAINABLE = ["finetune", "auxiliary", "self_predictive"]
# the default run keeps the mode with the most parts (encoder in the actor, decoder beside it,
# the forward-model loss); the other two (three processes each, ~1 min) run with -m slow
SLOW_BUT_AUXILIARY = [m if m == "auxiliary" else pytest.param(m, marks=pytest.mark.slow) for m in TRAINABLE]
LAYOUT_KEYS = [k for k, _ in ForwardModelEncoding("default").layout]


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["run_dir=/tmp/unused", "env.num_envs=2", *overrides])


def _agent(*overrides):
    cfg = _compose(*overrides)
    env = env_from_cfg(cfg, seed=0)
    rep = make_representation(cfg, env)
    return cfg, env, rep, make_agent(cfg, env, *policy_keys(cfg), representation=rep)


def _encoder_weights(agent, env, mode):
    if mode == "frozen":
        enc = next(t for t in env.transform if isinstance(t, ForwardModelEncoding))
        return [p.detach().clone() for p in enc.encoder.parameters()], list(enc.encoder.parameters())
    params = list(agent.representation.bottleneck.parameters())
    return [p.detach().clone() for p in params], params


@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.parametrize("object", OBJECTS)
def test_every_mode_composes_for_every_task_and_object(task, object):
    for mode in FM_MODES:
        cfg, env, rep, agent = _agent(f"task={task}", f"object={object}", "fm=on", f"fm.mode={mode}")
        td = env.reset()
        with torch.no_grad():
            out = agent.actor(td.clone())
        assert out[keys.ACTION].shape == env.action_spec.shape, mode
        if mode == "frozen":  # the env writes the code; the actor reads it as an observation
            assert rep is None and agent.actor.in_keys == [keys.LATENT]
        else:  # the actor's first module encodes the named observations itself
            assert keys.LATENT not in env.observation_spec.keys()
            assert set(LAYOUT_KEYS) <= set(agent.actor.in_keys), mode
            assert out[keys.LATENT].shape[-1] == rep.width


@pytest.mark.parametrize("mode", FM_MODES)
def test_gradients_reach_the_encoder_only_when_it_trains(mode):
    """One PPO update on a collected batch: the encoder's weights move in finetune, auxiliary and
    self_predictive, never in frozen (not even given to the optimizer)."""
    cfg, env, rep, agent = _agent("task=lift", "object=egg", "fm=on", f"fm.mode={mode}", "algo.frames_per_batch=64",
                                  "algo.minibatch_size=32", "algo.epochs=1")
    before, params = _encoder_weights(agent, env, mode)
    # what only the representation loss trains: the decoder (auxiliary), the predictor and, by its
    # moving average, the target encoder (self_predictive)
    own = [] if rep is None or rep.aux is None else [
        p for name, p in rep.aux.named_parameters() if not name.startswith(("fm_loss.forward_model.0", "encoder."))]
    own_before = [p.detach().clone() for p in own]
    with torch.no_grad():
        batch = env.rollout(32, agent.actor, break_when_any_done=False)
    agent.update(batch, progress=0.0)
    moved = [not torch.equal(b, p) for b, p in zip(before, params)]
    optimized = {id(p) for group in agent.optimizer.param_groups for p in group["params"]}
    if mode == "frozen":
        assert not any(moved) and not any(id(p) in optimized for p in params)
    else:
        assert all(moved), mode
        assert all(id(p) in optimized for p in params)
        assert len(optimized) == sum(len(g["params"]) for g in agent.optimizer.param_groups)  # each once
        assert (len(own) > 0) == (mode != "finetune")
        assert all(not torch.equal(b, p) for b, p in zip(own_before, own)), mode


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_the_encoder_learns_at_its_own_rate_after_its_warm_up(algo):
    """``fm.encoder_lr`` and ``fm.encoder_warmup``: the encoder (and its loss) are the optimizer's
    last group, at their own rate times the warm-up's share of the frames; the rest keeps the
    agent's rate. During the warm-up's first frames (rate 0) an update moves the head, not the
    encoder; once warmed up both move."""
    sizes = (["algo.frames_per_batch=64", "algo.minibatch_size=32", "algo.epochs=1", "algo.anneal_lr=false"] if algo == "ppo"
             else ["algo.batch_size=16", "algo.init_random_frames=0", "algo.utd_ratio=0.1", "algo.compile=false"])  # compiling: ~3 min
    cfg, env, rep, agent = _agent("task=lift", "object=egg", "fm=on", "fm.mode=auxiliary", f"algo={algo}",
                                  "fm.encoder_lr=1e-4", "fm.encoder_warmup=1000", *sizes)
    opt = agent.optimizer if algo == "ppo" else agent.optimizer_actor
    encoder = {id(p) for p in rep.parameters()}
    assert len(opt.param_groups) == 2
    assert {id(p) for p in opt.param_groups[-1]["params"]} == encoder
    assert not any(id(p) in encoder for p in opt.param_groups[0]["params"])
    head = [p for p in agent.actor.parameters() if id(p) not in encoder]
    with torch.no_grad():
        batch = env.rollout(32, agent.actor, break_when_any_done=False)
    lrs = []
    for frames in (0, 250, 5000):
        enc_before, head_before = ([p.detach().clone() for p in ps] for ps in (rep.bottleneck.parameters(), head))
        agent.update(batch.clone(), progress=0.0, frames=frames)
        lrs.append([g["lr"] for g in opt.param_groups])
        moved = lambda before, now: any(not torch.equal(b, p) for b, p in zip(before, now))  # noqa: E731
        assert moved(head_before, head), frames
        assert moved(enc_before, rep.bottleneck.parameters()) == (frames > 0), frames
    base = float(cfg.algo.optimizer.lr)
    assert lrs == [[base, 0.0], [base, pytest.approx(0.25e-4)], [base, pytest.approx(1e-4)]]


def test_ppo_anneals_the_encoders_rate_with_the_rest():
    _, env, rep, agent = _agent("task=lift", "object=egg", "fm=on", "fm.mode=finetune", "fm.encoder_lr=1e-5",
                                "algo.frames_per_batch=64", "algo.minibatch_size=32", "algo.epochs=1")
    with torch.no_grad():
        batch = env.rollout(32, agent.actor, break_when_any_done=False)
    agent.update(batch, progress=0.5, frames=64)
    assert [g["lr"] for g in agent.optimizer.param_groups] == [pytest.approx(1.5e-4), pytest.approx(0.5e-5)]


def test_without_an_encoder_rate_the_optimizer_keeps_one_group():
    """The defaults build the optimizer as before (one group), so checkpoints written before the
    option load; a bad rate or warm-up is refused naming the key."""
    _, _, rep, agent = _agent("task=lift", "object=egg", "fm=on", "fm.mode=auxiliary")
    assert not rep.own_lr and len(agent.optimizer.param_groups) == 1
    with pytest.raises(ConfigError, match="fm.encoder_lr"):
        validate(_compose("fm=on", "fm.mode=auxiliary", "fm.encoder_lr=-1"))
    with pytest.raises(ConfigError, match="fm.encoder_warmup"):
        validate(_compose("fm=on", "fm.mode=auxiliary", "fm.encoder_warmup=-5"))


def test_auxiliary_and_self_predictive_share_the_encoder_with_the_critic():
    for mode in ("auxiliary", "self_predictive"):
        _, _, rep, agent = _agent("task=lift", "object=egg", "fm=on", f"fm.mode={mode}")
        assert rep.shared_with_critic and set(LAYOUT_KEYS) <= set(agent.critic.in_keys)
        critic_params = {id(p) for p in agent.critic.parameters()}
        assert all(id(p) in critic_params for p in rep.bottleneck.parameters())
    _, _, rep, agent = _agent("task=lift", "object=egg", "fm=on", "fm.mode=finetune")
    assert not rep.shared_with_critic and agent.critic.in_keys == [keys.STATE]
    _, _, rep, agent = _agent("task=lift", "object=egg", "fm=on", "fm.mode=auxiliary", "fm.critic=state")
    assert agent.critic.in_keys == [keys.STATE]


def _hand_batch(n=6, touch=4, action=2):
    g = torch.Generator().manual_seed(0)
    pose = lambda: torch.cat([torch.rand(n, 3, generator=g), torch.nn.functional.normalize(torch.randn(n, 4, generator=g), dim=-1)], -1)  # noqa: E731
    reading = lambda: torch.rand(n, touch, generator=g) * (torch.rand(n, touch, generator=g) > 0.5)  # noqa: E731
    return TensorDict({"touch": reading(), "object_pose": pose(),
                       "next": {"touch": reading(), "object_pose": pose(), "applied_action": torch.rand(n, action, generator=g)}},
                      batch_size=[n])


@pytest.mark.parametrize("loss", ["thesis", "contact"])
def test_the_auxiliary_loss_is_the_forward_model_loss_on_the_runs_transitions(loss):
    """Built by hand: state = [touch_t, pose_t], action = the applied action, targets at t+1."""
    fm = make_forward_model(11, 2, latent_dim=3, head=loss, touch_dim=4, pose_dim=7)
    td = _hand_batch()
    aux = ForwardModelAuxLoss(fm, [("touch", 4), ("object_pose", 7)], loss=loss, coeff=0.3)
    rows = TensorDict({"state": torch.cat([td["touch"], td["object_pose"]], -1), "action": td["next", "applied_action"],
                       "next_touch": td["next", "touch"], "next_pose": td["next", "object_pose"]}, batch_size=[6])
    expected = ForwardModelLoss(fm, loss=loss)(rows)
    got = aux(td)
    want = sum(v for k, v in expected.items() if k.startswith("loss_"))
    total = sum(v for k, v in got.items() if k.startswith("loss_"))
    assert torch.allclose(total, 0.3 * want, rtol=1e-6)
    for k, v in expected.items():
        if k.startswith("loss_"):
            assert torch.allclose(got[f"fm_{k.removeprefix('loss_')}"], v)


@pytest.mark.parametrize("mode", ["auxiliary", "self_predictive"])
def test_fm_aux_coeff_weighs_the_representation_loss_of_a_run(mode):
    """``fm.aux_coeff`` from the config reaches the loss the agent adds to the RL loss: the same
    transitions, the same weights, a quarter of the coefficient, a quarter of every term."""
    terms = {}
    for coeff in (1.0, 0.25):
        torch.manual_seed(0)  # the self-predictive head starts from the same random weights
        cfg, env, rep, _ = _agent("task=lift", "object=egg", "fm=on", f"fm.mode={mode}", f"fm.aux_coeff={coeff}")
        with torch.no_grad():
            batch = env.rollout(3, break_when_any_done=False)
            torch.manual_seed(1)
            out = rep.aux(batch.reshape(-1))
        terms[coeff] = {k: v for k, v in out.items() if k.startswith("loss_")}
    assert terms[1.0] and terms[1.0].keys() == terms[0.25].keys()
    for k, v in terms[1.0].items():
        assert v.abs() > 0, k
        torch.testing.assert_close(terms[0.25][k], 0.25 * v, msg=k)


def test_self_predictive_loss_and_its_moving_target():
    enc = torch.nn.Sequential(torch.nn.Linear(4, 3), torch.nn.Tanh())
    loss = SelfPredictiveLoss(enc, [("touch", 4)], latent_dim=3, action_dim=2, coeff=2.0, tau=0.25)
    td = _hand_batch()
    out = loss(td)
    z = enc(td["touch"])
    guess = loss.predictor(torch.cat([z, td["next", "applied_action"]], -1))
    target = loss.target_encoder(td["next", "touch"])
    cos = torch.nn.functional.cosine_similarity(guess, target, dim=-1).mean()
    assert torch.allclose(out["loss_self_predictive"], 2.0 * (1 - cos), atol=1e-6)
    out["loss_self_predictive"].backward()
    assert enc[0].weight.grad.abs().sum() > 0 and loss.target_encoder[0].weight.grad is None  # no gradient to the target
    with torch.no_grad():
        enc[0].weight.add_(1.0)
    old = loss.target_encoder[0].weight.clone()
    loss.update_target()
    assert torch.allclose(loss.target_encoder[0].weight, 0.75 * old + 0.25 * enc[0].weight)


def test_representation_losses_pin_their_arguments_bounds_and_names():
    """What the losses were given reaches them (beta, pos_scale, hidden widths, activation), their
    defaults and bounds are the documented ones, their outputs keep the logged names, and batches of
    any shape reduce per sample (a [2, 3] batch gives the loss of its 6 rows)."""
    fm = make_forward_model(11, 2, latent_dim=3, head="thesis", touch_dim=4, pose_dim=7)
    layout = [("touch", 4), ("object_pose", 7)]
    td = _hand_batch()
    aux = ForwardModelAuxLoss(fm, layout, beta=3.0, pos_scale=0.05)
    assert aux.coeff == 1.0  # the default weight
    rows = aux.transitions(td)
    assert rows.batch_size == td.batch_size
    want = ForwardModelLoss(fm, beta=3.0, pos_scale=0.05)(rows)
    default = ForwardModelLoss(fm)(rows)
    for k in want.keys():
        if k.startswith("loss_"):
            torch.testing.assert_close(aux(td)[f"loss_fm_{k.removeprefix('loss_')}"], want[k])
    assert any(not torch.allclose(want[k], default[k]) for k in want.keys() if k.startswith("loss_"))  # beta/pos_scale matter here
    ForwardModelAuxLoss(fm, layout, coeff=0.0)  # 0 switches the term off: allowed
    with pytest.raises(ValueError, match=r"coeff=-0.1 must be >= 0 \(the forward-model loss's weight"):
        ForwardModelAuxLoss(fm, layout, coeff=-0.1)

    enc = torch.nn.Sequential(torch.nn.Linear(4, 3), torch.nn.Tanh())
    sp = SelfPredictiveLoss(enc, [("touch", 4)], latent_dim=3, action_dim=2, hidden=(17,))
    assert (sp.coeff, sp.tau) == (1.0, 0.01)
    linears = [m for m in sp.predictor.modules() if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(5, 17), (17, 3)]
    assert any(isinstance(m, torch.nn.ReLU) for m in sp.predictor.modules())
    assert not any(p.requires_grad for p in sp.target_encoder.parameters())
    assert set(sp(td).keys()) == {"loss_self_predictive", "self_predictive_cos"}
    SelfPredictiveLoss(enc, [("touch", 4)], latent_dim=3, action_dim=2, coeff=0.0, tau=1.0)  # both edges allowed
    SelfPredictiveLoss(enc, [("touch", 4)], latent_dim=3, action_dim=2, coeff=0.5)
    for bad, match in [({"coeff": -1.0}, r"coeff=-1.0 must be >= 0 \(the self-predictive"),
                       ({"tau": 0.0}, r"tau=0.0 must be in \(0, 1\]"), ({"tau": 1.5}, r"tau=1.5 must be in \(0, 1\]")]:
        with pytest.raises(ValueError, match=match):
            SelfPredictiveLoss(enc, [("touch", 4)], latent_dim=3, action_dim=2, **bad)

    # per-sample reductions over the last dimension: a [2, 3] batch equals its 6 rows flattened
    torch.manual_seed(0)
    rows6 = _hand_batch(6)
    grid = rows6.reshape(2, 3)
    torch.testing.assert_close(sp(grid)["loss_self_predictive"], sp(rows6)["loss_self_predictive"])
    for k, v in aux(rows6).items():
        torch.testing.assert_close(aux(grid)[k], v, msg=k)


def test_latent_plus_state_feeds_both():
    for mode in ("frozen", "finetune"):
        cfg, env, rep, agent = _agent("task=lift", "object=egg", "fm=on", f"fm.mode={mode}", "fm.inputs=latent+state")
        td = env.reset()
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            a = agent.actor(td.clone())[keys.ACTION]
            moved = td.clone()
            moved[keys.STATE] = moved[keys.STATE] + 1.0
            if mode == "frozen":
                moved[keys.LATENT_STATE][..., -td[keys.STATE].shape[-1]:] += 1.0
            b = agent.actor(moved)[keys.ACTION]
        assert not torch.equal(a, b), mode  # the state reaches the action beside the code
        assert layout(env, "lift", rep)["obs_key"] == keys.LATENT_STATE


@pytest.mark.parametrize("override, names", [
    ("fm.mode=bogus", ["frozen", "finetune", "auxiliary", "self_predictive"]),
    ("fm.inputs=code", ["latent", "latent+state"]),
])
def test_unknown_mode_or_inputs_fail_naming_the_choices(override, names):
    cfg = _compose("fm=on", override)
    with pytest.raises(ConfigError) as err:
        validate(cfg)
    for name in names:
        assert name in str(err.value)
    with pytest.raises(ValueError) as err:  # also where a library caller skips validate
        env_from_cfg(cfg, seed=0)
    for name in names:
        assert name in str(err.value)


def test_sac_keeps_the_trainable_encoder_in_the_actor():
    _, _, rep, agent = _agent("task=lift", "object=egg", "algo=sac", "fm=on", "fm.mode=auxiliary")
    assert not rep.shared_with_critic
    actor_params = {id(p) for g in agent.optimizer_actor.param_groups for p in g["params"]}
    assert all(id(p) in actor_params for p in rep.parameters() if p.requires_grad)
    with pytest.raises(ValueError, match="fm.critic=state"):
        _agent("task=lift", "object=egg", "algo=sac", "fm=on", "fm.mode=auxiliary", "fm.critic=latent")


@pytest.mark.parametrize("algo,mode", [("sac", "auxiliary"), ("sac", "self_predictive"), ("ppo", "auxiliary")])
def test_the_replay_buffer_keeps_what_both_losses_read(algo, mode):
    """The agents store only the keys their losses read: the RL loss's and the representation
    loss's (its layout at t and t+1, the applied action); an update trains on that alone."""
    extra = (["fm.critic=state", "algo.batch_size=16", "algo.init_random_frames=0", "algo.utd_ratio=0.03125", "algo.compile=false"] if algo == "sac"
             else ["algo.frames_per_batch=64", "algo.minibatch_size=32", "algo.epochs=1"])
    _, env, rep, agent = _agent("task=lift", "object=egg", f"algo={algo}", "fm=on", f"fm.mode={mode}", *extra)
    with torch.no_grad():
        batch = env.rollout(32, agent.policy, break_when_any_done=False)  # 64 frames: 2 SAC steps
    stats = agent.update(batch, progress=0.0)
    stored = set(agent.buffer[:].keys(True, True))
    want = {*agent.loss.in_keys, *(("next", k) for k in LAYOUT_KEYS), *LAYOUT_KEYS, ("next", keys.APPLIED_ACTION)}
    assert want <= stored
    everything = set(batch.keys(True, True))
    assert len(stored) < len(everything) / 2  # not the whole batch: no info keys, no reward terms
    assert ("next", keys.EPISODE_REWARD) not in stored and not any("reward_terms" in k for k in stored if isinstance(k, tuple))
    assert any(k.startswith(("fm_", "self_predictive")) for k in stats)  # the representation loss ran on the stored rows


@pytest.mark.parametrize("mode", SLOW_BUT_AUXILIARY)
def test_every_trainable_mode_checkpoints_resumes_and_evaluates(mode, tmp_path):
    from torchhand.training.policy import load_policy

    # synergy pinned: recipes.train's lift default (full20) and _agent's conf/config.yaml (adhoc) differ
    smoke = ["task=lift", "object=egg", "synergy=adhoc", "debug=smoke", "eval_episodes=2", "algo.frames_per_batch=512", "fm=on",
             f"fm.mode={mode}"]
    train_here(tmp_path, *smoke, "total_frames=1024")
    saved = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert saved["meta"]["fm_mode"] == mode
    assert ("representation" in saved["modules"]) == (mode != "finetune")  # the decoder / predictor and target
    # the fine-tuned encoder is in the actor: the loaded policy acts as the saved one
    _, policy, _ = load_policy(tmp_path / "checkpoints" / "last.pt", seed=3)
    cfg, env, rep, agent = _agent(*[s for s in smoke if not s.startswith(("debug", "eval"))])
    agent.actor.load_state_dict(saved["modules"]["actor"])
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        assert torch.allclose(policy(td[0].clone())[keys.ACTION], agent.actor(td.clone())[keys.ACTION][0], atol=1e-6)
    # the probe reads the run's trained encoder out of the checkpoint (not the shipped one), under
    # a label naming the run and the seed, so seed0 of two runs keeps two rows
    import shutil

    from torchhand.experiments.probe import encoders

    copies = [shutil.copytree(tmp_path / "checkpoints", tmp_path / run / "seed0" / "checkpoints") / "last.pt" for run in "ab"]
    found = encoders(copies)
    assert list(found)[1:] == [f"{mode} (a/seed0)", f"{mode} (b/seed0)"]
    _, probed = found[list(found)[1]]
    x = torch.randn(5, sum(n for _, n in found["frozen (shipped)"][0]))
    with torch.no_grad():
        assert torch.allclose(probed(x), agent.representation.bottleneck(x), atol=1e-6)
        assert not torch.allclose(probed(x), found["frozen (shipped)"][1](x), atol=1e-6)
    train_here(tmp_path, *smoke, "total_frames=2048", "resume=true")
    resumed = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert resumed["meta"]["frames"] == 2048
    first = next(k for k in saved["modules"]["actor"] if k.endswith("bottleneck.net.0.weight"))  # the encoder's first layer
    assert not torch.equal(resumed["modules"]["actor"][first], saved["modules"]["actor"][first])
    run_here("evaluate", f"checkpoint={tmp_path / 'checkpoints' / 'last.pt'}", "episodes=2")
    assert json.loads((tmp_path / "eval.json").read_text())["results"]["egg"]["trained"]["episodes"] == 2


def test_exp7_plans_every_representation_on_every_task_and_object():
    from test_experiments import compose_exp

    from torchhand.experiments.runner import plan_jobs

    cfg = compose_exp("experiment=exp7_representations", "budget=smoke", "seeds=2")
    jobs = plan_jobs(cfg, ["experiment=exp7_representations"])
    variants = {"state": None, "frozen": "frozen", "finetune": "finetune", "auxiliary": "auxiliary",
                "self_predictive": "self_predictive", "finetune_state": "finetune", "auxiliary_state": "auxiliary"}
    assert len(jobs) == 2 * 2 * len(variants) * 3  # seeds x tasks x variants x objects
    assert {j.object for j in jobs} == {"cube", "egg", "pen"} and {j.seed for j in jobs} == {0, 1}
    for job in jobs:
        task, variant = job.run.split("_", 1)[0], job.run.split("_", 1)[1].rsplit("_", 1)[0]
        assert f"task={task}" in job.overrides and variant in variants, job.run
        # the tuned recipe of each task: the explore study's on explore, the lift study's on lift
        assert {"explore": "algo=ppo_tuned_explore", "lift": "algo=ppo_tuned"}[task] in job.overrides, job.run
        mode = variants[variant]
        assert ("fm=on" in job.overrides) == (mode is not None), job.run
        if mode:
            assert f"fm.mode={mode}" in job.overrides
            # the *_state variants put the code beside the state; the others give the code alone
            assert ("fm.inputs=latent+state" in job.overrides) == variant.endswith("_state"), job.run
        assert job.frames == 2048
    # a subset of the objects (plan.objects=[egg]) runs into the same directories as the whole plan
    one = plan_jobs(compose_exp("experiment=exp7_representations", "budget=smoke", "seeds=1", "plan.objects=[egg]"),
                    ["experiment=exp7_representations"])
    whole = {j.dir for j in jobs}
    assert one and all(j.run.endswith("_egg") and j.dir in whole for j in one)


def test_the_probe_reads_out_what_a_code_keeps_and_nothing_else():
    """A code that keeps the position (linearly mixed) but not the orientation or the contacts: the
    probe must say so (R^2 ~ 1 for position; ~0 or below for orientation; contacts at chance)."""
    from torchhand.experiments.probe import probe
    from torchhand.geometry import quat_from_axis_angle, quat_mul

    g = torch.Generator().manual_seed(1)
    n = 2000
    position = torch.randn(n, 3, generator=g)
    axis = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
    quat = quat_mul(quat_from_axis_angle(axis, torch.rand(n, generator=g) * 3.1), torch.tensor([1.0, 0, 0, 0]).expand(n, 4))
    pose = torch.cat([position, quat], -1)
    contacts = torch.rand(n, 8, generator=g) > 0.7
    code = position @ torch.randn(3, 12, generator=g) + 0.01 * torch.randn(n, 12, generator=g)
    out = probe(code, pose, contacts)
    assert out["position_r2"] > 0.99
    assert out["orientation_r2"] < 0.05
    assert abs(out["contact_balanced_accuracy"] - 0.5) < 0.05 and out["contact_sensors_scored"] == 8
