"""Networks of the TLS deblurring scheme: the DnCNN denoiser (z-step) and the Dual-Path U-Net (u-step)."""

from imuedge.nets.dncnn import DnCNN
from imuedge.nets.dpunet import DualPathUNet

__all__ = ["DnCNN", "DualPathUNet"]
