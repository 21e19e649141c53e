"""TaskSchedule: task settings ramped over the training frames (a penalty ramped in, a goal curriculum)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from torchhand.errors import UserError
from torchhand.tasks.base import task_of
from torchhand.training.hooks.base import Hook, Step


@dataclass(frozen=True)
class Ramp:
    """A value that goes linearly from ``start`` (at frame ``begin``) to ``end`` (at frame ``frames``)
    and stays there.

    Examples:
        >>> ramp = Ramp(start=0.0, end=-0.1, frames=1000)
        >>> ramp(0), ramp(500), ramp(5000)
        (0.0, -0.05, -0.1)
        >>> Ramp(start=1.0, end=3.0, frames=200, begin=100)(150)
        2.0
    """

    start: float
    end: float
    frames: int
    begin: int = 0

    def __post_init__(self):
        if not 0 <= self.begin < self.frames:
            raise ValueError(f"a ramp needs 0 <= begin < frames (got begin={self.begin}, frames={self.frames})")

    def __call__(self, frames: int) -> float:
        share = min(max((frames - self.begin) / (self.frames - self.begin), 0.0), 1.0)
        return float(self.start + (self.end - self.start) * share)


def parse_schedule(schedule: Mapping | None) -> dict[str, Ramp]:
    """``{name: {start, end, frames[, begin]}}`` (the ``task.train_options.schedule`` config) as ramps.

    Examples:
        >>> parse_schedule({"weights.tilt": {"start": 0, "end": -0.1, "frames": 400000}})["weights.tilt"].end
        -0.1
        >>> parse_schedule({"max_turn": {"start": 1.0}})
        Traceback (most recent call last):
        ...
        torchhand.errors.UserError: task.train_options.schedule.max_turn={'start': 1.0}: give start, end and frames (the frame at which end is reached), and optionally begin (default 0), e.g. {start: 1.05, end: 3.1416, frames: 800000}
    """
    ramps = {}
    for name, spec in (schedule or {}).items():
        where = f"task.train_options.schedule.{name}={dict(spec) if isinstance(spec, Mapping) else spec!r}"
        usage = ("give start, end and frames (the frame at which end is reached), and optionally begin (default 0), "
                 "e.g. {start: 1.05, end: 3.1416, frames: 800000}")
        if not isinstance(spec, Mapping) or not {"start", "end", "frames"} <= set(spec) or set(spec) - {"start", "end", "frames", "begin"}:
            raise UserError(f"{where}: {usage}")
        try:
            ramps[str(name)] = Ramp(float(spec["start"]), float(spec["end"]), int(spec["frames"]), int(spec.get("begin", 0)))
        except (TypeError, ValueError) as e:
            raise UserError(f"{where}: {e}; {usage}") from None
    return ramps


class TaskSchedule(Hook):
    """Set the training env's task values from their ramps at the frames trained so far: once when
    built (a resumed run continues where its schedule was) and after every update. The values are
    a function of the frame count alone, so nothing needs saving for a resume. Each value is
    logged as ``schedule/<name>``.

    The task must live in this process (the in-process collector): worker processes build their
    own envs, which a hook here cannot reach.

    Examples:
        >>> from torchhand import make_env
        >>> env = make_env("rotate", "cube")
        >>> hook = TaskSchedule(env, {"max_turn": Ramp(1.0, 3.0, frames=100)}, frames=50)
        >>> task_of(env).max_turn
        2.0
    """

    def __init__(self, env, ramps: Mapping[str, Ramp], *, frames: int = 0):
        self.task = task_of(env)
        self.ramps = dict(ramps)
        for name, ramp in self.ramps.items():
            for at in (ramp.begin, ramp.frames):  # both ends in range, before any frame is spent
                try:
                    self.task.set_scheduled(name, ramp(at))
                except ValueError as e:
                    raise UserError(f"task.train_options.schedule.{name}: {e}") from None
        self.values = self.apply(frames)

    def apply(self, frames: int) -> dict[str, float]:
        values = {name: ramp(frames) for name, ramp in self.ramps.items()}
        for name, value in values.items():
            self.task.set_scheduled(name, value)
        return values

    def after_update(self, step: Step) -> None:
        self.values = self.apply(step.frames)
        step.stats.update({f"schedule/{name}": value for name, value in self.values.items()})
