"""The README's two commands: CI runs the test command verbatim, and the commands stay runnable."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def readme_commands():
    text = (ROOT / "README.md").read_text()
    first_screen = text.split("---")[0]
    return re.findall(r"```bash\n(.+?)\n```", first_screen)


def test_readme_has_exactly_two_commands_and_ci_runs_the_test_one():
    commands = readme_commands()
    assert len(commands) == 2, commands
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1] in ci.splitlines(), "CI must run the README's test command verbatim"
    assert "pytest" in commands[1]


def test_main_job_runs(tmp_path):
    main_job = readme_commands()[0].split("&& ")[-1]
    assert main_job.startswith("python -m recipes.")
    args = main_job.split()[1:] + ["debug=smoke", "total_frames=1024", "eval_episodes=1", f"hydra.run.dir={tmp_path}"]
    out = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "checkpoints" / "last.pt").is_file() and (tmp_path / "eval.json").is_file()


def test_demo_rejects_unknown_options():
    out = subprocess.run([sys.executable, "-m", "recipes.demo", "colour=red"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "unknown option(s) ['colour']" in out.stderr


def readme_python_blocks():
    return re.findall(r"```python\n(.+?)\n```", (ROOT / "README.md").read_text(), flags=re.S)


@pytest.mark.parametrize("snippet", range(len(readme_python_blocks())))
def test_readme_python_examples_run(snippet):
    code = readme_python_blocks()[snippet]
    exec(compile(code, f"README.md python block {snippet}", "exec"), {})


def test_demo_reduces_each_task_metric_as_the_task_says():
    """recipes.demo's summary is the task's own episode metric (lift: the share of steps off the
    palm, a mean; explore: the count at the episode's end), replayed here with the same seed. The
    lift episode (the pen, seed 3) is one whose mean and last step differ, so the two reductions
    cannot be confused."""
    import torch

    from recipes.demo import main
    from torchhand import make_env
    from torchhand.tasks import TASKS

    for task, obj in (("lift", "pen"), ("explore", "cube")):
        summary = main([f"task={task}", f"object={obj}", "episodes=1", "seed=3"])
        torch.manual_seed(3)
        td = make_env(task, obj, synergy="adhoc", seed=3).rollout(10_000)
        values = td["next", TASKS[task].metric_key]
        expected = TASKS[task].episode_metric(values).item()
        if task == "lift":
            assert expected != values[-1].float().item(), "this seed's episode no longer tells mean from last: pick another"
        assert summary[f"{TASKS[task].metric_key}_mean"] == pytest.approx(expected), task
