"""An installed torchhand runs its jobs from any directory: the wheel ships the configs and the
``torchhand-*`` commands, and a new virtual environment with only that wheel (its dependencies
borrowed from this one) trains from an empty directory."""

import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

from conftest import ROOT

COMMANDS = ["torchhand-train", "torchhand-evaluate", "torchhand-render", "torchhand-experiment", "torchhand-tune",
            "torchhand-collect", "torchhand-train-fm"]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    root = tmp_path_factory.mktemp("install")
    wheels = root / "wheels"
    import importlib.util

    # build with this environment's setuptools where it has one (no download); else pip's isolated build
    isolation = [] if importlib.util.find_spec("setuptools") is None else ["--no-build-isolation"]
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", *isolation, "-q", "-w", str(wheels), str(ROOT)],
                   check=True, capture_output=True, text=True, timeout=600)
    (wheel,) = wheels.glob("torchhand-*.whl")
    env_dir = root / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    new_site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                   check=True, capture_output=True, text=True).stdout.strip())
    # The dependencies (torch, mujoco, ...) come from this environment: a plain path line, so that
    # its .pth files (this clone's editable torchhand among them) are not run in the new one.
    (new_site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q", str(wheel)],
                   check=True, capture_output=True, text=True, timeout=600)
    return env_dir, wheel


def test_the_wheel_ships_configs_models_and_commands(installed):
    import zipfile

    _, wheel = installed
    names = zipfile.ZipFile(wheel).namelist()
    for expected in ("torchhand/conf/config.yaml", "torchhand/conf/algo/ppo_tuned.yaml", "torchhand/conf/task/lift.yaml",
                     "torchhand/conf/experiment/exp2_cube.yaml", "torchhand/conf/evaluate/evaluate.yaml",
                     "torchhand/models/zoo/lift-cube.pt", "torchhand/synergies/contactpose_shadow_eigengrasps.json"):
        assert expected in names, expected
    assert not any(n.startswith("recipes/") for n in names)  # no top-level "recipes" package in site-packages
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    scripts = zipfile.ZipFile(wheel).read(entry).decode()
    assert all(f"{c} = torchhand.cli:" in scripts for c in COMMANDS)


def test_installed_train_runs_from_an_empty_directory(installed, tmp_path):
    env_dir, _ = installed
    work = tmp_path / "empty"
    work.mkdir()
    where = subprocess.run([str(env_dir / "bin" / "python"), "-c", "import torchhand; print(torchhand.__file__)"],
                           cwd=work, capture_output=True, text=True, check=True).stdout
    assert str(env_dir) in where  # the wheel's torchhand, not this clone's
    out = subprocess.run([str(env_dir / "bin" / "torchhand-train"), "debug=smoke", "task=lift", "object=egg",
                          "eval_episodes=1", "torch_threads=1", "hydra.run.dir=run"],
                         cwd=work, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert (work / "run" / "checkpoints" / "last.pt").is_file() and (work / "run" / "eval.json").is_file()
    assert "share of steps off the palm" in out.stdout
    assert "config_name: train\n" in (work / "run" / ".hydra" / "hydra.yaml").read_text()  # conf/train.yaml, as recipes.train
    assert sorted(p.name for p in work.iterdir()) == ["run"]  # nothing else written into the working directory
    bad = subprocess.run([str(env_dir / "bin" / "torchhand-train"), "env.num_envs=0"], cwd=work, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "env.num_envs=0: an integer >= 1" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize("command", COMMANDS[1:])
def test_every_installed_command_finds_its_configs(installed, command, tmp_path):
    env_dir, _ = installed
    out = subprocess.run([str(env_dir / "bin" / command), "--cfg", "job"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    key = {"torchhand-evaluate": "episodes:", "torchhand-render": "episodes:", "torchhand-collect": "chunk_size:",
           "torchhand-train-fm": "latent_dim:"}.get(command, "total_frames:")
    assert key in out.stdout
