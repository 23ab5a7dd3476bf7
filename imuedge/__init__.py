"""imuedge: gyro/accelerometer-aided deblurring for edge detection, as differentiable Kornia modules.

The pipeline, in import order: IMU trace → :func:`imu_to_homographies` → :class:`IMUToKernel`
(estimated kernel; :func:`estimate_delay` recovers the camera–IMU delay from the blurred image
first) and :func:`homography_blur` (spatially varying blur of eq. 1) →
:class:`TLSDeblur` (unrolled TLS deblurring) → :class:`CannyEdgeHead` → the losses; the BSDS
benchmark in :mod:`imuedge.metrics` stands on its own. The competing methods of the paper's
Table 2 (IRCNN, FDN, DeblurGAN-v2) are in :mod:`imuedge.competitors`.

Names are imported lazily, so ``import imuedge.metrics`` (the benchmark) does not load torch.
"""

from __future__ import annotations

from imuedge._lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "imuedge.geometry": [
        "imu_to_homographies",
        "imu_to_poses",
        "pinhole_intrinsics",
        "poses_to_homographies",
        "project_points",
    ],
    "imuedge.kernels": ["IMUToKernel", "imu_to_kernel", "kernel_from_homographies"],
    "imuedge.delay": ["DelayEstimator", "estimate_delay", "delay_kernels"],
    "imuedge.blur": ["HomographyBlur", "homography_blur", "kernel_blur"],
    "imuedge.deconv": [
        "TLSDeblur",
        "TLSStage",
        "TLS_PRESETS",
        "FFTDeconv",
        "fft_deconv",
        "fft_convolve",
        "edgetaper",
        "kernel_to_otf",
        "framelet_filters",
        "framelet_weights",
    ],
    "imuedge.nets": ["DnCNN", "DualPathUNet"],
    "imuedge.edges": ["CannyEdgeHead", "canny_edge_probability", "canny_edge_logits"],
    "imuedge.losses": ["DeblurLoss", "ImageLoss", "EdgeLoss"],
    "imuedge.lit": ["DeblurEdgeModule", "DeblurModule", "load_module"],
    "imuedge.competitors": ["IRCNNDeblur", "FDN", "DeblurGANv2Generator"],
    "imuedge.zoo": ["pretrained"],
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
