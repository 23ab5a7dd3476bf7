"""The documentation runs: the Python blocks of the README and of every docs page, and the docstring examples."""

from __future__ import annotations

import doctest
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Modules whose docstring examples are part of their documentation: each must keep at least one.
# pytest runs every example of the package (--doctest-modules in pyproject's addopts).
MODULES = [
    "imuedge.geometry",
    "imuedge.kernels",
    "imuedge.blur",
    "imuedge.io",
    "imuedge.quality",
    "imuedge.threads",
    "imuedge.methods",
    "imuedge.nets.fusion",
    "imuedge.nets.dncnn",
    "imuedge.nets.dpunet",
    "imuedge.edges",
    "imuedge.losses",
    "imuedge.zoo",
    "imuedge.deconv.fft",
    "imuedge.deconv.framelets",
    "imuedge.deconv.tls",
    "imuedge.baselines.hl",
    "imuedge.baselines.wiener",
    "imuedge.competitors.fdn",
    "imuedge.competitors.ircnn",
    "imuedge.competitors.deblurgan_v2",
    "imuedge.competitors.training",
    "imuedge.metrics.matching",
    "imuedge.metrics.thinning",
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
def test_documented_modules_keep_their_examples(name):
    tests = doctest.DocTestFinder().find(importlib.import_module(name))
    assert sum(len(test.examples) for test in tests) > 0, f"{name} has no examples"


def test_pytest_runs_the_docstring_examples_of_the_package():
    import tomllib

    options = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "--doctest-modules" in options["addopts"] and "imuedge" in options["testpaths"]


def _documented_defaults(page: Path, section: str) -> dict[str, str]:
    # The rows "| `a`, `b` | default a, default b | meaning |" of a page's settings table.
    text = page.read_text().split(f"## {section}", 1)[1].split("\n## ", 1)[0]
    defaults = {}
    for row in re.findall(r"^\| (`[^|]+`) \| ([^|]+) \|", text, flags=re.MULTILINE):
        names = re.findall(r"`([a-z_]+)`", row[0])
        # Split the defaults on the commas outside brackets ([3, 4] is one value).
        values = [v.strip() for v in re.split(r",\s*(?![^\[]*\])", row[1].strip())]
        assert len(names) == len(values), f"{page.name}: row {row} names {len(names)} settings, {len(values)} defaults"
        defaults.update(zip(names, values, strict=True))
    return defaults


def _as_documented(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_as_documented(v) for v in value) + "]"
    return str(value)


def test_the_real_photo_settings_table_names_the_defaults_of_the_code():
    import yaml

    from imuedge.real.settings import DEBLUR_SETTINGS

    documented = _documented_defaults(ROOT / "docs" / "real-photos.md", "Settings")
    command = yaml.safe_load((ROOT / "conf" / "deblur.yaml").read_text())
    assert len(documented) >= 25
    for name, text in documented.items():
        # A setting of DEBLUR_SETTINGS is null in the command's YAML (the calibration file may set it).
        code = DEBLUR_SETTINGS[name] if name in DEBLUR_SETTINGS else command[name]
        shown = text.replace("`", "").replace("−", "-")
        assert shown == _as_documented(code), f"docs/real-photos.md: {name} documented {text}, the code has {code!r}"
