"""``BlurEdgeDataModule``: the synthetic data set as a LightningDataModule (Hydra group ``data``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import lightning as L
import torch
from torch.utils.data import DataLoader, Sampler

from imuedge.data.synthetic import SyntheticBlurDataset
from imuedge.imu.simulator import IMUConfig


class EpochShuffleSampler(Sampler[int]):
    """A random order that depends only on ``(seed, epoch)``.

    Lightning calls ``set_epoch`` before every epoch, so a run resumed from a checkpoint sees
    the same order in each epoch as an uninterrupted one (a plain shuffling DataLoader would
    restart its generator). Under DDP Lightning swaps in its ``DistributedSampler``, which is
    seeded the same way.
    """

    def __init__(self, length: int, seed: int):
        self.length, self.seed, self.epoch = length, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __iter__(self):
        generator = torch.Generator().manual_seed(self.seed * 1_000_003 + self.epoch)
        return iter(torch.randperm(self.length, generator=generator).tolist())

    def __len__(self) -> int:
        return self.length


class BlurEdgeDataModule(L.LightningDataModule):
    """Train / val / test :class:`SyntheticBlurDataset` splits with their loaders.

    All arguments are primitives (or an ``imu`` mapping / preset name), so the module is built
    by ``hydra.utils.instantiate`` and its settings reload with a checkpoint. ``error_level``
    applies to every split; ``eval_batch_size`` is 1 by default because BSDS500 validation and
    test images come in two orientations.

    Args:
        source: and ``root``, ``imu``, ``error_level``, ``seed``, ``kernel_size``, ``num_poses``,
            ``noise_std``, ``channels``, ``edge_rule``, ``image_size``, ``cache_dir``, ``crop_size``,
            ``recenter_kernel``, ``kernel_source``, ``delay_estimator``, ``delay_cache_dir``: as in
            :class:`SyntheticBlurDataset`
            (``crop_size`` and ``recenter_kernel`` change the training split only).
        lengths: dead-leaves items per split, e.g. ``{"train": 512, "val": 16, "test": 16}``.
        batch_size: training batch (paper: 4). eval_batch_size: validation/test batch.
        num_workers: DataLoader worker processes. prefill_cache: generate the whole cache in
            ``prepare_data`` (needs ``cache_dir``).
    """

    def __init__(
        self,
        source: str = "deadleaves",
        root: str | None = None,
        imu: Mapping | str = "handshake",
        error_level: float = 1.0,
        seed: int = 0,
        kernel_size: int = 129,
        num_poses: int = 30,
        noise_std: float = 0.01,
        channels: int = 1,
        edge_rule: str = "mean",
        image_size: int = 128,
        lengths: Mapping[str, int] | None = None,
        batch_size: int = 4,
        eval_batch_size: int = 1,
        num_workers: int = 0,
        cache_dir: str | None = None,
        prefill_cache: bool = False,
        crop_size: int | None = None,
        recenter_kernel: bool = False,
        kernel_source: str = "estimated",
        delay_estimator: Mapping | None = None,
        delay_cache_dir: str | None = None,
    ):
        super().__init__()
        if isinstance(imu, IMUConfig):
            imu = imu.as_dict()
        self.save_hyperparameters()
        self.datasets: dict[str, SyntheticBlurDataset] = {}

    def dataset(self, split: str) -> SyntheticBlurDataset:
        """The split's dataset, built on first use."""
        if split not in self.datasets:
            h = self.hparams
            self.datasets[split] = SyntheticBlurDataset(
                source=h.source,
                split=split,
                root=h.root,
                imu=h.imu,
                error_level=h.error_level,
                seed=h.seed,
                kernel_size=h.kernel_size,
                num_poses=h.num_poses,
                noise_std=h.noise_std,
                channels=h.channels,
                edge_rule=h.edge_rule,
                image_size=h.image_size,
                length=(h.lengths or {}).get(split) if h.source == "deadleaves" else None,
                cache_dir=Path(h.cache_dir) if h.cache_dir else None,
                crop_size=h.get("crop_size"),
                recenter_kernel=h.get("recenter_kernel", False),
                kernel_source=h.get("kernel_source", "estimated"),
                delay_estimator=h.get("delay_estimator"),
                delay_cache_dir=h.get("delay_cache_dir"),
            )
        return self.datasets[split]

    def prepare_data(self) -> None:
        if self.hparams.prefill_cache:
            if not self.hparams.cache_dir:
                raise ValueError("prefill_cache needs data.cache_dir")
            for split in ("train", "val", "test"):
                self.dataset(split).fill_cache()

    def setup(self, stage: str | None = None) -> None:
        splits = {"fit": ("train", "val"), "validate": ("val",), "test": ("test",), "predict": ("test",)}
        for split in splits.get(stage, ("train", "val", "test")):
            self.dataset(split)

    def _loader(self, split: str, batch_size: int, shuffle: bool) -> DataLoader:
        workers = self.hparams.num_workers
        dataset = self.dataset(split)
        sampler = EpochShuffleSampler(len(dataset), self.hparams.seed) if shuffle else None
        return DataLoader(
            dataset,
            batch_size=batch_size,
            sampler=sampler,
            num_workers=workers,
            persistent_workers=workers > 0,
            drop_last=shuffle,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", self.hparams.batch_size, shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", self.hparams.eval_batch_size, shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", self.hparams.eval_batch_size, shuffle=False)
