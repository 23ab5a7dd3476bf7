"""Collect the metrics of a Hydra multirun folder into one table (CSV and Markdown).

    python experiments/tools/collect_multirun.py logs/train/multiruns/<date> [--out DIR]

Every job folder holding a ``metrics.json`` (written by ``imuedge-train``) becomes a row: its
command-line overrides (from ``.hydra/overrides.yaml``), then its test and final validation
metrics. Writes ``results.csv`` and ``results.md`` (atomically) into ``--out`` (default: the
multirun folder) and prints the Markdown table.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path

import yaml

from imuedge.io import atomic_path, markdown_table


def collect(folder: Path) -> list[dict]:
    """One row per job folder below ``folder`` with a ``metrics.json``, in job order."""
    if not folder.is_dir():
        raise FileNotFoundError(f"multirun folder {folder} does not exist")
    rows = []
    for metrics_file in sorted(folder.glob("*/metrics.json")):
        job = metrics_file.parent
        metrics = json.loads(metrics_file.read_text())
        overrides_file = job / ".hydra" / "overrides.yaml"
        overrides = yaml.safe_load(overrides_file.read_text()) if overrides_file.is_file() else []
        row = {"job": job.name, "overrides": " ".join(overrides)}
        for section in ("test", "fit"):
            for name, value in sorted(metrics.get(section, {}).items()):
                row.setdefault(name, round(value, 5))
        row["wall_time_s"] = metrics.get("wall_time_s")
        rows.append(row)
    if not rows:
        raise FileNotFoundError(f"no */metrics.json below {folder}: is it an imuedge-train multirun folder?")
    return rows


def to_markdown(rows: list[dict]) -> str:
    columns = list(dict.fromkeys(k for row in rows for k in row))
    return "\n".join(markdown_table(columns, ([row.get(c, "") for c in columns] for row in rows))) + "\n"


def to_csv(rows: list[dict]) -> str:
    columns = list(dict.fromkeys(k for row in rows for k in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="the multirun folder (logs/train/multiruns/<date>)")
    parser.add_argument("--out", type=Path, default=None, help="where to write results.{csv,md}")
    args = parser.parse_args(argv)
    rows = collect(args.folder)
    out = args.out or args.folder
    with atomic_path(out / "results.csv") as tmp:
        tmp.write_text(to_csv(rows))
    markdown = to_markdown(rows)
    with atomic_path(out / "results.md") as tmp:
        tmp.write_text(markdown)
    print(markdown, end="")
    print(f"wrote {out / 'results.csv'} and {out / 'results.md'}")


if __name__ == "__main__":
    main()
