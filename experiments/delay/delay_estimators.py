"""Issue 22: every delay-estimator variant on the BSDS500 validation split, with the oracles beside them.

For each image of the split (blurred with the calibrated `handshake` shake at error level LEVEL),
each variant of :func:`imuedge.delay.estimate_delay` recovers the camera–IMU delay from the blurred
image and the measured log; rows:

* ``estimated (today)``: no correction (the measured window, delayed by t_d);
* ``calibrated mean offset (oracle)``: the delay distribution's mean, which a real camera may not know;
* ``true delay (oracle)``: the drawn delay (only the gyro noise is left);
* one row per variant ``criterion + refine``.

Reported per row: median and p90 of the error |d̂ − d| (ms), median NCC of the kernel at d̂ against the
true kernel, the share of images whose estimate says it is observable, how often the interval
of an observable estimate holds the true delay, and seconds per image (one torch thread).

    python experiments/delay/delay_estimators.py                # val, 100 images, level 1 (~15 min)
    python experiments/delay/delay_estimators.py --limit 20 --variants consistency+grid

Writes experiments/results/delay/<split>_level<LEVEL>.{jsonl,json,md}; the .jsonl holds one line
per image and is resumed from (images already there are not redone).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.delay import delay_kernels, estimate_delay
from imuedge.io import atomic_path, markdown_table
from imuedge.kernels import kernel_ncc

VARIANTS = ("consistency+grid", "consistency+gradient", "likelihood+grid")
ORACLES = {"estimated (today)": "zero", "calibrated mean offset (oracle)": "mean", "true delay (oracle)": "true"}


def _kernel_at(item: dict, delay: float, kernel_size: int, depth: float) -> torch.Tensor:
    height, width = item["blurred"].shape[-2:]
    centre = torch.tensor([[(width - 1) / 2, (height - 1) / 2]], dtype=torch.float64)
    kernels, fits = delay_kernels(
        item["log_timestamps"],
        item["log_gyro"],
        item["log_accel"],
        item["intrinsics"],
        item["exposure_measured"],
        torch.tensor([delay], dtype=torch.float64),
        centre,
        kernel_size,
        depth=depth,
    )
    return kernels[0] if bool(fits.all()) else torch.zeros_like(item["kernel_true"])


def measure_item(dataset: SyntheticBlurDataset, index: int, variants: list[str], tile_size: int = 192) -> dict:
    item = dataset[index]
    truth = float(item["delay"])
    depth = float(item["depth"])
    record = {"index": index, "image_id": item["image_id"], "delay": truth, "rows": {}}
    known = {"zero": 0.0, "mean": dataset.error_level * dataset.imu.delay_mean, "true": truth}
    for name, which in ORACLES.items():
        kernel = _kernel_at(item, known[which], dataset.kernel_size, depth)
        record["rows"][name] = {
            "delay": known[which],
            "ncc": float(kernel_ncc(kernel[None], item["kernel_true"][None])),
        }
    for variant in variants:
        criterion, refine = variant.split("+")
        start = time.perf_counter()
        estimate = estimate_delay(
            item["blurred"][None],
            item["log_timestamps"],
            item["log_gyro"],
            item["log_accel"],
            item["intrinsics"],
            item["exposure_measured"],
            search=dataset.delay_estimator["search"],
            depth=depth,
            criterion=criterion,
            refine=refine,
            kernel_size=dataset.kernel_size,
            tile_size=tile_size,
        )
        seconds = time.perf_counter() - start
        record["rows"][variant] = {
            "delay": estimate.delay,
            "ncc": float(kernel_ncc(estimate.kernel[0], item["kernel_true"][None])),
            "interval": list(estimate.interval),
            "observable": estimate.observable,
            "seconds": seconds,
        }
    return record


def summarize(records: list[dict]) -> list[dict]:
    rows = []
    for name in records[0]["rows"]:
        error = np.array([abs(r["rows"][name]["delay"] - r["delay"]) for r in records]) * 1e3
        ncc = np.array([r["rows"][name]["ncc"] for r in records])
        row = {
            "row": name,
            "images": len(records),
            "median error (ms)": round(float(np.median(error)), 2),
            "p90 error (ms)": round(float(np.percentile(error, 90)), 2),
            "median NCC": round(float(np.median(ncc)), 3),
        }
        if "observable" in records[0]["rows"][name]:
            entries = [(r["rows"][name], r["delay"]) for r in records]
            observable = [(e, d) for e, d in entries if e["observable"]]
            covered = [e["interval"][0] - 1e-9 <= d <= e["interval"][1] + 1e-9 for e, d in observable]
            row["observable"] = f"{len(observable) / len(entries):.0%}"
            row["interval holds d"] = f"{np.mean(covered):.0%}" if covered else "–"
            row["median error, observable only (ms)"] = (
                round(float(np.median([abs(e["delay"] - d) for e, d in observable]) * 1e3), 2) if observable else "–"
            )
            row["s / image"] = round(float(np.mean([e["seconds"] for e, _ in entries])), 2)
        rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--split", default="val", choices=("val", "test"))
    parser.add_argument("--limit", type=int, default=100)
    parser.add_argument("--level", type=float, default=1.0)
    parser.add_argument("--kernel-size", type=int, default=129)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--tile-size", type=int, default=192, help="scored tile side (kernels up to one less)")
    parser.add_argument("--out", default="experiments/results/delay")
    args = parser.parse_args()
    torch.set_num_threads(1)
    variants = [v for v in args.variants.split(",") if v]
    for variant in variants:
        if variant not in VARIANTS:
            raise SystemExit(f"--variants: {variant!r} is not one of {list(VARIANTS)}")
    dataset = SyntheticBlurDataset(
        source="bsds500", split=args.split, imu="handshake", error_level=args.level, kernel_size=args.kernel_size
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{args.split}_level{args.level:g}" + ("" if args.limit >= len(dataset) else f"_{args.limit}")
    lines = out / f"{stem}.jsonl"
    records = [json.loads(line) for line in lines.read_text().splitlines()] if lines.is_file() else []
    records = [r for r in records if set(variants) <= set(r["rows"])]
    done = {r["index"] for r in records}
    count = min(args.limit, len(dataset))
    start = time.perf_counter()
    for index in range(count):
        if index in done:
            continue
        record = measure_item(dataset, index, variants, args.tile_size)
        records.append(record)
        with lines.open("a") as handle:  # one complete line per image: a stopped run resumes here
            handle.write(json.dumps(record) + "\n")
        summary = {v: round(record["rows"][v]["delay"] * 1e3, 1) for v in variants}
        print(f"{index:3d} d={record['delay'] * 1e3:5.1f} ms  {summary}", flush=True)
    records = sorted((r for r in records if r["index"] < count), key=lambda r: r["index"])
    rows = summarize(records)
    meta = {
        "command": "python experiments/delay/delay_estimators.py "
        + " ".join(f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()),
        "data": {
            "source": "bsds500",
            "split": args.split,
            "imu": "handshake",
            "error_level": args.level,
            "kernel_size": args.kernel_size,
            "tile_size": args.tile_size,
            "search": [round(v, 4) for v in dataset.delay_estimator["search"]],
        },
        "seconds_this_run": round(time.perf_counter() - start, 1),
        "torch_threads": 1,
    }
    with atomic_path(out / f"{stem}.json") as tmp:
        tmp.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    header = list(dict.fromkeys(key for row in rows for key in row))
    table = "\n".join(markdown_table(header, [[row.get(key, "") for key in header] for row in rows]))
    text = (
        f"# Delay estimators, BSDS500 {args.split}, level {args.level:g} ({len(records)} images)\n\n"
        f"Built by `{meta['command']}`; search {meta['data']['search']} s.\n\n{table}\n"
    )
    with atomic_path(out / f"{stem}.md") as tmp:
        tmp.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
