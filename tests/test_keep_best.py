"""``keep_best=true``: the best intermediate evaluation's policy as ``checkpoints/best.pt``,
evaluated at the end into ``eval_best.json`` (a resumed run goes on from the best it had); the
intermediate evaluations play validation episodes, never the final evaluation's; and an
evaluation of a checkpoint other than ``last.pt`` goes beside the run's ``eval.json``, not over it."""

import json
import shutil

import pytest
import torch
from hydra import compose, initialize_config_dir

from torchhand import zoo
from torchhand.errors import UserError
from torchhand.training import evaluate_checkpoint, load_checkpoint, run_settings, train
from torchhand.training.policy import EVAL_SEED_OFFSET, VALIDATION_SEED_OFFSET
from torchhand.training.schema import ConfigError

from conftest import ROOT, run_here

train_module = __import__("torchhand.training.train", fromlist=["train"])  # the module, not the function


def compose_cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def smoke(run_dir, *extra):
    # 1024-frame batches: an intermediate evaluation and a periodic checkpoint after each
    return compose_cfg("task=lift", "object=egg", "debug=smoke", "eval_every=1024", "eval_every_episodes=2",
                       "checkpoint_every=1024", "logger=none", f"run_dir={run_dir}", *extra)


def scripted(monkeypatch, metrics):
    """The intermediate evaluations return ``metrics`` in turn; returns the frames they were at."""
    at, queue = [], list(metrics)

    def fake(rs, settings, policy, train_env):
        return queue.pop(0)

    original = train_module.IntermediateEval.after_update

    def recording(self, step):
        before = self.next_eval
        original(self, step)
        if self.next_eval != before or step.last:
            at.append(step.frames)

    monkeypatch.setattr(train_module, "_intermediate_eval", fake)
    monkeypatch.setattr(train_module.IntermediateEval, "after_update", recording)
    return at


@pytest.fixture(scope="module")
def best_run(tmp_path_factory):
    """A 4096-frame smoke run whose four intermediate evaluations score 0.2, 0.7, 0.7, 0.1."""
    run_dir = tmp_path_factory.mktemp("best")
    with pytest.MonkeyPatch.context() as mp:
        at = scripted(mp, [0.2, 0.7, 0.7, 0.1])
        final = train(smoke(run_dir, "keep_best=true"))
    return run_dir, at, final


def test_best_pt_is_the_policy_of_the_first_best_evaluation(best_run):
    run_dir, at, final = best_run
    assert at == [1024, 2048, 3072, 4096]
    best = load_checkpoint(run_dir / "checkpoints" / "best.pt")
    # the first of the two 0.7s: a tie keeps the earlier policy
    assert best["meta"]["best"]["frames"] == 2048 and best["meta"]["best"]["metric"] == pytest.approx(0.7)
    same_frames = load_checkpoint(run_dir / "checkpoints" / "frames_000002048.pt")
    for name in ("actor", "obs_norm"):  # (the normalization's state is nested: assert_close walks it)
        torch.testing.assert_close(best["modules"][name], same_frames["modules"][name], rtol=0, atol=0)
    last = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert not all(torch.equal(v, last["modules"]["actor"][k]) for k, v in best["modules"]["actor"].items())
    assert final["best/frames"] == 2048


def test_the_best_policy_is_evaluated_beside_the_last_on_the_same_episodes(best_run, tmp_path):
    run_dir, _, final = best_run
    last, best = (json.loads((run_dir / name).read_text()) for name in ("eval.json", "eval_best.json"))
    assert last["frames"] == 4096 and last["checkpoint"].endswith("last.pt")
    assert best["frames"] == 2048 and best["checkpoint"].endswith("best.pt") and best["best"]["metric"] == pytest.approx(0.7)
    assert best["results"]["egg"]["random"] == last["results"]["egg"]["random"]  # (not played again)
    # the final evaluation's episodes (the run's seed 0 + EVAL_SEED_OFFSET): best.pt evaluated there
    # on its own gives the same numbers
    again = evaluate_checkpoint(run_dir / "checkpoints" / "best.pt", episodes=2, seed=EVAL_SEED_OFFSET, random=False,
                                out=tmp_path / "again.json")
    assert again["trained"] == best["results"]["egg"]["trained"]
    assert best["results"]["egg"]["trained"]["episodes"] == last["results"]["egg"]["trained"]["episodes"] == 2
    assert final["eval/best/off_palm_mean"] == best["results"]["egg"]["trained"]["metric"]["mean"]


