"""experiments/benchmarks/gpu_check.sh, the lent-GPU run of issue 24: it parses, its CPU dry run writes every table."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "experiments" / "benchmarks" / "gpu_check.sh"


def test_gpu_check_parses():
    subprocess.run(["bash", "-n", str(SCRIPT)], check=True)


# Slow (about 30 s: every benchmark of the script on the CPU): `python -m pytest -m slow`.
@pytest.mark.slow
def test_gpu_check_dry_run_on_the_cpu_writes_its_tables(tmp_path):
    environment = {
        **os.environ,
        "DRY_RUN": "1",
        "OUT": str(tmp_path / "out"),
        "RUN_DIR": str(tmp_path / "run"),
        "OMP_NUM_THREADS": "1",
        "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}",
    }
    subprocess.run(["bash", str(SCRIPT)], cwd=ROOT, env=environment, check=True, capture_output=True, timeout=600)
    out = tmp_path / "out"
    throughput = json.loads((out / "throughput.json").read_text())
    assert [row["images_per_s"] > 0 for row in throughput["rows"]] == [True, True, True]
    assert "contiguous weights" in throughput["rows"][1]["case"]
    assert "images / s" in (out / "throughput.md").read_text()
    assert (tmp_path / "run" / "checkpoints" / "last.ckpt").is_file()
    row = json.loads((out / "eval" / "paper_03min.json").read_text())["row"]
    assert row["images"] == 2 and 0 <= row["ODS"] <= 1
