"""Input validation shared by the public functions.

Every check raises ``TypeError`` or ``ValueError`` whose message starts with the argument's name,
so a user sees at once which input was wrong and what it looked like.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch

# torch is imported where a check needs it, so the scalar checks serve the console commands'
# argument checks before torch is loaded (a usage error comes back at once).


def check_tensor(name: str, value: object) -> torch.Tensor:
    """Raise ``TypeError`` unless ``value`` is a floating-point tensor."""
    import torch

    if not isinstance(value, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(value).__name__}")
    if not value.is_floating_point():
        raise TypeError(f"{name} must be a floating-point tensor, got dtype {value.dtype}")
    return value


def check_shape(name: str, value: torch.Tensor, shape: Sequence[int | str]) -> None:
    """Check ``value.shape`` against ``shape``; an ``int`` entry must match, a ``str`` is a free size.

    Equal strings must be equal sizes, so ``("B", "T", 3)`` pins the trailing size to 3 only.
    """
    expected = "(" + ", ".join(str(s) for s in shape) + ")"
    if value.dim() != len(shape):
        raise ValueError(f"{name} must have shape {expected}, got {tuple(value.shape)}")
    named: dict[str, int] = {}
    for size, want in zip(value.shape, shape, strict=True):
        if isinstance(want, int):
            matches = size == want
        else:
            matches = named.setdefault(want, size) == size
        if not matches:
            raise ValueError(f"{name} must have shape {expected}, got {tuple(value.shape)}")


def check_finite(name: str, value: torch.Tensor) -> None:
    """Raise ``ValueError`` if ``value`` holds a NaN or an infinity."""
    import torch

    if not bool(torch.isfinite(value).all()):
        bad = int((~torch.isfinite(value)).sum())
        raise ValueError(f"{name} must be finite, got {bad} NaN/Inf value(s)")


def check_same_batch(names_values: Sequence[tuple[str, torch.Tensor]]) -> int:
    """Return the common leading (batch) size of the tensors, or raise ``ValueError``."""
    sizes = {name: int(value.shape[0]) for name, value in names_values}
    if len(set(sizes.values())) != 1:
        listed = ", ".join(f"{n}={s}" for n, s in sizes.items())
        raise ValueError(f"batch sizes differ: {listed}")
    return next(iter(sizes.values()))


def check_same_device_dtype(reference: tuple[str, torch.Tensor], *others: tuple[str, torch.Tensor]) -> None:
    """Raise ``TypeError`` when a tensor's dtype or device differs from the reference tensor's."""
    ref_name, ref = reference
    for name, value in others:
        if value.dtype != ref.dtype:
            raise TypeError(f"{name} has dtype {value.dtype} but {ref_name} has {ref.dtype}; use one dtype")
        if value.device != ref.device:
            raise TypeError(f"{name} is on {value.device} but {ref_name} is on {ref.device}")


def check_choice(name: str, value: object, choices: Sequence[str]) -> None:
    """Raise ``ValueError`` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")


def check_int(name: str, value: object, minimum: int) -> int:
    """Return ``value`` as an int, raising unless it is an integer ≥ ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an int, got {value!r} ({type(value).__name__})")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return value


def check_number(name: str, value: object, minimum: float = 0.0, inclusive: bool = False) -> float:
    """Return ``value`` as a float, raising unless it is a finite real ``> minimum`` (``>=`` if ``inclusive``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    if not (math.isfinite(value) and (value >= minimum if inclusive else value > minimum)):
        raise ValueError(f"{name} must be a finite number {'>=' if inclusive else '>'} {minimum:g}, got {value!r}")
    return float(value)


def check_odd_size(name: str, value: object, minimum: int = 3) -> int:
    """Return ``value`` as an int, raising unless it is an odd integer ≥ ``minimum``."""
    check_int(name, value, minimum)
    if value % 2 == 0:
        raise ValueError(f"{name} must be odd, got {value}")
    return value


def check_image(name: str, image: object) -> torch.Tensor:
    """Raise unless ``image`` is a floating-point ``(B, C, H, W)`` tensor."""
    check_tensor(name, image)
    check_shape(name, image, ("B", "C", "H", "W"))
    return image


def check_kernel(kernel: object, image: torch.Tensor, image_name: str = "image") -> torch.Tensor:
    """Raise unless ``kernel`` is ``(B or 1, 1, k, k)`` with odd ``k``, matching ``image``'s batch, dtype, device."""
    check_tensor("kernel", kernel)
    check_shape("kernel", kernel, ("B", 1, "k", "k"))
    check_same_device_dtype((image_name, image), ("kernel", kernel))
    if kernel.shape[0] not in (1, image.shape[0]):
        raise ValueError(f"kernel must have batch size 1 or {image.shape[0]}, got {kernel.shape[0]}")
    if kernel.shape[-1] % 2 == 0:
        raise ValueError(f"kernel must have odd sizes, got {tuple(kernel.shape[-2:])}")
    return kernel
