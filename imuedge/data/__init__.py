"""Data: BSDS500 reading, procedural dead-leaves scenes, the synthetic blur data set and its DataModule."""

from imuedge.data.synthetic import SyntheticBlurDataset

__all__ = ["SyntheticBlurDataset"]
