"""Training end to end through the real entry points (in subprocesses where the process is the
subject), resume after a kill, a sweep."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from torchhand.training import check_compatible, load_checkpoint, save_checkpoint

from conftest import run, run_here, train_cmd, train_here

ROOT = Path(__file__).resolve().parents[1]
SCALARS = ["train/reward", "train/episode_reward", "perf/fps", "loss/objective", "reward/palm", "train/off_palm"]


def numbers(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from numbers(v)
    elif isinstance(obj, (int, float)):
        yield obj


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("ppo")
    # torch_threads=null: every core, whatever TORCHHAND_TORCH_THREADS (conftest) says
    out = run(train_cmd(run_dir, "task=lift", "object=egg", "algo=ppo", "debug=smoke", "torch_threads=null"))
    return run_dir, out.stdout


def test_ppo_smoke_logs_checkpoints_and_evaluates(ppo_run):
    run_dir, stdout = ppo_run
    acc = EventAccumulator(str(run_dir))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    for name in SCALARS:
        assert name in tags, (name, sorted(tags))
    assert {"loss/critic", "loss/entropy", "reward/height", "reward/drop"} <= tags
    payload = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert payload["meta"]["frames"] == 4096 and payload["meta"]["task"] == "lift"
    assert {"actor", "critic", "obs_norm"} <= set(payload["modules"])
    result = json.loads((run_dir / "eval.json").read_text())
    entry = result["results"]["egg"]
    assert set(entry) == {"trained", "random"}
    assert all(math.isfinite(v) for v in numbers(entry))
    assert "share of steps off the palm" in stdout and "frames/s" in stdout


def test_eval_json_and_checkpoint_record_what_reproduces_the_run(ppo_run):
    """Versions, the update thread count (every core without ``torch_threads``), the commit and the
    CPU are in eval.json and in the checkpoint's meta: what decides whether a rerun is bit-identical.

    The versions are the installed distributions' (``importlib.metadata``). A build's local suffix
    (``2.16.0+cu132``) may be in ``torch.__version__`` and not in the distribution's version (PyPI's
    CUDA wheels), so the release the code reports is compared without it."""
    import platform
    from importlib import metadata

    import torchrl

    def release(version):  # PEP 440: the local version label follows the "+"
        return str(version).partition("+")[0]

    run_dir, _ = ppo_run
    for recorded in (json.loads((run_dir / "eval.json").read_text())["provenance"],
                     load_checkpoint(run_dir / "checkpoints" / "last.pt")["meta"]["provenance"]):
        for package, module in (("torch", torch), ("torchrl", torchrl)):
            assert recorded["versions"][package] == metadata.version(package)
            assert release(recorded["versions"][package]) == release(module.__version__)
        assert recorded["torch_threads"] == os.cpu_count() and recorded["python"] == platform.python_version()
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        assert recorded["commit"] == (head or None)
        model = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                      if ln.startswith("model name")), None) if Path("/proc/cpuinfo").is_file() else None
        assert recorded["cpu"] == (model or platform.processor() or None)
        assert recorded["cpu_capability"] == torch.backends.cpu.get_cpu_capability()


def test_sac_warm_up_ends_at_init_random_frames_even_with_a_smaller_buffer():
    """The thesis's replay buffer (10,000) is smaller than the reference warm-up (25,600 frames):
    SAC must still start its updates when the warm-up frames have been collected."""
    from hydra import compose, initialize_config_dir

    from torchhand import make_env
    from torchhand.training.agents import make_agent

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["algo=sac", "algo.compile=false", "task=stabilize", "run_dir=/tmp/unused", "algo.buffer_size=64",
                                           "algo.init_random_frames=128", "algo.batch_size=16", "algo.utd_ratio=0.25"])
    env = make_env("stabilize", "cube", num_envs=8, max_steps=20)
    agent = make_agent(cfg, env, "state")
    done = []
    for step in range(1, 7):
        with torch.no_grad():
            batch = env.rollout(4, break_when_any_done=False)  # 32 frames
        done.append(bool(agent.update(batch, progress=step / 6, frames=32 * step)))
    assert done == [False, False, False, True, True, True]  # 128 frames in, the buffer holding only 64
    assert len(agent.buffer) == 64


@pytest.mark.parametrize(("done", "random_left"), [(0, 96), (64, 32), (96, 0), (160, 0)])
def test_a_resumed_collector_plays_only_the_warm_ups_random_frames_that_are_left(done, random_left):
    """SAC's first ``init_random_frames`` frames are random actions, counted over the whole run: a
    run resumed after the warm-up must not play random actions again (its buffer is refilled from
    the checkpoint), one resumed during it only the rest."""
    from hydra import compose, initialize_config_dir

    from torchhand import make_env
    from torchhand.training.agents import make_agent
    from torchhand.training.train import make_collector

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["algo=sac", "algo.compile=false", "task=stabilize", "run_dir=/tmp/unused",
                                           "algo.init_random_frames=96", "algo.frames_per_batch=32"])
    env = make_env("stabilize", "cube", num_envs=8, max_steps=20)
    collector = make_collector(cfg, env, make_agent(cfg, env, "state").policy, frames_left=256, frames_done=done)
    try:
        assert collector.init_random_frames == random_left  # TorchRL's collector plays these with env.rand_action
    finally:
        collector.shutdown()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_non_finite_loss_skips_the_step_and_keeps_the_weights(algo):
    """A NaN in a batch (a reward here) must not reach the weights: the step is skipped and counted."""
    from hydra import compose, initialize_config_dir

    from torchhand import make_env
    from torchhand.training.agents import make_agent

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"):
        extra = ["algo.minibatch_size=16", "algo.epochs=1"] if algo == "ppo" else [  # compiling SAC's loss: ~70 s, and the
            "algo.init_random_frames=0", "algo.batch_size=16", "algo.utd_ratio=0.125", "algo.compile=false"]  # guard is outside it
        cfg = compose("config", overrides=[f"algo={algo}", "task=stabilize", "run_dir=/tmp/unused", *extra])
    env = make_env("stabilize", "cube", num_envs=8, max_steps=20)
    agent = make_agent(cfg, env, "state")
    with torch.no_grad():
        batch = env.rollout(4, agent.policy, break_when_any_done=False)  # with the log-probs PPO needs
    batch["next", "reward"][:] = float("nan")
    before = [p.detach().clone() for p in agent.actor.parameters()]
    stats = agent.update(batch, progress=0.5, frames=32)
    assert stats["skipped_updates"] >= 1
    assert all(torch.equal(a, b) for a, b in zip(before, agent.actor.parameters()))  # untouched, finite


def test_sac_smoke(tmp_path):
    train_here(tmp_path, "task=explore", "object=cube", "algo=sac", "debug=smoke", "algo.utd_ratio=0.05")
    acc = EventAccumulator(str(tmp_path))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"loss/actor", "loss/qvalue", "loss/alpha", "train/n_orientations", "reward/novelty"} <= tags
    payload = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert {"actor", "loss"} <= set(payload["modules"]) and {"actor", "critic", "alpha"} == set(payload["optimizers"])
    assert all(math.isfinite(v) for v in numbers(json.loads((tmp_path / "eval.json").read_text())["results"]))


def test_evaluate_recipe_on_another_object(ppo_run):
    run_dir, _ = ppo_run
    out = run_here("evaluate", f"checkpoint={run_dir / 'checkpoints' / 'last.pt'}", "object=pen", "episodes=2")
    assert "evaluated on pen" in out.stdout
    results = json.loads((run_dir / "eval.json").read_text())["results"]
    assert {"egg", "pen"} <= set(results)  # the end-of-training evaluation is kept


def test_evaluate_recipe_keeps_a_run_evaluation_of_another_size(ppo_run, tmp_path):
    """A quick look at a run's policy (another episode count, same object) must not replace the
    run's own evaluation, which the experiment reports read: refused, nothing written, unless
    overwrite=true or out=PATH."""
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(ppo_run[0], run_dir)  # the module's run stays as it is for the other tests
    before = (run_dir / "eval.json").read_text()
    held = json.loads(before)["results"]["egg"]["trained"]["episodes"]
    ckpt = f"checkpoint={run_dir / 'checkpoints' / 'last.pt'}"
    out = run_here("evaluate", ckpt, f"episodes={held + 1}", check=False)
    assert out.returncode != 0 and "Traceback" not in out.stderr, out.stderr[-2000:]
    assert f"already holds a {held}-episode evaluation on egg; this one is {held + 1} episodes" in out.stderr
    assert "overwrite=true" in out.stderr and (run_dir / "eval.json").read_text() == before
    run_here("evaluate", ckpt, f"episodes={held + 1}", f"out={tmp_path / 'look' / 'eval.json'}")  # a new directory
    assert json.loads((tmp_path / "look" / "eval.json").read_text())["results"]["egg"]["trained"]["episodes"] == held + 1
    run_here("evaluate", ckpt, f"episodes={held + 1}", "overwrite=true")
    assert json.loads((run_dir / "eval.json").read_text())["results"]["egg"]["trained"]["episodes"] == held + 1


def test_resume_after_a_kill_reaches_the_frame_count(tmp_path):
    overrides = ["task=stabilize", "object=cube", "debug=smoke", "checkpoint_every=1024", "eval_episodes=1"]
    proc = subprocess.Popen(train_cmd(tmp_path, *overrides), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    last = tmp_path / "checkpoints" / "last.pt"
    deadline = time.time() + 300
    while not last.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert last.exists(), "no checkpoint appeared"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = load_checkpoint(last)["meta"]["frames"]
    assert 1024 <= killed_at < 4096
    run(train_cmd(tmp_path, *overrides, "resume=true"))
    assert load_checkpoint(last)["meta"]["frames"] == 4096
    assert json.loads((tmp_path / "eval.json").read_text())["frames"] == 4096


def test_resume_without_a_checkpoint_says_how(tmp_path):
    out = train_here(tmp_path, "debug=smoke", "resume=true", check=False)
    assert out.returncode != 0 and "resume=true but there is no" in out.stderr


def test_checkpoint_errors(tmp_path, ppo_run):
    run_dir, _ = ppo_run
    payload = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        load_checkpoint(tmp_path / "nope.pt")
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes((run_dir / "checkpoints" / "last.pt").read_bytes()[:1000])
    with pytest.raises(ValueError, match="truncated or corrupted"):
        load_checkpoint(truncated)
    evil = tmp_path / "evil.pt"
    torch.save({"meta": {}, "modules": {}, "obj": Path("x")}, evil)  # an arbitrary object: never unpickled
    with pytest.raises(ValueError, match="never unpickles arbitrary objects"):
        load_checkpoint(evil)
    other = {**payload["meta"], "task": "rotate", "action_dim": 6}
    with pytest.raises(ValueError, match="(?s)task: checkpoint has 'lift', this env has 'rotate'.*action_dim"):
        check_compatible(payload["meta"], other)
    # Atomic writes leave no temp file behind.
    save_checkpoint(tmp_path / "c.pt", {"meta": {}, "modules": {}})
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize(("field", "other"), [
    ("task", "rotate"), ("action_dim", 7), ("obs_key", "latent"),
    ("obs_layout", [["touch", 92], ["object_pose", 7]]),  # the same width elsewhere, other inputs
    ("fm", "0123abcd"), ("fm_mode", "finetune"),
])
def test_a_checkpoint_is_refused_by_an_env_that_differs_in_any_layout_field(field, other):
    """Every field of the layout is checked, each named in the refusal: a policy loaded into an
    env whose observation has another layout (same width, other entries) would act on wrong inputs
    without an error anywhere else."""
    saved = {"task": "lift", "action_dim": 20, "obs_key": "state", "obs_layout": [["touch", 92], ["object_pose", 13]],
             "fm": None}
    check_compatible(saved, dict(saved))  # the same layout passes
    with pytest.raises(ValueError, match=f"{field}: checkpoint has"):
        check_compatible(saved, {**saved, field: other})


def test_init_from_checks_the_layout(tmp_path, ppo_run):
    run_dir, _ = ppo_run
    ckpt = run_dir / "checkpoints" / "last.pt"
    out = train_here(tmp_path, "task=rotate", "debug=smoke", f"init_from={ckpt}", check=False)
    assert out.returncode != 0 and "does not fit this env" in out.stderr and "task" in out.stderr
    assert "Traceback" not in out.stderr  # the message, not a stack


def test_two_by_two_sweep_and_summary(tmp_path):
    sweep = tmp_path / "sweep"
    run(
        [sys.executable, "-m", "recipes.train", "-m", "task=lift,stabilize", "seed=0,1", "debug=smoke", "total_frames=512",
         "eval_episodes=1", "logger=none", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}"],
        timeout=900,
    )
    evals = sorted(sweep.rglob("eval.json"))
    assert len(evals) == 4
    out = run([sys.executable, "-m", "recipes.summarize", str(sweep)])
    assert out.stdout.count("| task=") == 4 + 2  # a row per run, then one per config across its two seeds
    assert (sweep / "summary.csv").read_text().count("\n") == 5
    across = out.stdout.split("Across seeds")[1].split("\n\n", 1)[1]  # the table, after its heading
    assert "| task=lift debug=smoke" in across and "seed=" not in across and "| 2 |" in across


def test_two_local_collector_workers(tmp_path):
    run(train_cmd(tmp_path, "task=stabilize", "object=cube", "debug=smoke", "total_frames=2048", "env.obs_norm=false",
                  "env.num_envs=4", "collector.num_workers=2", "eval_episodes=1"))
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]["frames"] == 2048


def test_workers_refuse_per_worker_normalization(tmp_path):
    out = train_here(tmp_path, "debug=smoke", "collector.num_workers=2", check=False)
    assert out.returncode != 0 and "env.obs_norm=false" in out.stderr


def test_asynchronous_collection_trains_to_the_end(tmp_path):
    """collector.sync=false: TorchRL's asynchronous collector (one worker process that keeps stepping
    while this one updates) trains to the final frame count, checkpoints and evaluates as a
    synchronous run does. (Its weight pushes to the worker are TorchRL's, tested there.)"""
    run(train_cmd(tmp_path, "task=lift", "object=cube", "debug=smoke", "total_frames=2048", "env.obs_norm=false",
                  "env.num_envs=4", "collector.sync=false", "eval_episodes=1"))
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]["frames"] == 2048
    assert json.loads((tmp_path / "eval.json").read_text())["frames"] == 2048


