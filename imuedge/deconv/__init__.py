"""Deconvolution: Fourier tools and the eq. (9) f-step, the framelet prior, the unrolled TLS network."""

from imuedge.deconv.fft import (
    FFTDeconv,
    FStepPlan,
    batch_weight,
    edgetaper,
    fft_convolve,
    fft_deconv,
    fstep_plan,
    kernel_to_otf,
    spectral_power,
    timed_fft_layouts,
)
from imuedge.deconv.framelets import framelet_filters, framelet_weights
from imuedge.deconv.tls import TLS_PRESETS, TLSDeblur, TLSStage

__all__ = [
    "TLS_PRESETS",
    "FFTDeconv",
    "FStepPlan",
    "TLSDeblur",
    "TLSStage",
    "batch_weight",
    "edgetaper",
    "fft_convolve",
    "fft_deconv",
    "fstep_plan",
    "framelet_filters",
    "framelet_weights",
    "kernel_to_otf",
    "spectral_power",
    "timed_fft_layouts",
]
