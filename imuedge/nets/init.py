"""Weight set-up shared by the networks of ours and of the competitors: initialisation and layout."""

from __future__ import annotations

import torch
from torch import nn


def orthogonal_init(module: nn.Module) -> None:
    """Orthogonal weights and zero biases for every ``Conv2d`` in ``module`` (DnCNN's and Nan & Ji's init)."""
    for layer in module.modules():
        if isinstance(layer, nn.Conv2d):
            nn.init.orthogonal_(layer.weight)
            if layer.bias is not None:
                nn.init.zeros_(layer.bias)


def zero_init(layer: nn.Conv2d) -> None:
    """Zero a network's last layer, so that its first output is a no-op (z = f, u = 0).

    An unrolled stage then starts as a plain regularised f-step instead of injecting the noise of a
    random network.
    """
    nn.init.zeros_(layer.weight)
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)


def channels_last(module: nn.Module) -> nn.Module:
    """Store ``module``'s convolution weights channels-last (in place; returned for chaining).

    The function is the same; oneDNN's CPU convolutions then run channels-last, which at this
    project's widths (1–64 channels) made every method's training step faster on 2 cores: ours
    0.71 → 0.52 s, FDN small 0.32 → 0.23 s, IRCNN small 0.23 → 0.12–0.16 s, DeblurGAN-v2 small
    0.155 → 0.144 s (``experiments/benchmarks/benchmark_train_step.py``, docs/performance.md). Every method gets it,
    so that comparisons under the same wall-clock budget are not won by layout. Only 4-D tensors
    change; a later ``.to(device)`` and ``load_state_dict`` keep the layout.
    """
    return module.to(memory_format=torch.channels_last)
