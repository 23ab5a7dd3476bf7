"""Data: BSDS500 reading, procedural dead-leaves scenes, the synthetic blur data set and its DataModule."""

from imuedge.data.datamodule import BlurEdgeDataModule
from imuedge.data.synthetic import SyntheticBlurDataset

__all__ = ["BlurEdgeDataModule", "SyntheticBlurDataset"]
