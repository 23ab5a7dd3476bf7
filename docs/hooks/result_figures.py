"""MkDocs hook: serve the committed figures under experiments/results/ at their repository paths.

Pages link figures as ``experiments/results/.../pr_curves.png`` (the path in the repository), so
the same link works on GitHub from the README and on the built site. Only files git tracks are
added: images made from BSDS500 images stay local (they are git-ignored, see the licence note).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]
SUFFIXES = (".png", ".svg")


def _tracked_figures() -> list[str]:
    listing = subprocess.run(
        ["git", "ls-files", "experiments/results"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    return [path for path in listing if path.endswith(SUFFIXES)]


def on_files(files, config):
    for path in _tracked_figures():
        files.append(
            File(path, src_dir=str(ROOT), dest_dir=config["site_dir"], use_directory_urls=config["use_directory_urls"])
        )
    return files
