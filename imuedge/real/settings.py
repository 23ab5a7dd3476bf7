"""The ``imuedge-deblur`` settings a calibration file may carry, checked without torch (cheap to import)."""

from __future__ import annotations

import math
from collections.abc import Mapping

from imuedge._checks import check_int, check_number, check_odd_size

#: ``imuedge-deblur`` settings that a calibration file may set for its captures (its ``deblur:``
#: section), with the defaults used when neither it nor the command line sets them. ``auto``
#: kernel support: the largest blur the log predicts (:func:`fitting_kernel_size`); ``auto``
#: offset tiles: the kernel support rounded up to a multiple of 32, at least 128. ``offset_prior``:
#: the offset used when the frames do not pin it down (``None``: the centre of ``offset_search``).
#: ``search_frames``: the most frames the offset, gyro-scale and refinement searches score, spread
#: evenly over the frames asked for (a clip's offset is one number: a few dozen frames pin it as
#: well as hundreds, at a few seconds each; every frame is still deblurred); 0: all of them.
#: ``passthrough_px``: a frame whose predicted blur at the photo's size is under this is written as
#: stored (0: never). ``deconvolve_at``: where the frames are deconvolved once the motion is
#: known: ``bands`` (the default: the working scale's output for the coarse band and the photo's
#: size for the fine one; on the full-size twins told the gyro gain × 1.1, SHIELD 21.57 dB and edge
#: F 0.32 / 0.46 at σ 1 / 2 against the working scale's 21.55 and 0.18 / 0.40, MARS 32.39 and
#: 0.89 / 0.94 against 31.74 and 0.89 / 0.94), ``native`` (the photo's own size, kernels drawn
#: there), ``working`` (the working scale's correction added to the photo), ``auto``: native for
#: the training-free methods whose blur at the photo's size fits ``native_max_kernel`` px. ``fallback``:
#: ``blurred`` keeps the input for a frame whose output repeats its edges more than the input does
#: (:mod:`imuedge.real.echoes`); ``none`` flags it only. ``response``: the
#: frames' transfer curve, undone before deblurring (the blur adds light) and applied again after;
#: ``linear`` (deblur the stored values) by default: on the twins of both captures, decoding sRGB
#: first cost HL 0.4 and 1.8 dB (docs/real-photos.md), and the learned network was trained on blur
#: of stored values. ``check_axes``: refuse axes that register consecutive frames worse than with
#: another signed permutation of them (:func:`imuedge.real.consistency.check_axes_against_frames`).
DEBLUR_SETTINGS: dict[str, object] = {
    "scale": 0.5,
    "kernel_size": "auto",
    "grid": [3, 4],
    "offset_search": [-0.02, 0.07],
    "offset_step": 0.002,
    "offset_prior": None,
    "offset_tile_size": "auto",
    "response": "linear",
    "rectify": True,
    "refine": "none",
    "refine_criterion": "spectra",
    "clipped_reach": 0,
    "clipped_data": "bound",
    "flat_keep": 0,
    "passthrough_px": 1.0,
    "search_frames": 24,
    "deconvolve_at": "bands",
    "native_max_kernel": 151,
    "fallback": "none",
    "check_axes": True,
    "kernel_fit": "image",
    "kernel_fit_prior": 1.0,
}

#: Transfer curves of stored frames (:mod:`imuedge.real.response`); a number is a pure gamma.
RESPONSES = ("srgb", "linear")


def check_deblur_settings(settings: Mapping, source: str = "imuedge-deblur") -> None:
    """The settings of :data:`DEBLUR_SETTINGS` in ``settings``; ``None`` = unset, ``auto`` where allowed."""
    if settings.get("kernel_size") not in (None, "auto"):
        check_odd_size("kernel_size", settings["kernel_size"])
    if settings.get("offset_tile_size") not in (None, "auto"):
        check_int("offset_tile_size", settings["offset_tile_size"], 16)
    if settings.get("scale") is not None:
        check_number("scale", settings["scale"])
        if float(settings["scale"]) > 1:  # the frames brought down for the searches, never up
            raise ValueError(f"scale must be in (0, 1], got {settings['scale']} ({source})")
    if settings.get("offset_prior") is not None:
        check_number("offset_prior", settings["offset_prior"], -math.inf)
    if settings.get("offset_step") is not None:
        check_number("offset_step", settings["offset_step"])
    for name in ("rectify", "check_axes"):
        if settings.get(name) not in (None, True, False):
            raise ValueError(f"{name} must be true or false, got {settings[name]!r} ({source})")
    if settings.get("flat_keep") is not None:
        check_number("flat_keep", settings["flat_keep"], inclusive=True)
    if settings.get("passthrough_px") is not None:
        check_number("passthrough_px", settings["passthrough_px"], inclusive=True)
    if settings.get("search_frames") is not None:
        check_int("search_frames", settings["search_frames"], 0)
    if settings.get("clipped_data") not in (None, "bound", "exact"):
        raise ValueError(f"clipped_data must be bound or exact, got {settings['clipped_data']!r} ({source})")
    if settings.get("clipped_reach") is not None:
        check_int("clipped_reach", settings["clipped_reach"], 0)
    if settings.get("refine") not in (None, "none", "burst", "frame"):
        raise ValueError(f"refine must be none, burst or frame, got {settings['refine']!r} ({source})")
    if settings.get("deconvolve_at") not in (None, "auto", "bands", "native", "working"):
        raise ValueError(
            f"deconvolve_at must be auto, bands, native or working, got {settings['deconvolve_at']!r} ({source})"
        )
    if settings.get("native_max_kernel") is not None:
        check_int("native_max_kernel", settings["native_max_kernel"], 3)
    if settings.get("fallback") not in (None, "none", "blurred"):
        raise ValueError(f"fallback must be none or blurred, got {settings['fallback']!r} ({source})")
    if settings.get("kernel_fit") not in (None, "none", "image"):
        raise ValueError(f"kernel_fit must be none or image, got {settings['kernel_fit']!r} ({source})")
    if settings.get("kernel_fit_prior") is not None:
        check_number("kernel_fit_prior", settings["kernel_fit_prior"], inclusive=True)
    if settings.get("refine_criterion") not in (None, "spectra", "echoes"):
        raise ValueError(f"refine_criterion must be spectra or echoes, got {settings['refine_criterion']!r} ({source})")
    response = settings.get("response")
    gamma = isinstance(response, (int, float)) and not isinstance(response, bool) and response > 0
    if response is not None and response not in RESPONSES and not gamma:
        raise ValueError(f"response must be srgb, linear or a gamma > 0, got {response!r} ({source})")
    grid = settings.get("grid")
    if grid is not None:
        if len(grid) != 2:
            raise ValueError(f"grid must be [rows, columns], got {list(grid)} ({source})")
        for count in grid:
            check_int("grid", count, 1)
    search = settings.get("offset_search")
    if search is not None and (len(search) != 2 or not float(search[1]) > float(search[0])):
        raise ValueError(f"offset_search must be [low, high] seconds with low < high, got {list(search)} ({source})")
