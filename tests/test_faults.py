"""Trust: kills at random moments corrupt nothing; the same seed gives the same evaluation; bad
input on the command line gets an error naming the value and the fix."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from torchhand import keys, make_env
from torchhand.data import chunk_dirs, load_transitions
from torchhand.training import load_checkpoint

from conftest import run, run_here, train_cmd, train_here

ROOT = Path(__file__).resolve().parents[1]


def _frames(checkpoint: Path) -> int:
    """Frames of the checkpoint at ``checkpoint`` (0 while there is none)."""
    return load_checkpoint(checkpoint)["meta"]["frames"] if checkpoint.is_file() else 0


def test_sigkill_at_random_moments_leaves_everything_readable(tmp_path):
    overrides = ["task=lift", "object=cube", "debug=smoke", "total_frames=6144", "checkpoint_every=1024", "eval_episodes=1",
                 "collect=true", "algo.frames_per_batch=512"]
    last = tmp_path / "checkpoints" / "last.pt"

    def resume():
        return ["resume=true"] if last.is_file() else []

    rng = random.Random(0)
    killed_at = 0
    for _ in range(3):
        proc = subprocess.Popen(train_cmd(tmp_path, *overrides, *resume()), cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # Wait for this run's own progress (a checkpoint past the last kill) however busy the
        # machine is, then kill somewhere between two checkpoints: mid-batch, mid-write, anywhere.
        deadline = time.time() + 600
        while proc.poll() is None and time.time() < deadline and _frames(last) <= killed_at:
            time.sleep(0.05)
        time.sleep(rng.uniform(0.0, 1.0))
        assert proc.poll() is None, "the run ended (or failed) before the kill: it must land mid-run"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        frames = _frames(last)
        assert killed_at < frames < 6144, (killed_at, frames)  # it ran on from the last kill, and was cut short
        killed_at = frames
        for path in sorted((tmp_path / "checkpoints").glob("*.pt")):
            load_checkpoint(path)  # every checkpoint on disk is whole (a leftover .tmp is never read)
        if chunk_dirs(tmp_path / "transitions"):
            load_transitions(tmp_path / "transitions")  # every completed chunk loads
        assert not (tmp_path / "eval.json").is_file()
    run(train_cmd(tmp_path, *overrides, *resume()))
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]["frames"] == 6144
    assert json.loads((tmp_path / "eval.json").read_text())["frames"] == 6144


def test_same_seed_same_config_same_first_evaluation(tmp_path):
    results = []
    for name in ("a", "b"):
        train_here(tmp_path / name, "task=explore", "object=egg", "debug=smoke", "total_frames=1024", "seed=3", "eval_episodes=2")
        results.append(json.loads((tmp_path / name / "eval.json").read_text())["results"])
    assert results[0] == results[1]


def test_unknown_names_on_the_command_line(tmp_path):
    for override, options in [("task=reach", "explore, lift, rotate, stabilize"), ("object=ball", "cube, egg, pen"),
                              ("synergy=pca", "adhoc, adhoc_wrist, full18, full20, human")]:
        out = train_here(tmp_path, override, check=False)
        assert out.returncode == 2  # a user's mistake, before Hydra composes anything
        group = override.split("=")[0]
        assert f"{override}: no such {group}" in out.stderr and options in out.stderr, out.stderr[-1500:]
    out = run_here("train_fm", f"dataset={tmp_path / 'none'}", check=False)
    assert out.returncode != 0 and "no transition dataset at" in out.stderr and "recipes.collect" in out.stderr


def _corrupt(env, backend):
    base = env.base_env
    if backend == "native":
        base.state[1, base._qvel] = float("nan")
    else:
        base._env.unwrapped.data.qvel[:] = float("nan")


@pytest.mark.parametrize("backend", ["native", "gym"])
def test_an_unstable_step_restarts_that_hand_and_says_so(backend):
    env = make_env("lift", "cube", seed=0, backend=backend, **({"num_envs": 3} if backend == "native" else {}))
    td = env.reset()
    _corrupt(env, backend)
    td["action"] = env.action_spec.zero()
    out = env.step(td)["next"]
    hit = torch.tensor([False, True, False]) if backend == "native" else torch.tensor([True])
    assert torch.equal(out[keys.SIM_RESET].reshape(-1), hit)
    assert torch.equal(out[keys.TRUNCATED].reshape(-1), hit) and torch.equal(out[keys.DONE].reshape(-1), hit)
    assert not out[keys.TERMINATED].any()  # not the policy's failure
    assert torch.isfinite(out[keys.STATE]).all()  # the restarted hand observes a fresh start


def test_training_goes_on_through_instability_and_logs_it(tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from torchhand.envs.native_backend import NativeHandEnv
    from torchhand.training import train

    original, calls = NativeHandEnv._simulate, {"n": 0}

    def unstable_now_and_then(self, states, ctrl, nstep):
        states = states.copy()
        if nstep == 20:
            calls["n"] += 1
            if calls["n"] % 10 == 0:  # every tenth env step, one hand blows up
                states[0, self._qvel] = float("inf")
        return original(self, states, ctrl, nstep)

    monkeypatch.setattr(NativeHandEnv, "_simulate", unstable_now_and_then)
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["debug=smoke", "total_frames=2048", "eval_episodes=1", f"run_dir={tmp_path}"])
    final = train(cfg)
    assert final["frames"] == 2048 and final["perf/sim_resets"] >= 5
    acc = EventAccumulator(str(tmp_path))
    acc.Reload()
    assert acc.Scalars("perf/sim_resets")[-1].value == final["perf/sim_resets"]


def test_mujoco_warnings_go_to_logging_not_to_a_file_in_the_working_directory(tmp_path):
    """An unstable step on both backends: MuJoCo's warning is logged (counted), and no
    MUJOCO_LOG.TXT appears in the working directory."""
    script = (
        "import logging, torch\n"
        "logging.basicConfig(level=logging.WARNING)\n"
        "from torchhand import make_env\n"
        "from torchhand.envs import mujoco_log\n"
        "for backend in ('gym', 'native'):\n"
        "    env = make_env('lift', 'cube', seed=0, backend=backend)\n"
        "    td = env.reset()\n"
        "    base = env.base_env\n"
        "    if backend == 'native':\n"
        "        base.state[0, base._qvel] = float('nan')\n"
        "    else:\n"
        "        base._env.unwrapped.data.qvel[:] = float('nan')\n"
        "    td['action'] = env.action_spec.zero()\n"
        "    assert env.step(td)['next', 'sim_reset'].all()\n"
        "print('counted', sum(mujoco_log.counts().values()))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr[-2000:]
    assert "MuJoCo warning: Nan, Inf or huge value in QVEL" in out.stderr
    assert int(out.stdout.split("counted")[-1]) >= 2
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_no_tracked_file_is_larger_than_2_mb():
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True).stdout.split("\0")
    big = [f for f in files if f and (ROOT / f).is_file() and (ROOT / f).stat().st_size > 2 * 2**20]
    assert not big, f"tracked files over 2 MB: {big}"


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), pytest.param(signal.SIGTERM, 143, marks=pytest.mark.slow)])
def test_ctrl_c_and_sigterm_checkpoint_and_say_how_to_resume(tmp_path, sig, code):
    overrides = ["task=stabilize", "object=cube", "debug=smoke", "total_frames=12288", "checkpoint_every=100000",
                 "eval_episodes=1", "algo.frames_per_batch=512"]
    proc = subprocess.Popen(train_cmd(tmp_path, *overrides), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 600
    # the event file appears when training starts (the signal handler is in place from then on)
    while time.time() < deadline and proc.poll() is None and not list(tmp_path.glob("events.out.tfevents*")):
        time.sleep(0.1)
    time.sleep(2)
    assert proc.poll() is None, "the run ended before the signal"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == code, err[-2000:]
    assert "Traceback" not in err and f"{signal.Signals(sig).name}: stopped at" in err
    frames = load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]["frames"]
    assert 0 < frames < 12288  # the checkpoint of the interrupted run, not a periodic one (every 100k)
    command = err.strip().splitlines()[-1].split()
    assert command[:3] == ["python", "-m", "recipes.train"] and "resume=true" in command and "total_frames=12288" in command
    # the printed command, with one batch more to go instead of the rest of the 12,288 frames (the
    # resume is what is tested, not the remaining training)
    command = [f"total_frames={frames + 512}" if arg == "total_frames=12288" else arg for arg in command]
    run([sys.executable, *command[1:]])
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]["frames"] == frames + 512
