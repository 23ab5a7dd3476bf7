"""The paper's training-patch grid on BSDS500 images (§3.4).

Images are 481 × 321 (portrait ones are transposed first). Along the 321 side there are 4
patch positions (first stride 1, then 32): 0, 1, 33, 65. Along the 481 side there are 60 (first
three strides 1, the fourth 2, then 4): 0, 1, 2, 3, 5, 9, …, 225. 4 × 60 = 240 patches of
256 × 256 per image, 48,000 over the 200 training images; both grids end flush with the border.
"""

from __future__ import annotations

SHORT_SIDE, LONG_SIDE, PATCH = 321, 481, 256


def _offsets(strides: list[int]) -> list[int]:
    positions = [0]
    for stride in strides:
        positions.append(positions[-1] + stride)
    return positions


SHORT_OFFSETS = _offsets([1, 32, 32])  # 4 positions
LONG_OFFSETS = _offsets([1, 1, 1, 2] + [4] * 55)  # 60 positions
PATCHES_PER_IMAGE = len(SHORT_OFFSETS) * len(LONG_OFFSETS)


def patch_location(index: int) -> tuple[int, int, int]:
    """``(image_index, row, col)`` of training patch ``index`` in the landscape-oriented image.

    Patches run image by image; within an image, along the long side fastest.
    """
    if index < 0:
        raise IndexError(f"index must be >= 0, got {index}")
    image, within = divmod(index, PATCHES_PER_IMAGE)
    short, long = divmod(within, len(LONG_OFFSETS))
    return image, SHORT_OFFSETS[short], LONG_OFFSETS[long]
