"""Packaging: every subpackage of imuedge is listed in pyproject and is in the built wheel, with configs and weights.

The list is written by hand because ``conf/`` ships as ``imuedge.conf`` through ``package-dir``,
which ``packages.find`` does not follow.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_for_the_wheel():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(init.parent.relative_to(ROOT).parts) for init in (ROOT / "imuedge").rglob("__init__.py")}
    assert found - listed == set(), f"add to [tool.setuptools] packages in pyproject.toml: {sorted(found - listed)}"


def test_the_built_wheel_holds_every_subpackage_the_configs_and_the_shipped_weights(tmp_path):
    # Build the wheel from a copy of the sources (no dependencies, no isolated build env: seconds;
    # the copy keeps setuptools' build/ folder out of the working tree) and read it.
    source = tmp_path / "source"
    for name in ("pyproject.toml", "README.md"):
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for folder in ("imuedge", "conf"):
        shutil.copytree(ROOT / folder, source / folder, ignore=ignore)
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(source),
        ],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    (wheel,) = tmp_path.glob("imuedge-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    packages = {init.parent.relative_to(ROOT).as_posix() for init in (ROOT / "imuedge").rglob("__init__.py")}
    missing = sorted(package for package in packages if f"{package}/__init__.py" not in names)
    assert not missing, f"the wheel lacks {missing}"
    assert {"imuedge/weights/small.ckpt", "imuedge/weights/small.json", "imuedge/conf/train.yaml"} <= names
    configs = {f"imuedge/conf/{path.relative_to(ROOT / 'conf').as_posix()}" for path in (ROOT / "conf").rglob("*.yaml")}
    assert configs <= names, f"the wheel lacks configs {sorted(configs - names)}"
    # One version string: the wheel's is imuedge.__version__ (pyproject reads it, tool.setuptools.dynamic).
    import imuedge

    assert wheel.name.startswith(f"imuedge-{imuedge.__version__}-")