def test_asynchronous_collection_refuses_per_worker_normalization(tmp_path):
    out = train_here(tmp_path, "debug=smoke", "collector.sync=false", check=False)
    assert out.returncode != 0
    assert "collector.sync=false with env.obs_norm=true" in out.stderr and "env.obs_norm=false" in out.stderr


@pytest.mark.slow
def test_submitit_local_multirun(tmp_path):
    """The code path Slurm uses (hydra-submitit-launcher: pickled jobs, a submitit folder, results
    read back), on this machine with submitit_local: 2 jobs, both trained and evaluated."""
    sweep = tmp_path / "sweep"
    run(
        [sys.executable, "-m", "recipes.train", "-m", "task=lift", "seed=0,1", "debug=smoke", "total_frames=512",
         "eval_episodes=1", "logger=none", "torch_threads=1", "hydra/launcher=submitit_local",
         "hydra.launcher.timeout_min=10", "hydra.launcher.cpus_per_task=1", f"hydra.sweep.dir={sweep}"],
        timeout=900,
    )
    evals = sorted(sweep.rglob("eval.json"))
    assert len(evals) == 2
    assert [p.parent.name.split(",")[3] for p in evals] == ["seed=0", "seed=1"]  # one job per seed
    assert list((sweep / ".submitit").rglob("*_result.pkl"))  # the results went through submitit's files


