"""How a rotate policy turns the object: its turn rate about the task's axis, and how far the axis
it actually turns about is off that axis.

A hand that spins the object one way reaches every goal in turn only if it spins it about the
goal's axis: a goal is the orientation it was drawn from, turned about the world axis, so an
object turning about an axis ``beta`` off it is ~``2 * beta * sin(theta / 2)`` off the goal after a
turn of ``theta``, and beyond the tolerance (15 degrees) no yaw reaches the goal. These numbers say
which of the two a policy lacks: the rate, or the axis (docs/tasks.md, rotate).

    python -m torchhand.experiments.spin_axis --checkpoint zoo:rotate-cube [--hands 8 --steps 1000]

prints the figures per hand and writes ``spin_axis.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch

from torchhand import keys
from torchhand.geometry import AXES, quat_conj, quat_from_axis_angle, quat_mul, swing_angle, twist_angle  # noqa: F401  (quat_from_axis_angle: the doctest)


def turn_axis_stats(before: torch.Tensor, after: torch.Tensor, axis: str = "z", dt: float = 0.04) -> dict[str, torch.Tensor]:
    """Per trajectory, from orientations ``before`` and ``after`` each step [..., T, 4] (world frame):

    - ``rate``: the mean turn about ``axis`` (rad/s, signed: the twist of each step's rotation),
    - ``axis_tilt``: the angle (degrees) between ``axis`` and the mean axis of the steps' rotations
      (each step's rotation axis weighted by its angle, flipped to the turn's side),
    - ``wobble``: the median angle (degrees) between a step's axis and the mean one.

    Examples:
        >>> axis = torch.tensor([0.0, -math.sin(0.1), math.cos(0.1)])  # 0.1 rad (5.73 degrees) off z
        >>> steps = quat_from_axis_angle(axis, torch.full((50,), 0.02))
        >>> q = [torch.tensor([1.0, 0, 0, 0])]
        >>> for s in steps: q.append(quat_mul(s, q[-1]))
        >>> q = torch.stack(q)
        >>> out = turn_axis_stats(q[:-1], q[1:])
        >>> round(float(out["axis_tilt"]), 2), round(float(out["rate"]), 3)
        (5.73, 0.498)
    """
    step = quat_mul(after, quat_conj(before))
    step = step * torch.where(step[..., :1] < 0, -1.0, 1.0)  # w >= 0: the short way round
    vec = step[..., 1:]
    ref = torch.tensor(AXES[axis], dtype=vec.dtype, device=vec.device)
    side = torch.sign((vec * ref).sum(-1, keepdim=True).sum(-2, keepdim=True))  # the way the object turns overall
    side = torch.where(side == 0, torch.ones_like(side), side)
    mean_axis = torch.nn.functional.normalize((vec * side).sum(-2), dim=-1)
    tilt = torch.rad2deg(torch.acos((mean_axis * ref).sum(-1).abs().clamp(max=1.0)))
    per_step = torch.nn.functional.normalize(vec * side, dim=-1)
    wobble = torch.rad2deg(torch.acos((per_step * mean_axis.unsqueeze(-2)).sum(-1).clamp(-1.0, 1.0))).median(-1).values
    rate = twist_angle(step, axis).mean(-1) / dt
    return {"rate": rate, "axis_tilt": tilt, "wobble": wobble}


def goal_off_axis(quat: torch.Tensor, goal: torch.Tensor, axis: str = "z") -> torch.Tensor:
    """The angle (degrees) by which orientations ``quat`` are off their goals' axis [...]: the swing
    of the rotation still to do (rotate's ``off_axis`` term, in degrees)."""
    return torch.rad2deg(swing_angle(quat_mul(goal, quat_conj(quat)), axis))


def measure(checkpoint: str, *, hands: int = 8, steps: int = 1000, seed: int = 0) -> dict:
    """Roll ``checkpoint``'s deterministic policy for ``steps`` steps of ``hands`` hands of the task it
    was trained for (the thesis's evaluation env) and return the figures per hand."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from torchhand.tasks import RotateTask
    from torchhand.training import load_policy

    env, policy, _ = load_policy(checkpoint, num_envs=hands, seed=seed)
    task = next((t for t in env.transform if isinstance(t, RotateTask)), None)
    if task is None:
        raise SystemExit(f"{checkpoint} was not trained on rotate: no turn axis to measure")
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        td = env.rollout(steps, policy, break_when_any_done=False)
    before, after = td[keys.OBJECT_POSE][..., 3:], td["next", keys.OBJECT_POSE][..., 3:]
    stats = turn_axis_stats(before, after, task.axis, task.dt)
    off = goal_off_axis(after, td["next", keys.GOAL_QUAT], task.axis)
    goals = td["next", keys.N_GOALS][..., -1, 0].float()
    return {"checkpoint": str(checkpoint), "hands": hands, "steps": steps, "seed": seed, "axis": task.axis,
            "goals": goals.tolist(), "rate": stats["rate"].tolist(), "axis_tilt_deg": stats["axis_tilt"].tolist(),
            "wobble_deg": stats["wobble"].tolist(), "goal_off_axis_deg": off.mean(-1).tolist(),
            "share_off_tolerance": (off > math.degrees(task.tolerance)).float().mean(-1).tolist()}


def format_table(result: dict) -> str:
    rows = ["| hand | goals | rate (rad/s) | axis off the task's (deg) | wobble (deg) | off the goal's axis (deg) | share beyond tolerance |",
            "|---|---|---|---|---|---|---|"]
    cols = ("goals", "rate", "axis_tilt_deg", "wobble_deg", "goal_off_axis_deg", "share_off_tolerance")
    for i, values in enumerate(zip(*(result[c] for c in cols))):
        rows.append(f"| {i} | " + " | ".join(f"{v:.3g}" for v in values) + " |")
    means = [sum(result[c]) / len(result[c]) for c in cols]
    rows.append("| mean | " + " | ".join(f"{v:.3g}" for v in means) + " |")
    return "\n".join(rows)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoint", required=True, help="a rotate checkpoint: a path or zoo:<name>")
    parser.add_argument("--hands", type=int, default=8)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="spin_axis.json")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    result = measure(args.checkpoint, hands=args.hands, steps=args.steps, seed=args.seed)
    print(format_table(result))
    from torchhand.atomic import write_json_atomic

    write_json_atomic(Path(args.out), result)
    print(f"\nwritten {args.out}")


if __name__ == "__main__":
    main()
