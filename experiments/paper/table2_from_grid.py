"""Pick each method's learning rate from the validation grid and print its Table 2 test-row command.

    python experiments/paper/table2_from_grid.py [experiments/results/lr_grid/bsds500_val]
    python experiments/paper/table2_from_grid.py --grid-jobs      # the grid's runs, for lr_grid_bsds_cpu.sh

Reads the ``grid_<method>_lr<lr>.json`` rows written by ``experiments/paper/lr_grid_bsds_cpu.sh`` and,
for every method with all its grid rows, prints one line: the method, the chosen lr (best
validation ODS; ties go to the larger OIS) and the ``experiments/paper/table2_bsds_cpu.sh`` command of
its 30-minute test row. ``--run`` writes nothing else; the shell runs the lines.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

#: The overrides of each method's grid and test rows (ours: the loss=all configuration of row L5).
ROWS = {
    "ours_all": "loss=tolerant "
    "+model.overrides.learn_lambdas=true +model.overrides.padding=64 +model.overrides.lambdas=[2.0,0.5] "
    "data.recenter_kernel=true",
    "fdn": "model=fdn",
    "deblurgan_v2": "model=deblurgan_v2",
    "ircnn": "model=ircnn",
}
GRID = ("1e-4", "3e-4", "1e-3")


def choose(results: Path) -> dict[str, tuple[str, float]]:
    scores: dict[str, dict[str, tuple[float, float]]] = {}
    for path in results.glob("grid_*.json"):
        match = re.fullmatch(r"grid_(.+)_lr(.+)\.json", path.name)
        if match:
            row = json.loads(path.read_text())["row"]
            scores.setdefault(match[1], {})[match[2]] = (row["ODS"], row["OIS"])
    chosen = {}
    for method, by_lr in scores.items():
        if set(by_lr) >= set(GRID):
            lr = max(GRID, key=lambda value: by_lr[value])
            chosen[method] = (lr, by_lr[lr][0])
    return chosen


def grid_jobs() -> list[str]:
    """``<run name> <overrides>`` of every grid run, lr by lr, methods in :data:`ROWS` order."""
    return [f"grid_{method}_lr{lr} model.lr={lr} {overrides}" for lr in GRID for method, overrides in ROWS.items()]


def main() -> None:
    if sys.argv[1:] == ["--grid-jobs"]:
        print("\n".join(grid_jobs()))
        return
    results = Path(sys.argv[1] if len(sys.argv) > 1 else "experiments/results/lr_grid/bsds500_val")
    chosen = choose(results)
    for method in sorted(chosen, key=lambda name: list(ROWS).index(name) if name in ROWS else len(ROWS)):
        lr, ods = chosen[method]
        print(f"# {method}: lr {lr} (val ODS {ods})")
        script = "experiments/paper/table2_bsds_cpu.sh"
        print(f"{script} {method} test 30 '~callbacks.progress' model.lr={lr} {ROWS[method]}")


if __name__ == "__main__":
    main()
