"""Weight initialisation shared by the denoisers of the TLS stages and of IRCNN."""

from __future__ import annotations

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
