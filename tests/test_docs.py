"""The documentation: the "compose it yourself" examples run, and the site builds in strict mode."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(page: str) -> list[str]:
    return re.findall(r"```python\n(.+?)\n```", (ROOT / "docs" / page).read_text(), flags=re.S)


@pytest.mark.parametrize("index", [0, 1])
def test_compose_it_yourself_examples_run(index):
    blocks = python_blocks("compose.md")
    assert len(blocks) == 2
    exec(compile(blocks[index], f"docs/compose.md python block {index}", "exec"), {"__name__": "docs_example"})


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
