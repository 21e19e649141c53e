"""The forward-model pipeline: datasets, training, the encoding transform, fm=on, the shipped model."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from torchhand import keys, make_env
from torchhand.data import FIELDS, TransitionWriter, chunk_dirs, load_transitions, read_meta
from torchhand.errors import UserError
from torchhand.models.forward_model import encoder_of, load_forward_model, make_forward_model
from torchhand.testing import RecordingEnv
from torchhand.training.collect import collect_from_cfg
from torchhand.training.forward_model import evaluate_forward_model, split_indices, train_forward_model
from torchhand.transforms import DEFAULT_FM, AppliedAction, ForwardModelEncoding

from conftest import ALL_OBJECTS, ALL_TASKS, run_here, train_here, zero_rows

ROOT = Path(__file__).resolve().parents[1]


def compose_cfg(root: str, name: str, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf" / root), version_base="1.3"):
        return compose(name, overrides=list(overrides))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("data") / "explore"
    cfg = compose_cfg("collection", "collect", f"out={out}", "frames=800", "num_envs=8", "chunk_size=512", "progress=false")
    summary = collect_from_cfg(cfg)
    assert summary["transitions"] == 2400
    return out


@pytest.fixture(scope="module")
def trained_fm(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("fm")
    cfg = compose_cfg(
        "train_fm", "train_fm", f"dataset={dataset}", f"out_dir={out}", "latent_dim=8", "batch_size=64",
        "max_epochs=8", "progress=false", "encoder_hidden=[64]", "decoder_hidden=[64]",
    )
    return train_forward_model(cfg), out


def test_applied_action_is_what_the_base_env_received():
    env = RecordingEnv()
    from torchrl.envs import TransformedEnv

    from torchhand.transforms import DeltaActionClip, SynergyProjection

    env = TransformedEnv(env, AppliedAction())
    env.append_transform(SynergyProjection("adhoc"))
    env.append_transform(DeltaActionClip(0.1))
    td = env.rollout(5)
    received = torch.stack(env.base_env.received)
    torch.testing.assert_close(td["next", keys.APPLIED_ACTION], received)
    assert td[keys.APPLIED_ACTION].shape == (5, 20)


def test_applied_action_at_reset_is_the_control_the_hand_settled_under():
    """At a reset no action has been sent yet: ``applied_action`` is ``rest_ctrl``, the control the
    hand settled under (the forward model's first transition of an episode starts from it), not
    zeros, which are a different posture (the middle of every actuator's range)."""
    from torchrl.envs import TransformedEnv

    rest = torch.linspace(-0.9, 0.8, 20)
    env = TransformedEnv(RecordingEnv(rest_ctrl=rest), AppliedAction())
    td = env.reset()
    torch.testing.assert_close(td[keys.APPLIED_ACTION], rest)
    td["action"] = torch.full((20,), 0.3)
    torch.testing.assert_close(env.step(td)["next", keys.APPLIED_ACTION], torch.full((20,), 0.3))


def test_dataset_rows_metadata_and_loading(dataset):
    meta = read_meta(dataset)
    assert meta["layout"][0] == ["touch", 92] and meta["state_dim"] == 245
    assert meta["transitions_per_object"] == {"cube": 800, "egg": 800, "pen": 800}
    assert meta["num_transitions"] == 2400 and meta["info"]["touch"] == "continuous"
    rows, loaded_meta = load_transitions(dataset)
    assert rows.shape == (2400,) and set(rows.keys()) == set(FIELDS)
    assert rows[keys.ACTION].shape == (2400, 20) and rows[keys.POLICY_ACTION].shape == (2400, 7)
    assert rows[keys.ACTION].abs().max() <= 1.0
    # s_t's touch block is the touch that the previous row saw next (same env, consecutive steps).
    assert (rows[keys.NEXT_TOUCH] > 0).any() and rows[keys.DONE].any()
    assert set(rows[keys.OBJECT_ID].tolist()) == {0, 1, 2}
    steps = rows[keys.STEP_COUNT].long()
    assert steps.min() >= 0 and steps.max() <= 100
    assert loaded_meta["num_transitions"] == 2400
    # two datasets of one layout load together
    both, _ = load_transitions([dataset, dataset], max_transitions=3000)
    assert both.shape == (3000,)


def _touch_and_pose_blocks(layout):
    """Column slices of ``touch`` and ``object_pose`` in ``state``, from the dataset's layout."""
    offsets, start = {}, 0
    for key, width in layout:
        offsets[key] = slice(start, start + width)
        start += width
    return offsets[keys.TOUCH], offsets[keys.OBJECT_POSE]


def assert_rows_line_up(rows, layout, steps_per_segment):
    """Within a hand's run of consecutive rows, row t+1's s_t holds what row t recorded as next:
    ``next_touch[t] == touch block of state[t+1]`` and ``next_pose[t] == pose block of state[t+1]``
    (exactly: both are copies of one observation). Rows are hand-major per collector batch:
    ``steps_per_segment`` consecutive steps of one hand, then the next hand."""
    touch, pose = _touch_and_pose_blocks(layout)
    n = rows.shape[0]
    t = torch.arange(n - 1)
    same_hand = (t + 1) % steps_per_segment != 0
    go_on = same_hand & ~rows[keys.DONE][:-1]
    assert go_on.sum() > 0.8 * n  # enough pairs to mean something
    state_next = rows[keys.STATE][1:][go_on]
    torch.testing.assert_close(rows[keys.NEXT_TOUCH][:-1][go_on], state_next[:, touch], atol=0, rtol=0)
    torch.testing.assert_close(rows[keys.NEXT_POSE][:-1][go_on], state_next[:, pose], atol=0, rtol=0)
    # and next is really the step after: touch and pose change from s_t to s_t+1 on most rows
    state_now = rows[keys.STATE][:-1][go_on]
    moved = (rows[keys.NEXT_POSE][:-1][go_on] != state_now[:, pose]).any(-1).float().mean()
    assert moved > 0.9, moved
    assert (rows[keys.NEXT_TOUCH][:-1][go_on] != state_now[:, touch]).any(-1).float().mean() > 0.1
    # after a done the next row of that hand starts a new episode
    restart = same_hand & rows[keys.DONE][:-1]
    assert (rows[keys.STEP_COUNT][1:][restart] == 0).all()


def assert_state_is_raw(rows, layout):
    """The stored s_t is the raw observation: touch readings >= 0, unit quaternions, and touch
    and pose equal to the next_* entries of the previous step (checked by assert_rows_line_up).
    A normalized state (mean 0, std 1 per entry) has negative touch and quaternions of any norm."""
    touch, pose = _touch_and_pose_blocks(layout)
    state = rows[keys.STATE]
    assert state[:, touch].min() >= 0 and (state[:, touch] > 0).any()
    torch.testing.assert_close(state[:, pose][:, 3:].norm(dim=-1), torch.ones(state.shape[0]), atol=1e-5, rtol=0)


def test_dataset_rows_line_up_in_time(dataset):
    rows, meta = load_transitions(dataset)
    # the fixture records 800 frames per object on 8 hands in one collector batch: 100 steps each
    assert_rows_line_up(rows, meta["layout"], steps_per_segment=100)
    assert_state_is_raw(rows, meta["layout"])


def test_early_stopping_keeps_the_best_epochs_weights(dataset, tmp_path):
    """A run whose last epoch is not its best (patience 2, a learning rate too large to settle)
    must save the best epoch's weights: the saved model's validation loss, recomputed here from its
    own split, is the best in the history, not the last."""
    from torchhand.objectives import ForwardModelLoss

    cfg = compose_cfg("train_fm", "train_fm", f"dataset={dataset}", f"out_dir={tmp_path}", "latent_dim=4", "batch_size=64",
                      "max_epochs=40", "patience=2", "lr=0.05", "progress=false", "tensorboard=false",
                      "encoder_hidden=[32]", "decoder_hidden=[32]")
    result = train_forward_model(cfg)
    history = [h["val_loss"] for h in result["history"]]
    assert result["stopped_early"] and result["best_epoch"] < len(history) - 1  # the case under test
    assert result["best_epoch"] == min(range(len(history)), key=history.__getitem__)
    fm, meta = load_forward_model(tmp_path / "forward_model.pt")
    rows, _ = load_transitions(dataset)
    val = rows[split_indices(rows.shape[0], test_fraction=cfg.test_fraction, val_fraction=cfg.val_fraction, seed=cfg.seed)["val"]]
    with torch.no_grad():
        out = ForwardModelLoss(fm, beta=cfg.beta)(val)
    recomputed = sum(v for k, v in out.items() if k.startswith("loss_")).item()
    assert recomputed == pytest.approx(min(history), rel=1e-4)
    assert recomputed != pytest.approx(history[-1], rel=1e-3)
    assert meta["epoch"] == result["best_epoch"]


def test_missing_dataset_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no transition dataset at .*recipes.collect"):
        load_transitions(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no meta.json"):
        load_transitions(tmp_path / "empty")


def test_writer_refuses_another_layout_and_appends_to_its_own(tmp_path):
    rows = zero_rows(5)
    with TransitionWriter(tmp_path, [("touch", 3)], tasks=["explore"], chunk_size=4) as w:
        w.add(rows)
    with TransitionWriter(tmp_path, [("touch", 3)], tasks=["lift"], chunk_size=4) as w:
        assert w.meta["num_transitions"] == 5 and w.task_id("lift") == 1
        w.add(rows)
    assert load_transitions(tmp_path)[0].shape == (10,)
    with pytest.raises(ValueError, match="state layout"):
        TransitionWriter(tmp_path, [("touch", 4)], tasks=["explore"])


#: a small recording in chunks of 256 rows, two objects: a kill lands in the first object's
COLLECT = ["objects=[cube,egg]", "frames=3000", "num_envs=8", "frames_per_batch=256", "chunk_size=256", "progress=false"]


def _collect_until(out, chunks):
    """``python -m recipes.collect`` into ``out`` as a process, once it has written ``chunks`` chunks."""
    proc = subprocess.Popen([sys.executable, "-m", "recipes.collect", f"out={out}", *COLLECT], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while len(chunk_dirs(out)) < chunks and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read()[-2000:]
    return proc


def _assert_complete(out):
    """Every object holds exactly ``frames`` transitions, and no row twice (a rerun that replayed
    the first run's seed would record its episodes again, row for row)."""
    rows, meta = load_transitions(out)
    assert meta["transitions_per_task"] == {"explore": {"cube": 3000, "egg": 3000}}
    assert rows.shape[0] == 6000 and torch.isfinite(rows[keys.STATE]).all()
    assert torch.unique(rows[keys.STATE], dim=0).shape[0] == 6000
    assert torch.unique(rows[keys.POLICY_ACTION], dim=0).shape[0] == 6000  # nor the random actions replayed
    return rows


def test_a_completion_counts_the_chunks_not_a_stale_meta_json(tmp_path):
    """A kill between a chunk's rename and meta.json's update leaves the chunk uncounted there: the
    next run must count the chunks on disk, not record that chunk's rows again."""
    small = ["objects=[cube]", "num_envs=4", "frames_per_batch=64", "chunk_size=64", "progress=false", f"out={tmp_path}"]
    collect_from_cfg(compose_cfg("collection", "collect", *small, "frames=64"))
    stale = (tmp_path / "meta.json").read_text()
    collect_from_cfg(compose_cfg("collection", "collect", *small, "frames=128"))
    (tmp_path / "meta.json").write_text(stale)  # as if killed before the metadata of the second chunk
    collect_from_cfg(compose_cfg("collection", "collect", *small, "frames=128"))
    assert read_meta(tmp_path)["transitions_per_task"] == {"explore": {"cube": 128}}
    assert load_transitions(tmp_path)[0].shape[0] == 128


def test_collect_killed_mid_way_keeps_every_completed_chunk_and_the_same_command_completes_it(tmp_path):
    out = tmp_path / "killed"
    proc = _collect_until(out, 3)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    rows, meta = load_transitions(out)
    n = len(chunk_dirs(out))
    assert n >= 3 and rows.shape[0] == 256 * n  # every complete chunk, whole
    assert torch.isfinite(rows[keys.STATE]).all()
    done = run_here("collect", f"out={out}", *COLLECT)
    assert f"holds {256 * n} of 3000 explore transitions; recording the other {3000 - 256 * n}" in done.stdout
    _assert_complete(out)


def test_collect_stopped_by_sigterm_keeps_its_rows_and_a_complete_one_is_left_alone(tmp_path):
    out = tmp_path / "stopped"
    proc = _collect_until(out, 2)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in stderr, stderr[-2000:]
    assert "SIGTERM: stopped" in stdout and "The same command completes it" in stdout
    kept = load_transitions(out)[0].shape[0]
    assert 512 <= kept < 6000
    run_here("collect", f"out={out}", *COLLECT)
    rows = _assert_complete(out)
    again = run_here("collect", f"out={out}", *COLLECT)  # complete: nothing recorded, nothing changed
    assert "cube: " in again.stdout and "already holds 3000 explore transitions (frames=3000); skipped" in again.stdout
    assert torch.equal(load_transitions(out)[0][keys.STATE], rows[keys.STATE])


def test_a_policys_dataset_is_completed_in_its_own_task_and_not_mixed_with_random_rows(tmp_path):
    """With a trained policy the counts to complete are the checkpoint's task's (lift for
    zoo:lift-cube, whatever ``task=`` says), the completion records fresh episodes, and random
    actions are refused into it."""
    small = ["policy=zoo:lift-cube", "objects=[cube]", "frames_per_batch=64", "chunk_size=64", "progress=false",
             f"out={tmp_path}"]
    collect_from_cfg(compose_cfg("collection", "collect", *small, "frames=64"))
    collect_from_cfg(compose_cfg("collection", "collect", *small, "frames=192"))
    rows, meta = load_transitions(tmp_path)
    assert meta["tasks"] == ["lift"] and meta["transitions_per_task"] == {"lift": {"cube": 192}}
    assert torch.unique(rows[keys.STATE], dim=0).shape[0] == 192  # no episode of the first run recorded again
    again = collect_from_cfg(compose_cfg("collection", "collect", *small, "frames=192"))
    assert again["transitions"] == 192
    with pytest.raises(UserError, match="recorded with policy=zoo:lift-cube"):
        collect_from_cfg(compose_cfg("collection", "collect", *small[1:], "frames=256"))


def test_split_sizes_follow_the_thesis():
    s = split_indices(1000, test_fraction=0.2, val_fraction=0.3, seed=0)
    assert [len(s[k]) for k in ("test", "val", "train")] == [200, 240, 560]
    assert len(torch.cat(list(s.values())).unique()) == 1000
    with pytest.raises(ValueError, match="test_fraction"):
        split_indices(10, test_fraction=1.0, val_fraction=0.3, seed=0)


def test_train_fm_learns_and_writes_metrics(trained_fm):
    result, out = trained_fm
    history = result["history"]
    assert min(h["val_loss"] for h in history) < history[0]["val_loss"]  # validation loss goes down
    assert min(h["train_loss"] for h in history) < history[0]["train_loss"]
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    for name in ("touch_error", "touch_error_active", "angle_deg", "position_mm", "contact_precision", "contact_recall"):
        assert name in metrics
    assert 0 <= metrics["angle_deg"] <= 180 and metrics["position_mm"] > 0
    fm, meta = load_forward_model(out / "forward_model.pt")
    assert meta["hparams"]["latent_dim"] == 8 and meta["layout"][0] == ["touch", 92]
    assert meta["sizes"] == {"test": 480, "val": 576, "train": 1344}
    assert list(out.glob("events.out.tfevents*"))


def test_saved_model_reproduces_its_test_metrics(trained_fm, dataset):
    result, out = trained_fm
    again = evaluate_forward_model(out / "forward_model.pt", dataset)
    for name, value in result["metrics"].items():
        assert again[name] == pytest.approx(value, rel=1e-5, nan_ok=True), name
    assert evaluate_forward_model(out / "forward_model.pt", dataset, split="all")["touch_error"] > 0


def test_contact_loss_trains_through_the_same_recipe(dataset, tmp_path):
    cfg = compose_cfg("train_fm", "train_fm", f"dataset={dataset}", f"out_dir={tmp_path}", "latent_dim=4", "loss=contact",
                      "max_epochs=4", "progress=false", "encoder_hidden=[32]", "decoder_hidden=[32]")
    result = train_forward_model(cfg)
    assert result["history"][-1]["train_loss"] < result["history"][0]["train_loss"]
    fm, meta = load_forward_model(tmp_path / "forward_model.pt")
    assert meta["hparams"]["head"] == "contact" and keys.PRED_CONTACT in fm.out_keys


def test_encoder_alone_matches_the_model():
    fm = make_forward_model(245, 20, latent_dim=5, head="contact")
    td = TensorDict({keys.STATE: torch.randn(4, 245), keys.ACTION: torch.rand(4, 20)}, batch_size=[4])
    full = fm(td.clone())
    alone = encoder_of(fm)(td.select(keys.STATE))
    torch.testing.assert_close(alone[keys.LATENT], full[keys.LATENT])


def test_encoding_transform_is_frozen_and_matches_the_encoder(trained_fm):
    _, out = trained_fm
    fm, _ = load_forward_model(out / "forward_model.pt")
    env = make_env("lift", "egg", seed=0, fm=out / "forward_model.pt")
    check_env_specs(env)
    td = env.rollout(4)
    encoding = next(t for t in env.transform if isinstance(t, ForwardModelEncoding))
    assert not any(p.requires_grad for p in encoding.parameters())
    env.train()
    assert not encoding.encoder.training
    expected = encoder_of(fm)(TensorDict({keys.STATE: td["next", keys.STATE]}, batch_size=[4]))[keys.LATENT]
    torch.testing.assert_close(td["next", keys.LATENT], expected)
    assert td["next", keys.LATENT].shape == (4, 8) and not td["next", keys.LATENT].requires_grad


def test_layout_mismatch_names_what_differs():
    fm = make_forward_model(98, 20, latent_dim=3)
    env = make_env("lift", "cube")
    with pytest.raises(ValueError, match=r"'object_pose': the model was trained on 6 entries, this env has 7"):
        env.append_transform(ForwardModelEncoding(fm, layout=[("touch", 92), ("object_pose", 6)]))
    env = make_env("lift", "cube")
    with pytest.raises(ValueError, match=r"'goal_quat' \[4\]: not observed"):
        env.append_transform(ForwardModelEncoding(make_forward_model(96, 20, latent_dim=3), layout=[("touch", 92), ("goal_quat", 4)]))
    with pytest.raises(ValueError, match="98-D state but layout"):
        ForwardModelEncoding(fm, layout=[("touch", 92)])
    with pytest.raises(FileNotFoundError, match="no forward-model checkpoint at .*recipes.train_fm"):
        ForwardModelEncoding("/no/such/forward_model.pt")


def test_touch_mode_mismatch_is_refused(trained_fm):
    _, out = trained_fm
    with pytest.raises(ValueError, match="touch='continuous'.*touch='boolean'"):
        make_env("lift", "cube", fm=out / "forward_model.pt", touch="boolean")


def test_a_controller_checkpoint_is_not_a_forward_model(tmp_path):
    from torchhand.training import save_checkpoint

    save_checkpoint(tmp_path / "ctrl.pt", {"meta": {"algo": "ppo"}, "modules": {}})
    with pytest.raises(ValueError, match="not a forward-model checkpoint"):
        load_forward_model(tmp_path / "ctrl.pt")


@pytest.mark.parametrize("task", ALL_TASKS)
@pytest.mark.parametrize("object", ALL_OBJECTS)
def test_default_model_composes_with_every_task_and_object(task, object):
    assert DEFAULT_FM.is_file(), "the default forward model must ship inside the package"
    env = make_env(task, object, seed=0, fm="default", num_envs=2)
    check_env_specs(env)
    spec = env.observation_spec[keys.LATENT]
    _, meta = load_forward_model(DEFAULT_FM)
    assert spec.shape[-1] == meta["hparams"]["latent_dim"] + (4 if task == "rotate" else 0)


def test_default_model_provenance_ships_beside_it():
    text = (DEFAULT_FM.parent / "PROVENANCE.md").read_text()
    _, meta = load_forward_model(DEFAULT_FM)
    assert "recipes.collect" in text and "recipes.train_fm" in text
    for name in ("angle_deg", "position_mm", "touch_error"):
        assert name in meta["metrics"]
    assert sum(meta["objects"].values()) >= 300_000 and set(meta["objects"]) == {"cube", "egg", "pen"}


def test_fm_on_trains_with_the_default_model_and_critic_options(tmp_path):
    for critic in ("state", "latent"):
        run_dir = tmp_path / critic
        train_here(run_dir, "task=lift", "object=egg", "fm=on", f"fm.critic={critic}", "debug=smoke", "total_frames=2048",
                   "collect=true")
        from torchhand.training import load_checkpoint

        payload = load_checkpoint(run_dir / "checkpoints" / "last.pt")
        meta = payload["meta"]
        assert meta["obs_key"] == keys.LATENT and meta["fm"] == load_forward_model(DEFAULT_FM)[1]["id"]
        # what train() built: the actor's first layer takes the 40-D code, the critic's its input
        latent_dim = load_forward_model(DEFAULT_FM)[1]["hparams"]["latent_dim"]
        first = lambda sd: next(v for k, v in sd.items() if k.endswith("weight"))  # noqa: E731
        assert first(payload["modules"]["actor"]).shape[-1] == latent_dim
        assert first(payload["modules"]["critic"]).shape[-1] == (latent_dim if critic == "latent" else 245)
        cfg = OmegaConf.create(meta["config"])
        assert cfg.fm.critic == critic
        rows, data_meta = load_transitions(run_dir / "transitions")  # collect=true recorded the run's experience
        assert rows.shape[0] == 2048
        # the run normalizes the state it trains on (env.obs_norm); the dataset keeps the raw one.
        # debug=smoke: batches of 1024 frames from 32 hands, 32 steps each
        assert cfg.env.obs_norm and cfg.algo.frames_per_batch == 1024 and cfg.env.num_envs == 32
        assert_state_is_raw(rows, data_meta["layout"])
        assert_rows_line_up(rows, data_meta["layout"], steps_per_segment=32)
    # a trained checkpoint as the collecting policy (its own task, synergy, fm and obs norm)
    out = tmp_path / "from_checkpoint"
    cfg = compose_cfg("collection", "collect", f"out={out}", f"policy={tmp_path / 'latent' / 'checkpoints' / 'last.pt'}",
                      "objects=[pen]", "frames=100", "progress=false")
    collect_from_cfg(cfg)
    rows, meta = load_transitions(out)
    assert rows.shape[0] == 100 and meta["tasks"] == ["lift"] and set(rows[keys.OBJECT_ID].tolist()) == {2}


def test_fm_sweep_writes_the_grid_summary(dataset, tmp_path):
    cmd = [sys.executable, "-m", "recipes.train_fm", "-m", f"dataset={dataset}", "batch_size=64,128", "latent_dim=4",
           "max_epochs=2", "encoder_hidden=[32]", "decoder_hidden=[32]", "progress=false", "torch_threads=1",
           f"hydra.sweep.dir={tmp_path}"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    table = (tmp_path / "fm_summary.md").read_text()
    assert table.count("| thesis | ") == 2 and "| 64 | 4 |" in table and "| 128 | 4 |" in table
    assert len(json.loads((tmp_path / "fm_summary.json").read_text())) == 2
