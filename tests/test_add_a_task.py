"""Adding a task is one module: a ``Task`` subclass registered with ``register_task`` trains with
``recipes.train`` (no config file: the task group's node and the recipe entries are generated from
the class), and the thesis's tasks' config files agree with what their classes declare."""

import inspect

import pytest
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from torchhand import keys
from torchhand.conf import register_task_configs, task_config
from torchhand.tasks import TASKS, Task, register_task

from conftest import ALL_TASKS, ROOT, run_here


class HoldTask(Task):
    """A toy task: 1 per step while the object is on the hand; the metric is the episode's length."""

    name = "hold_toy"
    description = "keep the object on the hand as long as possible"
    metric_key = keys.STEP_COUNT
    metric_name = "episode length (steps)"
    default_weights = {"alive": 1.0, "drop": -10.0}
    env_defaults = {"randomize_orientation": False, "max_steps": 50}
    total_frames = 8192

    def _terms(self, tensordict, next_tensordict, dropped):
        return {"alive": (~dropped).float(), "drop": dropped.float()}

    def metric_spec(self, shape, device):
        return None  # StepCounter's step_count is in the spec already


@pytest.fixture
def hold_task():
    register_task(HoldTask)
    try:
        yield HoldTask
    finally:  # the registry and Hydra's store are process-wide: leave them as the other tests expect
        TASKS.pop(HoldTask.name, None)
        store = ConfigStore.instance().repo
        for group in ("task", "task_defaults", "algo", "synergy", "env"):
            for name in (f"{HoldTask.name}.yaml", f"recipe_{HoldTask.name}.yaml"):
                store.get(group, {}).pop(name, None)


def test_a_registered_task_trains_with_recipes_train_and_no_config_file(hold_task, tmp_path):
    assert not (ROOT / "conf" / "task" / f"{hold_task.name}.yaml").exists()
    done = run_here("train", f"task={hold_task.name}", "debug=smoke", "total_frames=2048", "eval_episodes=2",
                    "logger=none", f"hydra.run.dir={tmp_path}")
    assert (tmp_path / "checkpoints" / "last.pt").is_file()
    assert "episode length (steps)" in done.stdout  # the report names the task's own metric
    cfg = OmegaConf.load(tmp_path / ".hydra" / "config.yaml")
    assert cfg.task.name == hold_task.name and cfg.algo.name == "ppo" and cfg.synergy.name == "adhoc"
    assert cfg.task.options.weights.alive == 1.0 and cfg.task.options.max_steps == 100  # debug=smoke's 100 steps


def test_a_registered_task_takes_overrides_and_rejects_typos(hold_task, tmp_path):
    done = run_here("train", f"task={hold_task.name}", "task.options.weights.alive=2.0", f"hydra.run.dir={tmp_path}",
                    "--cfg", "job")
    assert "alive: 2.0" in done.stdout
    bad = run_here("train", "task=hold_tyo", f"hydra.run.dir={tmp_path}", "--cfg", "job", check=False)
    assert bad.returncode == 2 and f"did you mean {hold_task.name}?" in bad.stderr


def test_register_task_refuses_what_is_not_a_task():
    with pytest.raises(TypeError, match="subclass of torchhand.tasks.Task"):
        register_task(dict)

    class Nameless(HoldTask):
        name = "not an identifier"

    with pytest.raises(ValueError, match="give the task a name"):
        register_task(Nameless)

    class Clash(HoldTask):
        name = "lift"

    with pytest.raises(ValueError, match="registered already"):
        register_task(Clash)


def _leaves(node: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in node.items():
        out.update(_leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


@pytest.mark.parametrize("task", ALL_TASKS)
def test_a_thesis_task_config_file_sets_only_what_differs_from_its_class(task):
    """conf/task/<task>.yaml starts from the class's node (``task_defaults/<task>``) and sets
    only what differs from it, so the two cannot drift; what Hydra composes for ``task=<task>`` is
    the class's node with the file's changes, every option the class has among them."""
    from hydra import compose, initialize_config_dir

    written = OmegaConf.to_container(OmegaConf.load(ROOT / "conf" / "task" / f"{task}.yaml"))
    assert written.pop("defaults") == [f"/task_defaults/{task}@_here_", "_self_"]
    generated = task_config(TASKS[task])
    class_values = _leaves(generated)
    repeated = {k: v for k, v in _leaves(written).items() if class_values.get(k, object()) == v}
    assert not repeated, f"conf/task/{task}.yaml repeats the class's values {repeated}: drop them"
    with initialize_config_dir(str(ROOT / "conf"), version_base=None):
        composed = OmegaConf.to_container(compose("config", overrides=[f"task={task}"]).task)
    assert composed == OmegaConf.to_container(OmegaConf.merge(generated, written))


def test_the_generated_nodes_are_what_files_would_hold():
    added = register_task_configs()
    assert added == [] or all(not (ROOT / "conf" / f"{a}.yaml").exists() for a in added)
    assert inspect.signature(register_task_configs).return_annotation in ("list[str]", list[str])
    assert task_config(TASKS["rotate"])["options"]["tolerance"] == pytest.approx(torch.pi / 12)