def test_a_resumed_run_keeps_the_best_it_had(tmp_path, monkeypatch):
    scripted(monkeypatch, [0.5, 0.9])
    train(smoke(tmp_path, "keep_best=true", "total_frames=2048"))
    assert load_checkpoint(tmp_path / "checkpoints" / "best.pt")["meta"]["best"]["frames"] == 2048
    # on to 4096: 0.6 and 0.8 are below the 0.9 best.pt holds, so best.pt stays the 2048-frame policy
    scripted(monkeypatch, [0.6, 0.8])
    train(smoke(tmp_path, "keep_best=true", "total_frames=4096", "resume=true"))
    best = load_checkpoint(tmp_path / "checkpoints" / "best.pt")["meta"]["best"]
    assert best["frames"] == 2048 and best["metric"] == pytest.approx(0.9)
    assert json.loads((tmp_path / "eval_best.json").read_text())["frames"] == 2048


def test_a_run_continued_from_before_its_best_picks_the_best_afresh(tmp_path, monkeypatch):
    """``checkpoint=frames_N.pt`` earlier than best.pt discards the history best.pt came from: its
    0.9 is not this run's, so a lower score becomes the best, and when the last policy is that best,
    eval_best.json reports it (with best.pt's 4096 frames taken for this run's, eval_best.json gave
    the new last policy's numbers under the discarded policy's name)."""
    scripted(monkeypatch, [0.1, 0.2, 0.3, 0.9])
    train(smoke(tmp_path, "keep_best=true"))
    assert load_checkpoint(tmp_path / "checkpoints" / "best.pt")["meta"]["best"]["frames"] == 4096
    scripted(monkeypatch, [0.4, 0.5])
    with pytest.warns(UserWarning, match=r"best\.pt is not taken as this run's best so far: it is from 4096 frames, "
                                         r"after the 2048 this run continues from"):
        train(smoke(tmp_path, "keep_best=true", f"checkpoint={tmp_path / 'checkpoints' / 'frames_000002048.pt'}"))
    best = load_checkpoint(tmp_path / "checkpoints" / "best.pt")["meta"]["best"]
    assert best["frames"] == 4096 and best["metric"] == pytest.approx(0.5)  # the new history's 4096
    held = json.loads((tmp_path / "eval_best.json").read_text())
    assert held["best"]["metric"] == pytest.approx(0.5)


def test_another_runs_best_pt_in_the_directory_is_never_this_runs(tmp_path, monkeypatch):
    """A new run in a directory that holds an earlier run's best.pt, ending with no best of its own
    (its one evaluation not finite), then resumed: the old file is never evaluated as this run's."""
    scripted(monkeypatch, [0.9, 0.9])
    train(smoke(tmp_path, "keep_best=true", "total_frames=2048"))
    (tmp_path / "eval_best.json").unlink()
    # the next run evaluates only every 8192 frames, so once, at its end, and that scores NaN: no best
    scripted(monkeypatch, [float("nan")])
    with pytest.warns(UserWarning, match="this run has no best policy to evaluate: no intermediate evaluation ran"):
        train(smoke(tmp_path, "keep_best=true", "total_frames=4096", "eval_every=8192", "seed=1"))
    assert not (tmp_path / "eval_best.json").exists()
    # resumed (at its last frame), the old best.pt is another run's: still not evaluated
    with pytest.warns(UserWarning, match="written by another run in this directory"):
        train(smoke(tmp_path, "keep_best=true", "total_frames=4096", "eval_every=8192", "seed=1", "resume=true"))
    assert not (tmp_path / "eval_best.json").exists()
    assert load_checkpoint(tmp_path / "checkpoints" / "best.pt")["meta"]["run_id"] != \
        load_checkpoint(tmp_path / "checkpoints" / "last.pt")["meta"]["run_id"]


def test_when_the_last_policy_is_the_best_its_evaluation_is_best_pts(tmp_path, monkeypatch):
    scripted(monkeypatch, [0.1, 0.2])
    played = []
    real = train_module.evaluate_policy
    monkeypatch.setattr(train_module, "evaluate_policy", lambda *a, **k: played.append(1) or real(*a, **k))
    train(smoke(tmp_path, "keep_best=true", "total_frames=2048"))
    last, best = (json.loads((tmp_path / name).read_text()) for name in ("eval.json", "eval_best.json"))
    assert best["frames"] == last["frames"] == 2048 and best["results"] == last["results"]
    assert played == []  # (the final evaluation is evaluate_run's: best.pt was not played again)


