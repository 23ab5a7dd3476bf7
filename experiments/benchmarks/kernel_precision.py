"""How close the data set's float32 kernels are to float64 ones, today and before issue 24's kernel change.

The data guard of ``tests/test_delay.py`` stores, per item, the energies (sums of squares) of the
estimated and the true kernel as the data set made them at commit ae6be83 (``torch.linalg.matrix_exp``
of every gyro increment, Hillis–Steele prefix products). Issue 24 computes the same rotations in
closed form and multiplies them in blocks: the same kernels to rounding. This script puts numbers on
"to rounding": for each guarded item it renders both kernels again from the same trace in float64
and reports the relative energy error of the stored values and of today's float32 kernels.

Run with ``python experiments/benchmarks/kernel_precision.py``; the table is printed and written to
``experiments/results/kernel_precision.md``.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
from tools.result_files import current_commit

import imuedge.data.synthetic as synthetic
from imuedge.io import atomic_path, markdown_table

RESULTS = Path(__file__).resolve().parents[1] / "results"


def stored_energies() -> dict:
    """The guard's table, read from the test module itself (one copy of the numbers)."""
    tests = Path(__file__).resolve().parents[2] / "tests"
    spec = importlib.util.spec_from_file_location("test_delay", tests / "test_delay.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module._BEFORE_THE_LOG


def main() -> None:
    rendered: dict[str, torch.Tensor] = {}
    original = synthetic.SyntheticBlurDataset._kernels

    def also_in_float64(self, trace, intrinsics, centre):
        result = original(self, trace, intrinsics, centre)
        if result is not None:  # the same trace and exposures as the float32 kernels, in float64
            _, rendered["true"], rendered["estimated"] = original(
                self, trace, intrinsics.double(), centre.double(), torch.float64
            )
        return result

    synthetic.SyntheticBlurDataset._kernels = also_in_float64
    rows = []
    try:
        for split, items in stored_energies().items():
            data = synthetic.SyntheticBlurDataset(source="deadleaves", split=split, imu="handshake", kernel_size=129)
            for index, stored in enumerate(items):
                item = data[index]
                for name, key, before in (("estimated", "kernel", stored[2]), ("true", "kernel_true", stored[3])):
                    exact = float(rendered[name].square().sum())
                    today = float(item[key].double().square().sum())
                    rows.append(
                        {
                            "split": split,
                            "item": index,
                            "kernel": name,
                            "float64": f"{exact:.8g}",
                            "stored_rel_error": f"{(before - exact) / exact:+.1e}",
                            "today_rel_error": f"{(today - exact) / exact:+.1e}",
                        }
                    )
    finally:
        synthetic.SyntheticBlurDataset._kernels = original
    worst = {k: max(abs(float(r[k])) for r in rows) for k in ("stored_rel_error", "today_rel_error")}
    columns = list(rows[0])
    table = markdown_table(columns, ([r[c] for c in columns] for r in rows))
    print("\n".join(table))
    print(f"largest |relative error|: stored {worst['stored_rel_error']:.1e}, today {worst['today_rel_error']:.1e}")
    lines = [
        f"# Kernel energies in float32 against float64 ({time.strftime('%Y-%m-%d')}, commit {current_commit()})",
        "",
        "`python experiments/benchmarks/kernel_precision.py`: the items of the data guard in `tests/test_delay.py` "
        "(deadleaves, `handshake`, kernel 129); relative error of each kernel's energy against the same "
        "kernel rendered in float64. `stored`: the guard's values (commit ae6be83: matrix_exp, "
        "Hillis–Steele products); `today`: the data set now (closed-form exponential, blocked products, "
        "components-first integration).",
        "",
        *table,
        "",
        f"Largest |relative error|: stored {worst['stored_rel_error']:.1e}, today {worst['today_rel_error']:.1e}.",
    ]
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "kernel_precision.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
