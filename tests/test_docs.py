"""The documentation runs: the Python blocks of the README and of every docs page, and the docstring examples."""

from __future__ import annotations

import doctest
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODULES = [
    "imuedge.geometry",
    "imuedge.kernels",
    "imuedge.blur",
    "imuedge.io",
    "imuedge.quality",
    "imuedge.threads",
    "imuedge.methods",
    "imuedge.nets.fusion",
    "imuedge.competitors.training",
]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _python_blocks() -> list[tuple[str, int, str]]:
    blocks = []
    for page in PAGES:
        found = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)
        blocks += [(page.relative_to(ROOT).as_posix(), index, code) for index, code in enumerate(found)]
    return blocks


BLOCKS = _python_blocks()


def test_readme_and_docs_have_python_examples():
    pages = {page for page, _, _ in BLOCKS}
    assert "README.md" in pages
    assert {"docs/getting-started.md", "docs/data.md", "docs/results.md"} <= pages


@pytest.mark.parametrize(("page", "index", "code"), BLOCKS, ids=[f"{p}:{i}" for p, i, _ in BLOCKS])
def test_python_block_runs(page, index, code):
    exec(compile(code, f"{page} block {index}", "exec"), {})


def test_docs_pages_are_in_the_navigation():
    nav = (ROOT / "mkdocs.yml").read_text()
    for page in (ROOT / "docs").glob("*.md"):
        assert f": {page.name}" in nav, f"{page.name} is not in mkdocs.yml's nav"


def test_readme_links_to_existing_docs_pages():
    links = re.findall(r"\]\((docs/[^)#]+)", (ROOT / "README.md").read_text())
    assert links
    missing = [link for link in links if not (ROOT / link).is_file()]
    assert not missing, missing


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
