"""imuedge: gyro/accelerometer-aided deblurring for edge detection, as differentiable Kornia modules.

The pipeline, in import order: IMU trace → :func:`imu_to_homographies` → :class:`IMUToKernel`
(estimated kernel) and :func:`homography_blur` (spatially varying blur of eq. 1).
"""

from imuedge.blur import HomographyBlur, homography_blur, kernel_blur
from imuedge.geometry import (
    imu_to_homographies,
    imu_to_poses,
    pinhole_intrinsics,
    poses_to_homographies,
    project_points,
)
from imuedge.kernels import IMUToKernel, imu_to_kernel, kernel_from_homographies

__version__ = "0.1.0"

__all__ = [
    "HomographyBlur",
    "IMUToKernel",
    "homography_blur",
    "imu_to_homographies",
    "imu_to_kernel",
    "imu_to_poses",
    "kernel_blur",
    "kernel_from_homographies",
    "pinhole_intrinsics",
    "poses_to_homographies",
    "project_points",
]
