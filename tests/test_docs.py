"""The documentation: the "compose it yourself" examples run, and the site builds in strict mode."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def python_blocks_of(path: Path) -> list[str]:
    return re.findall(r"```python\n(.+?)\n```", path.read_text(), flags=re.S)


#: every composition the docs show: (file, block index)
COMPOSITIONS = [("docs/compose.md", i) for i in range(len(python_blocks_of(ROOT / "docs" / "compose.md")))] + [
    ("README.md", i) for i in range(len(python_blocks_of(ROOT / "README.md")))] + [
    ("docs/tasks.md", i) for i in range(len(python_blocks_of(ROOT / "docs" / "tasks.md")))] + [
    ("docs/algorithms.md", i) for i in range(len(python_blocks_of(ROOT / "docs" / "algorithms.md")))]


@pytest.mark.parametrize("page, index", COMPOSITIONS)
def test_every_composition_in_the_docs_runs_and_passes_torchrls_checks(page, index):
    """Each python block runs as written, and every env it builds passes check_env_specs and a
    2-batch Collector with a random policy (what a user does next with it)."""
    from torchrl.collectors import Collector
    from torchrl.envs import EnvBase
    from torchrl.envs.utils import check_env_specs

    from torchhand.tasks import TASKS

    block = python_blocks_of(ROOT / page)[index]
    namespace = {"__name__": "docs_example"}
    registered = dict(TASKS)
    try:
        exec(compile(block, f"{page} python block {index}", "exec"), namespace)
    finally:  # "Add a task" registers one: the registry is the process's, the other tests expect the four
        for name in set(TASKS) - set(registered):
            TASKS.pop(name)
    # an env, or a loaded policy's (torchhand.load_policy, zoo.load)
    envs = [v for v in namespace.values() if isinstance(v, EnvBase)] + [
        v.env for v in namespace.values() if isinstance(getattr(v, "env", None), EnvBase)]
    assert envs, f"{page} block {index} builds no env"
    for env in envs:
        check_env_specs(env)
        frames = 2 * max(1, env.batch_size.numel()) * 4
        collector = Collector(env, None, frames_per_batch=frames // 2, total_frames=frames)
        assert len(list(collector)) == 2
        collector.shutdown()


def test_every_page_is_in_the_site_nav():
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = {p.name for p in (ROOT / "docs").glob("*.md")}
    assert pages and all(p in nav for p in pages), sorted(p for p in pages if p not in nav)


def test_docs_site_builds_strict(tmp_path):
    pytest.importorskip("mkdocs")  # in the test extra: installed wherever the tests are
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    assert "make_env" in api and "ForwardModelEncoding" in api  # the reference is generated from docstrings
