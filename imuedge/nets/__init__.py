"""Networks of the TLS deblurring scheme: the DnCNN denoiser (z-step) and the Dual-Path U-Net (u-step)."""

from imuedge.nets.dncnn import DnCNN
from imuedge.nets.dpunet import DualPathUNet
from imuedge.nets.fusion import fuse_batch_norm
from imuedge.nets.init import channels_last

__all__ = ["DnCNN", "DualPathUNet", "channels_last", "fuse_batch_norm"]
