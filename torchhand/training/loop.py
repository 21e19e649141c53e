"""The training loop itself: collect a batch, update, count frames, hand the step to the hooks.

Everything else a run does (scalars, logging, evaluation, checkpoints, the divergence guard, the
progress bar, recording, signals) is a hook (:mod:`torchhand.training.hooks`), in the order given.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from torchhand.training.hooks import Hook, Step


def run_loop(collector, agent, hooks: Sequence[Hook], *, frames: int, total: int, end: int | None = None,
             stop_requested: Callable[[], bool] = lambda: False,
             on_phase: Callable[[str], None] = lambda phase: None, stats: dict | None = None) -> int:
    """Train until the collector is exhausted; return the frame count reached.

    ``on_phase("collect" | "update")`` is called as the loop switches (the thread count of each);
    ``stop_requested()`` is read once per batch (a signal arrived) and marks the step for the hooks.
    ``total`` is the run's budget (the learning rate's annealing spans it); ``end``
    (``stop_frames``) is where the collector stops before it, which marks that step the last.
    Every hook is closed once, with the exception that ended the loop (or ``None``), which then
    propagates.
    """
    stats = {} if stats is None else stats
    error = None
    try:
        on_phase("collect")
        t0 = time.perf_counter()
        for index, batch in enumerate(collector):
            t1 = time.perf_counter()
            on_phase("update")
            frames += batch.numel()
            losses = agent.update(batch, progress=frames / total, frames=frames)
            t2 = time.perf_counter()
            collector.update_policy_weights_()
            step = Step(index=index, frames=frames, total=total, batch=batch, losses=losses, collect_s=t1 - t0,
                        update_s=t2 - t1, stats=stats, stop_requested=stop_requested(), end=end)
            for hook in hooks:
                hook.after_update(step)
            on_phase("collect")
            t0 = time.perf_counter()
    except BaseException as err:  # a divergence, a pruned trial, Ctrl-C: every hook closes what it opened
        error = err
        raise
    finally:
        on_phase("update")
        for hook in hooks:
            hook.close(error)
    return frames
