"""The layering (docs/architecture.md): the core never imports the application layer, ``envs``
knows nothing of tasks and transforms, nothing imports the training loop back. The contracts are
pyproject's ``[tool.importlinter]`` section; CI runs ``lint-imports`` before the tests, and so does
this test, so a local run catches an import that breaks them (function-level imports included)."""

import ast
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ("keys", "geometry", "errors", "atomic", "gl", "checkpoint_io", "envs", "tasks", "transforms", "synergies",
        "models", "objectives", "data", "make", "testing")
APPLICATION = ("training", "experiments", "zoo", "render", "cli", "provenance", "_compat", "conf")


def _lint(*args, cwd=ROOT):
    exe = shutil.which("lint-imports")
    if exe is None:
        pytest.fail("lint-imports is missing: pip install -e '.[test]' installs import-linter")
    return subprocess.run([exe, *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_the_import_contracts_hold():
    out = _lint()
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert "0 broken" in out.stdout


def test_the_contracts_cover_every_module_of_the_package():
    """A new top-level module or package must be placed in one layer, or the contracts miss it."""
    names = {p.stem for p in (ROOT / "torchhand").glob("*.py") if p.stem != "__init__"}
    names |= {p.name for p in (ROOT / "torchhand").iterdir() if (p / "__init__.py").is_file()}
    assert sorted(names - set(CORE) - set(APPLICATION)) == []
    text = (ROOT / "pyproject.toml").read_text()
    for name in (*CORE, *APPLICATION):
        assert f'"torchhand.{name}"' in text, f"torchhand.{name} is in no import-linter contract"


def test_no_core_module_imports_the_application_layer_even_inside_a_function():
    """What the contract checks, read from the source with ``ast`` (independent of import-linter)."""
    found = []
    for name in CORE:
        path = ROOT / "torchhand" / name
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path.with_suffix(".py")]
        for file in files:
            for node in ast.walk(ast.parse(file.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module:
                    targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
                elif isinstance(node, ast.Import):
                    targets = [a.name for a in node.names]
                else:
                    continue
                if any(t.split(".")[:2] in (["torchhand", app] for app in APPLICATION) for t in targets) or (
                        isinstance(node, ast.ImportFrom) and node.module == "torchhand"
                        and any(a.name in APPLICATION for a in node.names)):
                    found.append(f"{file.relative_to(ROOT)}:{node.lineno}")
    assert found == []


def test_a_planted_upward_import_breaks_the_contract(tmp_path):
    """The linter sees function-level imports: a copy of the package with one planted into a task fails."""
    shutil.copytree(ROOT / "torchhand", tmp_path / "torchhand", ignore=shutil.ignore_patterns("*.pt", "__pycache__", "zoo"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with open(tmp_path / "torchhand" / "tasks" / "lift.py", "a") as f:
        f.write("\n\ndef _planted():\n    from torchhand.training.policy import load_policy\n\n    return load_policy\n")
    out = _lint(cwd=tmp_path)
    assert out.returncode != 0 and "BROKEN" in out.stdout
    assert "torchhand.tasks.lift -> torchhand.training.policy" in out.stdout


def test_importing_the_core_loads_no_application_module():
    """``import torchhand.geometry`` runs the package's ``__init__`` first: in a fresh interpreter,
    neither it nor ``import torchhand`` loads the training layer, Hydra or OmegaConf; the
    application names the package offers (``torchhand.load_policy``) load when first used."""
    import sys

    code = ("import sys, {mod}; app = {app!r}; "
            "print(sorted({{m for m in sys.modules if m.split('.')[0] in ('hydra', 'omegaconf') "
            "or m.split('.')[:2] in [['torchhand', a] for a in app]}}))")
    app = tuple(a for a in APPLICATION if a != "_compat")  # the package's own shim for moved names, which it runs
    # one interpreter imports them in turn (each ~10 s of torch and mujoco in a fresh one) and
    # reports after each: the first that loads an application module is named
    mods = ("torchhand.geometry", "torchhand", "torchhand.tasks", "torchhand.transforms")
    out = subprocess.run([sys.executable, "-c", "; ".join(code.format(mod=mod, app=app) for mod in mods)], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    loaded = out.stdout.strip().splitlines()[-len(mods):]
    for mod, line in zip(mods, loaded):
        assert line == "[]", f"import {mod} loads {line}"
    import torchhand
    from torchhand.training.policy import LoadedPolicy, load

    assert torchhand.load_policy is load and torchhand.LoadedPolicy is LoadedPolicy
    assert {"load_policy", "LoadedPolicy"} <= set(dir(torchhand))
    with pytest.raises(AttributeError, match="no attribute 'nothing_here'"):
        torchhand.nothing_here


def test_names_that_moved_still_work_with_a_warning(monkeypatch):
    import torchhand
    import torchhand.training.collect
    from torchhand.envs import make_env

    with pytest.warns(FutureWarning, match="torchhand.make_env"):
        env = make_env("lift", "cube")
    assert env.action_spec.shape == torchhand.make_env("lift", "cube").action_spec.shape
    import torchhand.data

    monkeypatch.setattr(torchhand.training.collect, "collect_from_cfg", lambda *a, **k: ("called", a, k))
    with pytest.warns(FutureWarning, match="torchhand.training.collect.collect_from_cfg"):
        assert torchhand.data.collect_from_cfg(1, seed=2) == ("called", (1,), {"seed": 2})
    from torchhand.training import evaluate

    with pytest.warns(FutureWarning, match="moved to torchhand.training.evaluate.evaluate_checkpoint"):
        from torchhand.training.policy import evaluate_checkpoint
    assert evaluate_checkpoint is evaluate.evaluate_checkpoint
    with pytest.raises(ImportError, match="nothing_here"):
        from torchhand.training.policy import nothing_here  # noqa: F401
