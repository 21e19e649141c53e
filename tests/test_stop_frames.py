"""``stop_frames``: a run stops early (checkpoint, evaluation) while its learning rate anneals over
``total_frames``, and ``resume=true`` without it goes on to ``total_frames`` (rotate's spin stage is
1.6M frames of a 2M run; before ``stop_frames`` it was stopped with Ctrl-C after a file appeared)."""

import json
import shutil

import pytest
import torch
from omegaconf import OmegaConf

from torchhand.training import load_checkpoint
from torchhand.training.config import fit_budget

from conftest import train_here

SMOKE = ["task=lift", "object=egg", "debug=smoke", "total_frames=3072", "eval_episodes=4", "algo.frames_per_batch=512",
         "torch_threads=1"]


def _logged_lr(run_dir) -> dict[int, float]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    acc.Reload()
    return {e.step: e.value for e in acc.Scalars("loss/lr")}


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """A 3072-frame run stopped at 2048 frames (off its 1536-frame checkpoint grid: the stop itself
    must write last.pt), and the same run uninterrupted, checkpointed every 1024 frames."""
    root = tmp_path_factory.mktemp("stop")
    train_here(root / "stopped", *SMOKE, "stop_frames=2048")
    train_here(root / "whole", *SMOKE, "checkpoint_every=1024")
    return root


def test_a_stopped_run_ends_at_stop_frames_with_a_checkpoint_and_an_evaluation(stopped):
    run = stopped / "stopped"
    last = load_checkpoint(run / "checkpoints" / "last.pt")
    assert last["meta"]["frames"] == 2048 and last["meta"]["total_frames"] == 3072
    assert sorted(p.name for p in (run / "checkpoints").glob("frames_*.pt")) == ["frames_000001536.pt", "frames_000002048.pt"]
    evaluation = json.loads((run / "eval.json").read_text())
    assert evaluation["frames"] == 2048 and evaluation["results"]["egg"]["trained"]["metric"]["mean"] >= 0


def test_its_learning_rate_anneals_over_total_frames(stopped):
    """At 2048 of 3072 frames PPO trains at a third of its rate, as the uninterrupted run does there
    (a run of total_frames=2048 would have annealed to 0)."""
    lr0 = float(OmegaConf.load(stopped / "stopped" / ".hydra" / "config.yaml").algo.optimizer.lr)
    logged = _logged_lr(stopped / "stopped")
    assert max(logged) == 2048
    assert logged[2048] == pytest.approx(lr0 / 3, rel=1e-5) == _logged_lr(stopped / "whole")[2048]


def test_the_stopped_policy_is_the_uninterrupted_runs_at_that_frame(stopped):
    """Stopping changes where the run ends, nothing before it: the stopped run's last.pt holds the
    weights the uninterrupted run checkpointed at the same frame."""
    mine = load_checkpoint(stopped / "stopped" / "checkpoints" / "last.pt")["modules"]
    theirs = load_checkpoint(stopped / "whole" / "checkpoints" / "frames_000002048.pt")["modules"]
    for module in ("actor", "critic"):
        for name, value in theirs[module].items():
            assert torch.equal(mine[module][name], value), (module, name)


def test_resume_without_stop_frames_goes_on_to_total_frames(stopped, tmp_path):
    again = tmp_path / "again"
    shutil.copytree(stopped / "stopped", again)
    # resumed with its stop_frames it is done: it evaluates the same policy again, training nothing
    (again / "eval.json").unlink()
    train_here(again, *SMOKE, "stop_frames=2048", "resume=true")
    assert load_checkpoint(again / "checkpoints" / "last.pt")["meta"]["frames"] == 2048
    assert json.loads((again / "eval.json").read_text())["results"] == json.loads(
        (stopped / "stopped" / "eval.json").read_text())["results"]
    train_here(again, *SMOKE, "resume=true")
    assert load_checkpoint(again / "checkpoints" / "last.pt")["meta"]["frames"] == 3072
    lr0 = float(OmegaConf.load(again / ".hydra" / "config.yaml").algo.optimizer.lr)
    assert _logged_lr(again)[2560] == pytest.approx(lr0 * (1 - 2560 / 3072), rel=1e-5)


def test_the_stop_message_gives_the_command_that_goes_on(tmp_path, capsys):
    from torchhand.training.train import Run, resume_command

    run = Run(tmp_path)
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(OmegaConf.create(["task=rotate", "total_frames=2000000", "stop_frames=1600000", "seed=1"]),
                   tmp_path / ".hydra" / "overrides.yaml")
    command = resume_command(None, run, without=("stop_frames",))
    assert command.endswith(f"task=rotate total_frames=2000000 seed=1 resume=true hydra.run.dir={tmp_path}")
    assert "stop_frames" in resume_command(None, run)  # a Ctrl-C's resume keeps stopping where it would have


def test_stop_frames_is_rounded_to_whole_batches():
    from hydra import compose, initialize_config_dir

    from conftest import ROOT

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["run_dir=/tmp/unused", "task=lift", "total_frames=8192",
                                           "algo.frames_per_batch=1024", "stop_frames=3000"])
    fitted, notes = fit_budget(cfg)
    assert fitted.stop_frames == 3072 and "stop_frames: 3000 -> 3072 (a whole number of 1024-frame batches)" in notes