@pytest.mark.slow  # a local Ray cluster: minutes to start, and its weight sync times out on a loaded machine
def test_two_ray_collectors(tmp_path):
    """collector.backend=ray: TorchRL's RayCollector with 2 remote collectors on a local Ray instance
    (what a cluster gets with RAY_ADDRESS set), to the same final frame count."""
    run(train_cmd(tmp_path, "task=stabilize", "object=cube", "debug=smoke", "total_frames=2048", "env.obs_norm=false",
                  "env.num_envs=4", "collector.num_workers=2", "collector.backend=ray", "eval_episodes=1", "torch_threads=1"),
        timeout=900)
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]["frames"] == 2048


@pytest.mark.slow
def test_ray_launcher_multirun(tmp_path):
    """hydra/launcher=ray (hydra-ray-launcher on a local Ray instance): a 2-job multirun."""
    sweep = tmp_path / "sweep"
    run([sys.executable, "-m", "recipes.train", "-m", "hydra/launcher=ray", "seed=0,1", "task=lift", "debug=smoke",
         "total_frames=512", "eval_episodes=1", "logger=none", "torch_threads=1", f"hydra.sweep.dir={sweep}"], timeout=900)
    assert len(sorted(sweep.rglob("eval.json"))) == 2


@pytest.mark.parametrize("config_name, flag", [("train", ""), ("config", "--config-name=config "), (None, "--config-name=config ")])
def test_the_resume_command_names_the_primary_config_the_run_was_composed_from(tmp_path, config_name, flag):
    """recipes.train composes conf/train.yaml; runs composed from conf/config.yaml (the experiments',
    which record no hydra.yaml, and recipes.train's before conf/train.yaml) resume from that one."""
    from torchhand.training.train import Run, resume_command

    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "overrides.yaml").write_text("- task=explore\n- seed=2\n")
    if config_name is not None:
        (tmp_path / ".hydra" / "hydra.yaml").write_text(f"hydra:\n  job:\n    config_name: {config_name}\n")
    command = resume_command(None, Run(tmp_path))
    assert command == f"python -m recipes.train {flag}task=explore seed=2 resume=true hydra.run.dir={tmp_path}"
