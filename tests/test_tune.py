"""recipes.tune: Optuna trials through train(cfg), pruning on eval/metric, a SQLite study that a
killed process resumes, and bad search spaces refused before the first trial."""

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from contextlib import closing

import optuna
import pytest
import yaml
from hydra import compose, initialize_config_dir
from optuna.trial import TrialState

from torchhand.experiments.tune import SearchSpaceError, _fail_orphans, open_storage, run_study, validate_space

from conftest import ROOT, run_here


def compose_tune(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=["tune=smoke", "run_dir=/tmp/unused", *overrides])


def trials(tune_dir, name="smoke"):
    storage = f"sqlite:///{tune_dir / name / 'study.db'}"
    return optuna.load_study(study_name=name, storage=storage).get_trials(deepcopy=False)


def trial_states_read_only(db):
    """The trials' states, read with plain sqlite3 in read-only mode: ``optuna.load_study`` would
    write (it creates the schema of a database it finds incomplete) into the database the study
    process is creating. Each is ``(state, pid_recorded)``: a running trial's process records its pid
    (the attribute by which a resumed study recognizes it as orphaned) just after creating it."""
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)) as con:
            return [(state, bool(pid)) for state, pid in con.execute(
                "SELECT t.state, EXISTS(SELECT 1 FROM trial_user_attributes a"
                " WHERE a.trial_id = t.trial_id AND a.key = 'pid') FROM trials t")]
    except sqlite3.Error:  # not there yet, or its schema not yet complete
        return []


def test_a_killed_study_resumes_to_its_trial_count_in_the_same_database(tmp_path):
    cmd = [sys.executable, "-m", "recipes.tune", "tune=smoke", f"tune_dir={tmp_path}", f"hydra.run.dir={tmp_path / 'h'}"]
    log = tmp_path / "first.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
    db = tmp_path / "smoke" / "study.db"
    deadline = time.time() + 600
    # kill during trial 1: trial 0 complete, trial 1 running with its pid recorded (killed in the
    # milliseconds before that record, a trial cannot be told from a live process's: CI once did so)
    while time.time() < deadline and proc.poll() is None:
        states = trial_states_read_only(db)
        if [s for s, _ in states].count("COMPLETE") == 1 and ("RUNNING", True) in states:
            break
        time.sleep(0.2)
    assert proc.poll() is None, f"the study ended before the kill:\n{log.read_text()[-3000:]}"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    out = run_here("tune", *cmd[3:])  # the resuming process need not be a fresh one
    assert "1 trial(s) of a killed process marked failed" in out.stdout
    states = [t.state for t in trials(tmp_path)]
    assert states.count(TrialState.COMPLETE) + states.count(TrialState.PRUNED) == 3
    assert states.count(TrialState.FAIL) == 1 and TrialState.RUNNING not in states  # the killed trial 1
    best = yaml.safe_load((tmp_path / "smoke" / "best.yaml").read_text())
    assert "algo" in best and set(best["algo"]) == {"optimizer", "epochs"}
    assert (tmp_path / "smoke" / "history.png").stat().st_size > 1000
    assert (tmp_path / "smoke" / "top_trials.md").read_text().count("\n| ") >= 2


def test_orphans_are_trials_of_dead_processes_or_never_claimed_and_live_ones_stay(tmp_path):
    """The resumed study fails a RUNNING trial whose recorded process is gone, and one that no process
    recorded itself on (killed between Optuna's creation of the trial and the record) once it is
    older than the grace; a live process's trial, and a fresh unclaimed one, stay RUNNING."""
    study = optuna.create_study(study_name="s", storage=open_storage(tmp_path / "study.db"))
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = socket.gethostname()
    for pid in (dead.pid, os.getpid()):
        trial = study.ask()
        trial.set_user_attr("host", host)
        trial.set_user_attr("pid", pid)
    study.ask()  # unclaimed, just created
    assert _fail_orphans(study) == 1  # the dead process's
    states = [t.state for t in study.get_trials()]
    assert states == [TrialState.FAIL, TrialState.RUNNING, TrialState.RUNNING]
    time.sleep(0.05)
    assert _fail_orphans(study, unclaimed_after_s=0.01) == 1  # now the unclaimed one is old enough
    assert [t.state for t in study.get_trials()] == [TrialState.FAIL, TrialState.RUNNING, TrialState.FAIL]


def test_workers_that_open_a_new_study_at_the_same_moment_all_join_it(tmp_path):
    """Optuna's schema creation races: of two processes opening a new SQLite study together, one
    failed in 8 of 20 tries before open_storage retried. The race is between database connections,
    so threads (each its own storage and connection) released together by a barrier reproduce it
    without the cost of 4 interpreters: without the retry every round here fails."""
    for round_ in range(3):
        db = tmp_path / f"r{round_}" / "study.db"
        db.parent.mkdir()
        barrier, errors = threading.Barrier(4), []

        def join(barrier=barrier, db=db, errors=errors):
            barrier.wait()
            try:
                optuna.create_study(study_name="s", storage=open_storage(db), load_if_exists=True)
            except Exception as e:  # reported below with its message
                errors.append(repr(e)[:300])

        workers = [threading.Thread(target=join) for _ in range(4)]
        for w in workers:
            w.start()
        for w in workers:
            w.join(timeout=120)
        assert not errors, errors
        assert len(optuna.get_all_study_summaries(f"sqlite:///{db}")) == 1


