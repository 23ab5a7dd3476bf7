"""Recover and store the delays of a training run's items ahead of it (issue 36, item 3).

With ``data.kernel_source=recovered`` every item's kernel comes from a delay search on its blurred
image (≈ 0.3 s of a BSDS500 training patch's 0.35 s). The data's ``delay_cache_dir`` keeps each
delay once found; this script fills it for the first ``--count`` items a run will draw (the order
of epoch 0 of :class:`imuedge.data.datamodule.EpochShuffleSampler`), for the data of any
``imuedge-train`` config, so that a timed run spends its budget on training steps. Resumable; run
``--shard 0/2`` and ``--shard 1/2`` at once on two cores.

    python experiments/delay/precompute_delays.py --count 8000 --shard 0/2 \
        experiment=bsds_cpu data.kernel_source=recovered
"""

from __future__ import annotations

import argparse
import time

import torch
from hydra import compose, initialize_config_module
from hydra.utils import instantiate

from imuedge.data.datamodule import EpochShuffleSampler


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="train", choices=("train", "val", "test"))
    parser.add_argument("--count", type=int, default=None, help="items (default: the whole split)")
    parser.add_argument("--shard", default="0/1", help="K/N: every N-th item of the order from the K-th")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("overrides", nargs="*", help="imuedge-train overrides that choose the data")
    args = parser.parse_args()
    shard, shards = (int(v) for v in args.shard.split("/"))
    if not 0 <= shard < shards:
        parser.error(f"--shard must be K/N with 0 <= K < N, got {args.shard!r}")
    torch.set_num_threads(args.threads)
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose("train", overrides=args.overrides)
    datamodule = instantiate(cfg.data, _convert_="all")
    dataset = datamodule.dataset(args.split)
    if dataset.delay_cache_dir is None:
        parser.error("the data must have kernel_source=recovered and a delay_cache_dir")
    if args.split == "train":
        order = list(EpochShuffleSampler(len(dataset), datamodule.hparams.seed))
    else:
        order = list(range(len(dataset)))
    order = order[: args.count][shard::shards]
    start = time.perf_counter()
    searched = dataset.fill_delay_cache(order)
    print(
        f"{dataset.delay_cache_dir}: {searched} searched, {len(order) - searched} already stored, "
        f"{time.perf_counter() - start:.0f} s"
    )


if __name__ == "__main__":
    main()