def test_keep_best_without_intermediate_evaluations_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"keep_best=true .*set eval_every=N"):
        run_settings(compose_cfg("debug=smoke", f"run_dir={tmp_path}", "keep_best=true"))
    run_settings(compose_cfg("debug=smoke", f"run_dir={tmp_path}", "keep_best=true", "eval_every=1024"))


def test_intermediate_evaluations_play_validation_episodes_not_the_final_ones(tmp_path, monkeypatch):
    seeds = []
    real = train_module.eval_env

    def spy(settings, train_env, *, seed=None, **kwargs):
        seeds.append(seed)
        return real(settings, train_env, seed=seed, **kwargs)

    monkeypatch.setattr(train_module, "eval_env", spy)
    monkeypatch.setattr(train_module, "evaluate_run", lambda *a, **k: _no_final(seeds, *a, **k))
    with pytest.raises(_Stop):
        train(smoke(tmp_path, "seed=3", "total_frames=2048"))
    # two intermediate evaluations at the validation seed, then the final one's at the run's seed
    # (eval_env adds EVAL_SEED_OFFSET to both)
    assert seeds == [3 + VALIDATION_SEED_OFFSET] * 2 + [3]


class _Stop(Exception):
    pass


def _no_final(seeds, settings, policy, train_env, *, seed, **kwargs):
    seeds.append(seed)
    raise _Stop


def test_evaluating_an_earlier_checkpoint_writes_beside_the_runs_evaluation(best_run):
    run_dir, _, _ = best_run
    held = (run_dir / "eval.json").read_text()
    checkpoint = run_dir / "checkpoints" / "frames_000001024.pt"
    evaluate_checkpoint(checkpoint, episodes=2)  # the same episode count: eval.json would have taken it
    assert (run_dir / "eval.json").read_text() == held
    own = json.loads((run_dir / "eval_frames_000001024.json").read_text())
    assert own["frames"] == 1024 and own["checkpoint"] == str(checkpoint)


def test_recipes_evaluate_takes_torch_threads_and_names_the_file_it_wrote(best_run, tmp_path):
    run_dir = tmp_path / "run"  # a copy: the evaluation below replaces eval_best.json, which other tests read
    shutil.copytree(best_run[0], run_dir)
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # (a test worker may already run on one)
    try:
        done = run_here("evaluate", f"checkpoint={run_dir / 'checkpoints' / 'best.pt'}", "episodes=2", "torch_threads=1")
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(threads)
    assert f"written {run_dir / 'eval_best.json'}" in done.stdout
    assert json.loads((run_dir / "eval_best.json").read_text())["frames"] == 2048


def test_a_zoo_export_takes_the_evaluation_of_the_checkpoint_it_exports(best_run, tmp_path):
    run_dir, _, _ = best_run
    assert zoo.evaluation_of_run(run_dir / "checkpoints" / "last.pt")["frames"] == 4096
    assert zoo.evaluation_of_run(run_dir / "checkpoints" / "best.pt")["frames"] == 2048
    with pytest.raises(UserError, match=r"no evaluation of .*frames_000003072\.pt \(3072 frames\).*recipes\.evaluate checkpoint="):
        zoo.evaluation_of_run(run_dir / "checkpoints" / "frames_000003072.pt")


def test_a_zoo_export_records_the_seed_its_episodes_were_played_on(best_run, tmp_path):
    """metrics.json's eval_seed is the evaluation's own: the run's final one (seed 0 +
    EVAL_SEED_OFFSET), or whatever seed recipes.evaluate was given; the command the refusal prints
    plays the run's final evaluation's episodes; an evaluation on another object only is refused
    with a message, not a KeyError."""
    run_dir = tmp_path / "run"
    shutil.copytree(best_run[0], run_dir)
    assert zoo.evaluation_of_run(run_dir / "checkpoints" / "last.pt")["eval_seed"] == EVAL_SEED_OFFSET
    frames = run_dir / "checkpoints" / "frames_000003072.pt"
    with pytest.raises(UserError, match=rf"recipes\.evaluate checkpoint={frames} episodes=1000 seed={EVAL_SEED_OFFSET} first"):
        zoo.evaluation_of_run(frames)
    evaluate_checkpoint(frames, episodes=2, seed=7)
    assert zoo.evaluation_of_run(frames)["eval_seed"] == 7
    other = run_dir / "checkpoints" / "frames_000001024.pt"
    (run_dir / "eval_frames_000001024.json").unlink(missing_ok=True)  # (another test may have evaluated it on egg)
    evaluate_checkpoint(other, episodes=2, object="pen")
    with pytest.raises(UserError, match=r"has no evaluation of .*frames_000001024\.pt on egg, the object it was trained on"):
        zoo.evaluation_of_run(other)
