"""The training loop and its hooks, each alone on hand-made steps (no env, no training)."""

import signal

import pytest
import torch
from tensordict import TensorDict

from torchhand import keys
from torchhand.training.hooks import (
    BatchStats,
    DivergenceGuard,
    Hook,
    IntermediateEval,
    PeriodicCheckpoint,
    ScalarLogger,
    Step,
    StopOnSignal,
)
from torchhand.training.interrupt import Interrupted
from torchhand.training.loop import run_loop


def _batch(n=4, done=(False, True, False, True), off_palm=(1.0, 0.0, 1.0, 1.0)):
    nxt = TensorDict({
        keys.REWARD: torch.ones(n, 1), keys.DONE: torch.tensor(done).unsqueeze(-1),
        keys.EPISODE_REWARD: torch.arange(n, dtype=torch.float32).unsqueeze(-1),
        keys.STEP_COUNT: torch.tensor([[10], [20], [30], [40]]), keys.OFF_PALM: torch.tensor(off_palm).unsqueeze(-1),
        keys.N_GOALS: torch.tensor([[0], [2], [0], [4]]), keys.SIM_RESET: torch.tensor([[True], [False], [False], [True]]),
        keys.REWARD_TERMS: TensorDict({"palm": torch.full((n, 1), 0.5)}, [n]),
    }, [n])
    return TensorDict({"next": nxt, keys.ACTION: torch.zeros(n, 7)}, [n])


def _step(frames, total=100, stop=False, index=0, losses=None):
    return Step(index=index, frames=frames, total=total, batch=_batch(), losses=dict(losses or {}), collect_s=0.1,
                update_s=0.1, stop_requested=stop)


def test_batch_stats_reduce_the_metric_as_the_task_says_and_count_restarts():
    lift, rotate = BatchStats("lift"), BatchStats("rotate")
    s = _step(4, losses={"health/grad_norm": 3.0, "objective": 1.0})
    lift.after_update(s)
    assert s.stats["train/off_palm"] == pytest.approx(0.75)  # a share: every step counts
    assert s.stats["train/episode_reward"] == pytest.approx(2.0) and s.stats["train/episode_length"] == 30
    assert s.stats["train/grad_norm"] == 3.0 and "health/grad_norm" not in s.losses and s.losses == {"objective": 1.0}
    assert s.stats["reward/palm"] == pytest.approx(0.5) and s.stats["perf/sim_resets"] == 2
    lift.after_update(_step(8))
    r = _step(4)
    rotate.after_update(r)
    assert r.stats["train/n_goals"] == pytest.approx(3.0)  # at the episodes' ends only (2 and 4)
    assert lift.sim_resets == 4  # across the run


def test_checkpoints_every_n_frames_at_the_end_and_at_a_stop_keeping_the_last_good_one():
    saved = []

    def save(frames):
        saved.append(frames)
        return None if frames == 75 else f"ckpt{frames}"  # a non-finite one at 75 is refused

    hook = PeriodicCheckpoint(save, 25, frames=0)
    for frames in (10, 20, 30, 40, 50, 60, 70):
        hook.after_update(_step(frames))
    assert saved == [30, 50] and hook.last_good == "ckpt50"
    hook.after_update(_step(75))
    assert saved == [30, 50, 75] and hook.last_good == "ckpt50"  # the refused one leaves the last good
    hook.after_update(_step(78, stop=True))
    hook.after_update(_step(100))
    assert saved == [30, 50, 75, 78, 100] and hook.last_good == "ckpt100"


def test_a_resumed_run_checkpoints_on_the_multiples_an_uninterrupted_one_does():
    """Resumed at 327,680 frames (a stop between two checkpoints), 4096-frame batches, every
    53,248: the periodic checkpoints fall on the multiples of 53,248, as an uninterrupted run's
    (the rotate recipe's second stage starts from frames_001597440.pt)."""
    saved = []
    hook = PeriodicCheckpoint(lambda f: saved.append(f) or f"ckpt{f}", 53_248, frames=327_680)
    for frames in range(327_680 + 4096, 1_700_000, 4096):
        hook.after_update(_step(frames, total=2_002_944))
    assert 1_597_440 in saved and all(f % 53_248 == 0 for f in saved), saved[:3]


