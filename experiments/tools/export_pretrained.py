"""Ship a trained checkpoint inside the package as ``imuedge.pretrained(NAME)`` (weights only).

    python experiments/tools/export_pretrained.py logs/table2_bsds_cpu/ours_all/checkpoints/last.ckpt small \\
        --command "experiments/paper/table2_bsds_cpu.sh ours_all test 30 ..." \\
        --scores experiments/results/eval/bsds500_calibrated/ours_all.json

Writes ``imuedge/weights/NAME.ckpt`` and ``NAME.json`` (the model card: command, commit, the
data and model settings from the checkpoint, its step count, and the scores of the given result
rows).
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path

import torch

from imuedge.zoo import export_weights

WEIGHTS = Path(__file__).resolve().parents[2] / "imuedge" / "weights"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("name")
    parser.add_argument("--command", required=True, help="the command that trained it")
    parser.add_argument("--scores", nargs="*", default=[], type=Path, help="imuedge-eval row files (<name>.json)")
    parser.add_argument("--note", default="")
    args = parser.parse_args()
    stored = torch.load(args.checkpoint, map_location="cpu", weights_only=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    card = {
        "name": args.name,
        "family": stored.get("imuedge_family", "tls"),
        "command": args.command,
        "commit": commit,
        "global_step": stored.get("global_step"),
        "hyper_parameters": stored.get("hyper_parameters"),
        "datamodule_hyper_parameters": stored.get("datamodule_hyper_parameters"),
        "scores": [json.loads(p.read_text())["row"] for p in args.scores],
        "note": args.note,
    }
    out = export_weights(args.checkpoint, WEIGHTS / f"{args.name}.ckpt", card)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB) and {out.with_suffix('.json')}")


if __name__ == "__main__":
    main()
