"""Classical non-blind deblurring baselines: Wiener filtering and hyper-Laplacian (Krishnan & Fergus)."""

from imuedge.baselines.hl import HyperLaplacianDeconv, hyper_laplacian_deconv, hyper_laplacian_prox
from imuedge.baselines.wiener import WienerDeconv, wiener_deconv

__all__ = [
    "HyperLaplacianDeconv",
    "WienerDeconv",
    "hyper_laplacian_deconv",
    "hyper_laplacian_prox",
    "wiener_deconv",
]