def test_intermediate_evaluation_on_its_schedule_logged_at_its_frames_and_reported():
    logged, reported, calls = [], [], iter([0.1, 0.2, 0.3])
    hook = IntermediateEval(lambda: next(calls), 30, frames=0, log_scalars=lambda d, f: logged.append((f, d)),
                            on_eval=lambda f, m: reported.append((f, m)))
    for frames in (10, 20, 30, 40, 70, 100):
        hook.after_update(_step(frames))
    assert reported == [(30, 0.1), (70, 0.2), (100, 0.3)] and logged[1] == (70, {"eval/metric": 0.2})


def test_scalars_every_log_every_batches_with_losses_and_timings():
    class Logger:
        def __init__(self):
            self.rows, self.closed = [], False

        def scalars(self, d, f):
            self.rows.append((f, d))

        def close(self):
            self.closed = True

    logger = Logger()
    hook = ScalarLogger(logger, log_every=2)
    for i in range(5):
        hook.after_update(_step(4 * (i + 1), index=i, losses={"objective": float(i)}))
    assert [f for f, _ in logger.rows] == [4, 12, 20]
    assert logger.rows[1][1]["loss/objective"] == 2.0 and logger.rows[1][1]["perf/fps"] == pytest.approx(20.0)
    hook.close(None)
    assert not logger.closed  # on success the run writes its final evaluation first
    hook.close(RuntimeError("boom"))
    assert logger.closed


def test_a_signal_stops_after_the_checkpoint_and_says_so():
    class Stop:
        signum = signal.SIGTERM

    checkpoints = PeriodicCheckpoint(lambda f: f"ckpt{f}", 1000, frames=0)
    said = []
    hook = StopOnSignal(Stop(), checkpoints, said.append)
    hook.after_update(_step(10))  # no signal: nothing
    step = _step(20, stop=True)
    checkpoints.after_update(step)
    with pytest.raises(Interrupted) as exc:
        hook.after_update(step)
    assert exc.value.code == 128 + signal.SIGTERM and "SIGTERM: stopped at 20 of 100 frames, checkpoint ckpt20" in said[0]
    hook.after_update(_step(100, stop=True))  # the last batch: the run ends normally


def test_the_divergence_guard_names_the_last_good_checkpoint():
    seen = []

    class Guard:
        def check(self, max_skipped, last_good):
            seen.append((max_skipped, last_good))

    checkpoints = PeriodicCheckpoint(lambda f: f"ckpt{f}", 10, frames=0)
    guard = DivergenceGuard(Guard(), 50, checkpoints)
    for frames in (5, 10, 15):
        checkpoints.after_update(_step(frames))
        guard.after_update(_step(frames))
    assert seen == [(50, None), (50, "ckpt10"), (50, "ckpt10")]


class _Record(Hook):
    def __init__(self, name, log, fail_at=None):
        self.name, self.log, self.fail_at = name, log, fail_at

    def after_update(self, step):
        self.log.append((self.name, step.frames))
        if step.frames == self.fail_at:
            raise RuntimeError("diverged")

    def close(self, error):
        self.log.append((self.name, "closed", type(error).__name__ if error else None))


class _Agent:
    def __init__(self):
        self.progress = []

    def update(self, batch, *, progress, frames):
        self.progress.append(progress)
        return {}


class _Collector(list):
    def update_policy_weights_(self):
        pass


def test_the_loop_counts_frames_calls_hooks_in_order_and_closes_them_all():
    log, agent, phases = [], _Agent(), []
    frames = run_loop(_Collector([_batch(), _batch()]), agent, [_Record("a", log), _Record("b", log)], frames=8, total=16,
                      on_phase=phases.append)
    assert frames == 16 and agent.progress == [0.75, 1.0]
    assert log == [("a", 12), ("b", 12), ("a", 16), ("b", 16), ("a", "closed", None), ("b", "closed", None)]
    assert phases[:2] == ["collect", "update"] and phases[-1] == "update"


def test_an_error_in_a_hook_ends_the_loop_and_every_hook_is_closed_with_it():
    log = []
    with pytest.raises(RuntimeError, match="diverged"):
        run_loop(_Collector([_batch()] * 3), _Agent(), [_Record("a", log, fail_at=8), _Record("b", log)], frames=0, total=12)
    assert ("b", 8) not in log and ("a", "closed", "RuntimeError") in log and ("b", "closed", "RuntimeError") in log