def test_pruned_trials_stop_early_and_count(tmp_path):
    """A threshold no trial can reach prunes every trial at its first intermediate evaluation
    (after 1024 of 2048 frames): each stops there, is recorded as pruned, and counts toward n_trials."""
    cfg = compose_tune(f"tune_dir={tmp_path}", "tune.n_trials=2", "tune.pruner.type=threshold", "+tune.pruner.lower=2.0")
    run_study(cfg)
    done = trials(tmp_path)
    assert [t.state for t in done] == [TrialState.PRUNED, TrialState.PRUNED]
    assert all(list(t.intermediate_values) == [1024] for t in done)
    for t in done:  # train(cfg) ended at the pruning point: its checkpoint never reached 2048 frames
        assert not (tmp_path / "smoke" / f"trial_{t.number:03d}" / "eval.json").exists()


def test_the_last_evaluation_of_a_trial_never_prunes_it(tmp_path):
    """The same threshold past its warm-up (1024 frames): the only evaluation it may prune at is the
    last one, at the end of the budget, where the trial's objective is already known. The trial
    finishes complete, with its objective, and both evaluations recorded."""
    cfg = compose_tune(f"tune_dir={tmp_path}", "tune.n_trials=1", "tune.pruner.type=threshold",
                       "+tune.pruner.lower=2.0", "tune.pruner.n_warmup_steps=1025")
    run_study(cfg)
    done = trials(tmp_path)
    assert [t.state for t in done] == [TrialState.COMPLETE]
    assert all(list(t.intermediate_values) == [1024, 2048] and t.value is not None for t in done)


@pytest.mark.parametrize("entry, message", [
    ({"algo.optimiser.lr": {"type": "float", "low": 1e-4, "high": 1e-3}}, "no key 'algo.optimiser.lr'"),
    ({"algo.epochs": {"type": "categorical", "choices": [2.5, 3]}}, r"2.5 cannot be a value of algo.epochs"),
    ({"algo.epochs": {"type": "int", "low": 1.5, "high": 4}}, "type int needs whole bounds"),
    ({"algo.optimizer.lr": {"type": "float", "low": 0.0, "high": 1e-3, "log": True}}, "log: true needs low > 0"),
    ({"algo.optimizer.lr": {"type": "float", "low": 1e-3, "high": 1e-4}}, "needs numbers low < high"),
    ({"env.obs_norm": {"type": "categorical", "choices": ["yes"]}}, "'yes' cannot be a value of env.obs_norm"),
    ({"synergy": {"type": "categorical", "choices": ["adhoc", "pca"]}}, r"\['pca'\] are not in the synergy group"),
    ({"synergy": {"type": "float", "low": 0, "high": 1}}, "is a config group"),
    ({"algo.hidden_sizes": {"type": "categorical", "choices": [64]}}, "64 cannot be a value of algo.hidden_sizes"),
])
def test_bad_search_spaces_name_the_entry(entry, message):
    from omegaconf import OmegaConf

    cfg = compose_tune()
    base = compose_tune()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        with pytest.raises(SearchSpaceError, match=message):
            validate_space(OmegaConf.create(entry), base)
    assert cfg.tune.space  # the shipped smoke space itself is valid:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        validate_space(cfg.tune.space, base)


def test_a_bad_space_fails_before_the_first_trial(tmp_path):
    out = run_here("tune", "tune=smoke", f"tune_dir={tmp_path}", f"hydra.run.dir={tmp_path / 'h'}",
                   "+tune.space.nope={type:int,low:1,high:2}", check=False)
    assert out.returncode == 2 and "tune.space['nope']: the training config has no key 'nope'" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "smoke" / "trial_000").exists()


@pytest.mark.parametrize("name", ["lift_cube", "explore_cube", "rotate_cube"])
def test_shipped_studies_are_valid(name):
    cfg = compose_tune(f"tune={name}")
    from torchhand.experiments.tune import trial_config

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        base = trial_config(cfg, [], ROOT / "unused")
        validate_space(cfg.tune.space, base)
    assert base.total_frames == cfg.tune.frames and base.eval_every == cfg.tune.eval_every


def test_a_small_one_parameter_study_and_training_with_its_best_trial(tmp_path):
    """docs/tuning.md's two recipes: a study shrunk to 2 trials that searches the learning rate
    only (``tune.n_trials``, ``~tune.space '+tune.space={...}'``), then ``recipes.train
    study=<dir>``, which trains with the best trial's overrides; the user's own overrides win."""
    from torchhand.experiments.tune import study_overrides

    run_here("tune", "tune=smoke", f"tune_dir={tmp_path}", f"hydra.run.dir={tmp_path / 'h'}", "tune.n_trials=2",
             "~tune.space", "+tune.space={algo.optimizer.lr: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}}")
    finished = [t for t in trials(tmp_path) if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]
    assert len(finished) == 2 and all(set(t.params) == {"algo.optimizer.lr"} for t in finished)
    best = study_overrides(tmp_path / "smoke")
    (lr,) = [float(o.split("=", 1)[1]) for o in best if o.startswith("algo.optimizer.lr=")]
    assert not any(o.startswith(("algo.epochs=", "synergy=")) for o in best)  # the rest of the space is gone

    out = run_here("train", f"hydra.run.dir={tmp_path / 'r'}", "seed=5", "algo.frames_per_batch=256",
                   f"study={tmp_path / 'smoke'}", "--cfg", "job")
    cfg = yaml.safe_load(out.stdout)
    assert cfg["algo"]["optimizer"]["lr"] == pytest.approx(lr)
    assert (cfg["task"]["name"], cfg["object"]["name"], cfg["seed"]) == ("lift", "egg", 5)
    assert cfg["algo"]["frames_per_batch"] == 256  # the study fixes 512: the command line wins

    missing = run_here("train", f"hydra.run.dir={tmp_path / 'r'}", f"study={tmp_path / 'nothing'}", check=False)
    assert missing.returncode == 2
    assert "study=" in missing.stderr and "best_overrides.txt" in missing.stderr
