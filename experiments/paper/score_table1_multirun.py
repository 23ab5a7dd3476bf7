"""Score a Table 1 multirun (e.g. ``imuedge-train experiment=paper_table1``) and build its table.

    python experiments/paper/score_table1_multirun.py MULTIRUN_DIR [--results DIR] [--dry-run] [EVAL_OVERRIDE ...]

Every job folder of the multirun whose ``.hydra/overrides.yaml`` sets ``loss`` and ``seed`` and
that holds ``checkpoints/last.ckpt`` is scored by ``imuedge-eval`` on the BSDS500 test split as
row ``t1_<loss>_s<seed>`` in ``--results`` (default ``MULTIRUN_DIR/table1``); rows already there
are kept, so an interrupted scoring resumes. Then ``table1.md`` (mean ± std per loss, paired
tests, the paper's order; ``experiments/paper/table1_summary.py``) is written beside the rows.
``--dry-run`` prints the ``imuedge-eval`` commands instead. Extra arguments go to every
``imuedge-eval`` (e.g. ``data.cache_dir=/tmp/cache workers=4``).
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/: its folders import as packages
import yaml
from paper import table1_summary

from imuedge.io import atomic_path


def jobs(multirun: Path) -> dict[str, Path]:
    """Row name ``t1_<loss>_s<seed>`` → that job's last checkpoint, for every finished job."""
    if not multirun.is_dir():
        raise FileNotFoundError(f"multirun folder {multirun} does not exist")
    found = {}
    for overrides_file in sorted(multirun.glob("*/.hydra/overrides.yaml")):
        job = overrides_file.parent.parent
        overrides = dict(item.split("=", 1) for item in yaml.safe_load(overrides_file.read_text()) or [] if "=" in item)
        checkpoint = job / "checkpoints" / "last.ckpt"
        if "loss" not in overrides or "seed" not in overrides or not checkpoint.is_file():
            continue
        if overrides["loss"] not in table1_summary.LOSSES:
            raise ValueError(f"{overrides_file}: loss={overrides['loss']} is not one of {list(table1_summary.LOSSES)}")
        found[f"t1_{overrides['loss']}_s{int(overrides['seed'])}"] = checkpoint
    if not found:
        raise FileNotFoundError(f"no job below {multirun} sets loss= and seed= and holds checkpoints/last.ckpt")
    return found


def eval_command(name: str, checkpoint: Path, results: Path, extra: list[str]) -> list[str]:
    return [
        "imuedge-eval",
        "data=bsds500",
        "split=test",
        "method=checkpoint",
        f"checkpoint={checkpoint}",
        f"name={name}",
        f"results_dir={results}",
        *extra,
    ]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("multirun", type=Path, help="the multirun folder (logs/train/multiruns/<date>)")
    parser.add_argument("--results", type=Path, help="where the rows and table1.md go (default: MULTIRUN/table1)")
    parser.add_argument("--dry-run", action="store_true", help="print the imuedge-eval commands, run nothing")
    args, extra = parser.parse_known_args(argv)
    results = args.results or args.multirun / "table1"
    for name, checkpoint in jobs(args.multirun).items():
        if (results / f"{name}.json").is_file():
            print(f"{name}: scored already ({results / f'{name}.json'})")
            continue
        command = eval_command(name, checkpoint, results, extra)
        print(shlex.join(command))
        if not args.dry_run:
            subprocess.run(command, check=True)
    if args.dry_run:
        return
    intro = [
        "# Table 1 with seeds (BSDS500 test split)",
        "",
        f"Built by `python experiments/paper/score_table1_multirun.py {args.multirun}`: every job of that",
        "multirun scored by `imuedge-eval` on the BSDS500 test split. Mean ± std over the seeds.",
    ]
    # Every seed of every loss is a row of this multirun (no Table 2 rows), and its rows are not committed.
    text = table1_summary.text(table1_summary.load_records(results, None, committed_only=False), {}, intro)
    with atomic_path(results / "table1.md") as tmp:
        tmp.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
