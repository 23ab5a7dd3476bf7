"""Competing learned methods of the paper's Table 2, retrained on our synthetic data.

IRCNN and FDN are non-blind (they take the estimated kernel); DeblurGAN-v2 is blind. Each has a
network with ``PRESETS`` (``small`` for 2 CPU cores, ``paper`` for the original's size) and a
:class:`imuedge.lit.DeblurModule` (:mod:`imuedge.competitors.training`) that
``imuedge-train model=<family>`` trains and ``imuedge-eval method=checkpoint`` scores like every
other row. The networks import without Lightning; the modules load it when first used.
"""

from imuedge._lazy import lazy_exports
from imuedge.competitors.deblurgan_v2 import (
    ContentLoss,
    DeblurGANv2Generator,
    DoubleScaleDiscriminator,
    RelativisticLSLoss,
)
from imuedge.competitors.fdn import FDN, adjusted_observation, dct_filter_basis, fdn_update
from imuedge.competitors.ircnn import IRCNNDeblur, IRCNNDenoiser, IRCNNDenoiserBank, hqs_schedule

__getattr__, __dir__, _lazy_names = lazy_exports(
    __name__, {"imuedge.competitors.training": ["DeblurGANv2Module", "FDNModule", "IRCNNModule"]}
)

__all__ = [
    *_lazy_names,
    "FDN",
    "ContentLoss",
    "DeblurGANv2Generator",
    "DoubleScaleDiscriminator",
    "IRCNNDeblur",
    "IRCNNDenoiser",
    "IRCNNDenoiserBank",
    "RelativisticLSLoss",
    "adjusted_observation",
    "dct_filter_basis",
    "fdn_update",
    "hqs_schedule",
]
