"""torchhand.experiments.spin_axis: a rotate policy's turn rate and how far its turn axis is off the
task's, on hand-made trajectories and on the shipped rotate-cube as a user runs it."""

import json
import math

import pytest
import torch

from torchhand.envs import hand_model
from torchhand.experiments.spin_axis import goal_off_axis, main, turn_axis_stats
from torchhand.geometry import quat_from_axis_angle, quat_mul
from torchhand.tasks import RotateTask


def _trajectory(axis, rate, steps=60, dt=0.04):
    q = [torch.tensor([1.0, 0, 0, 0])]
    step = quat_from_axis_angle(axis, torch.tensor(rate * dt))
    for _ in range(steps):
        q.append(quat_mul(step, q[-1]))
    q = torch.stack(q)
    return q[:-1], q[1:]


@pytest.mark.parametrize("tilt_deg", [0.0, 3.0, 12.0])
@pytest.mark.parametrize("rate", [0.8, -0.5])
def test_a_turn_about_a_tilted_axis_reports_its_tilt_and_its_rate(tilt_deg, rate):
    t = math.radians(tilt_deg)
    axis = torch.tensor([math.sin(t) * 0.6, math.sin(t) * 0.8, math.cos(t)])
    out = turn_axis_stats(*_trajectory(axis, rate))
    assert float(out["axis_tilt"]) == pytest.approx(tilt_deg, abs=0.05)
    assert float(out["rate"]) == pytest.approx(rate * math.cos(t), abs=2e-3)  # the twist about z
    assert float(out["wobble"]) == pytest.approx(0.0, abs=0.1)  # one steady axis


def test_wobble_is_the_spread_of_the_step_axes_about_their_mean():
    """Half the steps about an axis 0.2 rad off z to one side, half to the other: the mean axis is
    z, each step 0.2 rad (11.46 degrees) from it."""
    qa, qa1 = _trajectory(torch.tensor([math.sin(0.2), 0.0, math.cos(0.2)]), 0.5, steps=1)
    qb, qb1 = _trajectory(torch.tensor([-math.sin(0.2), 0.0, math.cos(0.2)]), 0.5, steps=1)
    out = turn_axis_stats(torch.cat([qa, qb]), torch.cat([qa1, qb1]))
    assert float(out["axis_tilt"]) == pytest.approx(0.0, abs=0.05) and float(out["wobble"]) == pytest.approx(11.46, abs=0.05)


def test_goal_off_axis_is_rotates_off_axis_term_in_degrees():
    task = RotateTask(hand_model("cube"))
    g = torch.Generator().manual_seed(0)
    quat = torch.nn.functional.normalize(torch.randn(16, 4, generator=g), dim=-1)
    goal = torch.nn.functional.normalize(torch.randn(16, 4, generator=g), dim=-1)
    term = task.goal_terms(quat, quat, goal, dropped=torch.zeros(16, 1, dtype=torch.bool),
                           moved=torch.zeros(16, 1, dtype=torch.bool))["off_axis"].squeeze(-1)
    assert torch.allclose(goal_off_axis(quat, goal), torch.rad2deg(term), atol=1e-3)


def test_the_command_measures_the_shipped_rotate_policy(tmp_path, capsys):
    """What a user runs: the zoo's rotate-cube turns the cube one way (rate > 0.3 rad/s over 200
    steps; it turns at ~0.9) about an axis a few degrees off z; a lift policy is refused."""
    out = tmp_path / "axis.json"
    main(["--checkpoint", "zoo:rotate-cube", "--hands", "2", "--steps", "200", "--out", str(out)])
    result = json.loads(out.read_text())
    assert len(result["rate"]) == 2 and min(result["rate"]) > 0.3
    assert all(0 < t < 20 for t in result["axis_tilt_deg"])
    assert "| mean |" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="not trained on rotate"):
        main(["--checkpoint", "zoo:lift-egg", "--hands", "1", "--steps", "2", "--out", str(tmp_path / "x.json")])
