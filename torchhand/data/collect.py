"""Record transitions while a policy acts on an env: :func:`collect`.

``recipes.collect`` (:func:`torchhand.training.collect.collect_from_cfg`, the application layer)
builds the env and loads the policy; training records its own experience with ``collect=true``.
"""

from __future__ import annotations

from collections.abc import Callable

from torchrl.collectors import Collector
from tqdm import tqdm

from torchhand.data.transitions import TransitionWriter, transitions_from_batch
from torchhand.envs.constants import OBJECTS, check_choice
from torchhand.transforms import state_layout_of


def collect(env, policy, writer: TransitionWriter, *, frames: int, object: str, task: str,
            frames_per_batch: int = 4096, progress: bool = False, should_stop: Callable[[], bool] | None = None) -> int:
    """Step ``env`` under ``policy`` (``None``: uniformly random actions) for ``frames`` steps and
    append every transition to ``writer``; returns the number written. ``should_stop``: asked after
    each batch; true ends the recording there (a Ctrl-C: the batches so far are kept).

    Examples:
        >>> import tempfile
        >>> from torchhand import make_env
        >>> env = make_env("explore", "cube", seed=0, num_envs=4)
        >>> with tempfile.TemporaryDirectory() as tmp:
        ...     with TransitionWriter(tmp, state_layout_of(env), tasks=["explore"], chunk_size=64) as w:
        ...         collect(env, None, w, frames=128, object="cube", task="explore", frames_per_batch=64)
        ...         w.meta["num_chunks"]
        128
        2
    """
    check_choice("object", object, OBJECTS)
    layout = state_layout_of(env)
    task_id = writer.task_id(task)
    n_envs = max(1, env.batch_size.numel())
    # Whole steps of the batch of hands, no more than asked for; the last batch is cut to size.
    frames_per_batch = max(n_envs, min(frames_per_batch, -(-frames // n_envs) * n_envs) // n_envs * n_envs)
    total = -(-frames // frames_per_batch) * frames_per_batch
    collector = Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=total,
                          auto_register_policy_transforms=False)  # the policy needs no env transform
    written = 0
    with tqdm(total=frames, unit="frame", desc=f"collect {task}/{object}", disable=not progress) as bar:
        for batch in collector:
            rows = transitions_from_batch(batch, layout, object=object, task_id=task_id)[: frames - written]
            writer.add(rows)
            written += rows.shape[0]
            bar.update(rows.shape[0])
            if should_stop is not None and should_stop():
                break
    collector.shutdown()
    return written
