"""The restoration methods, in one registry: ``make_restorer(name, …)`` serves ``imuedge-eval`` and ``imuedge-deblur``.

Every method is a *restorer*, ``restore(blurred (B, 1, h, w), kernel (B, 1, k, k)) → (B, 1, h, w)``:
the same interface for a training-free baseline, the shipped model and any ``imuedge-train``
checkpoint (ours or a competitor). A new inference method is one builder in :data:`RESTORERS`.
This module imports torch only when a restorer is built, so the console commands check a
method's name before loading anything.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from imuedge._checks import check_choice

if TYPE_CHECKING:
    import torch

Restorer = Callable[["torch.Tensor", "torch.Tensor"], "torch.Tensor"]


def _blurred(options: dict, **_: Any) -> Restorer:
    return lambda blurred, kernel: blurred


def _wiener(options: dict, fast_fft: bool = False, **_: Any) -> Restorer:
    from imuedge.baselines import wiener_deconv

    options.setdefault("fast_fft", fast_fft)
    return lambda blurred, kernel: wiener_deconv(blurred, kernel, **options)


def _fstep(options: dict, fast_fft: bool = False, **_: Any) -> Restorer:
    # The TLS network's own first step with no network: eq. (9) with z = u = 0 (f⁰ of TLSDeblur).
    from imuedge.deconv import fft_deconv

    options = {"lam": 0.5, **options}
    options.setdefault("fast_fft", fast_fft)
    return lambda blurred, kernel: fft_deconv(blurred, kernel, **options)


def _hyper_laplacian(options: dict, fast_fft: bool = False, **_: Any) -> Restorer:
    from imuedge.baselines import hyper_laplacian_deconv

    options.setdefault("fast_fft", fast_fft)

    def restore(blurred: torch.Tensor, kernel: torch.Tensor, clipped: torch.Tensor | None = None) -> torch.Tensor:
        return hyper_laplacian_deconv(blurred, kernel, clipped=clipped, **options)

    restore.takes_clipped = True  # its data term can leave clipped pixels one-sided (real photos)
    return restore


def _trained(
    options: dict,
    checkpoint: str | None = None,
    checkpoint_overrides: Mapping | None = None,
    max_kernel: int | None = None,
    fast_fft: bool = False,
    fuse_batch_norm: bool = False,
    device: str = "cpu",
    **_: Any,
) -> Restorer:
    import torch

    from imuedge.checkpoints import is_tls, read_checkpoint, tls_hparams, tls_network
    from imuedge.paths import existing_checkpoint

    path = existing_checkpoint(checkpoint)  # a path, or the name of a shipped model
    stored = read_checkpoint(path)
    overrides = dict(checkpoint_overrides or {})
    if is_tls(stored):
        # Ours needs only its network (no Lightning import); real photos change its f-steps.
        network = dict(tls_hparams(stored, **overrides).get("overrides") or {})
        if fast_fft:
            network["fast_fft"] = True
        # The f-steps' padding must hold the largest kernel's half-width, or its blur wraps around.
        padding = network.get("padding")
        if max_kernel is not None and padding is not None and padding < max_kernel // 2 + 1:
            network["padding"] = max_kernel // 2 + 1
        module = tls_network(stored, **{**overrides, "overrides": network})
    else:
        from imuedge.lit import checkpoint_class

        cls = checkpoint_class(stored, f"checkpoint {str(path)!r}")
        module = cls._load_stored(path, stored, map_location="cpu", **overrides).eval()  # read once
    if fuse_batch_norm:
        from imuedge.nets import fuse_batch_norm as fuse

        fuse(module)
    module = module.to(device)

    def restore(blurred: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return module(blurred.float(), kernel.float())[-1].to(blurred.dtype)

    return restore


def _shipped(options: dict, **settings: Any) -> Restorer:
    return _trained(options, **{**settings, "checkpoint": "small"})


#: Method name → builder ``(options, **settings) → restorer``; the settings are those of
#: :func:`make_restorer` after ``options``, and a builder ignores those it does not use.
RESTORERS: dict[str, Callable[..., Restorer]] = {
    "blurred": _blurred,
    "wiener": _wiener,
    "hl": _hyper_laplacian,
    "fstep": _fstep,  # training-free: the regularised FFT deconvolution of TLSDeblur's f⁰
    "tls": _shipped,  # the shipped small model (imuedge.pretrained)
    "checkpoint": _trained,  # any imuedge-train checkpoint, or a shipped model's name
}
#: Rows of ``imuedge-eval``: every restorer and the sharp image (:func:`imuedge.evaluation.make_method`).
EVAL_METHODS = ("sharp", *RESTORERS)
#: Methods of ``imuedge-deblur``.
REAL_METHODS = tuple(RESTORERS)
#: The restorers that need no trained weights (``imuedge-predict --method``).
TRAINING_FREE_METHODS = tuple(name for name in RESTORERS if name not in ("tls", "checkpoint"))


def make_restorer(
    method: str,
    options: Mapping[str, Any] | None = None,
    checkpoint: str | None = None,
    checkpoint_overrides: Mapping[str, Any] | None = None,
    max_kernel: int | None = None,
    fast_fft: bool = False,
    fuse_batch_norm: bool = False,
    device: str = "cpu",
) -> Restorer:
    """``restore(blurred (B, 1, h, w), kernel (B, 1, k, k)) → (B, 1, h, w)`` for a method of :data:`RESTORERS`.

    Args:
        method: ``blurred`` (the input), ``wiener``, ``hl`` (hyper-Laplacian), ``fstep`` (the
            training-free regularised FFT deconvolution that starts the TLS network, λ 0.5 unless
            ``options`` say), ``tls`` (the shipped small model, :func:`imuedge.pretrained`) or
            ``checkpoint``.
        options: keyword arguments of the baseline (``wiener_deconv``, ``hyper_laplacian_deconv``,
            :func:`imuedge.deconv.fft_deconv` for ``fstep``, e.g. ``{"lam": 0.5}``).
        checkpoint: for ``checkpoint``: any ``imuedge-train`` checkpoint, or a shipped model's name.
        checkpoint_overrides: stored hyperparameters to replace (:func:`imuedge.lit.load_module`),
            e.g. ``{"final_sigma": 10}`` for IRCNN.
        max_kernel: the largest kernel support the restorer will see (real photos): ours' f-step
            padding becomes at least ``max_kernel // 2 + 1``. ``None``: the stored padding.
        fast_fft: pad ours' and Wiener's Fourier solves to a fast FFT size (tile crops of real
            photos have sizes such as 398 = 2 × 199, whose FFT is 2–3 × slower;
            :func:`imuedge.deconv.fft_deconv`). Off for the benchmark rows, whose committed scores
            were made without it.
        fuse_batch_norm: fold a trained network's batch norms into its convolutions
            (:func:`imuedge.nets.fuse_batch_norm`; the same outputs up to float rounding, about a
            tenth faster). Off for the benchmark rows, on for real photos.
        device: where a trained network runs (the training-free methods run where their inputs are).

    Examples:
        >>> import torch
        >>> restore = make_restorer("wiener", {"nsr": 0.01})
        >>> restore(torch.rand(2, 1, 32, 32), torch.full((2, 1, 5, 5), 1 / 25)).shape
        torch.Size([2, 1, 32, 32])
    """
    check_choice("method", method, list(RESTORERS))
    settings = {
        "checkpoint": checkpoint,
        "checkpoint_overrides": checkpoint_overrides,
        "max_kernel": max_kernel,
        "fast_fft": fast_fft,
        "fuse_batch_norm": fuse_batch_norm,
        "device": device,
    }
    return RESTORERS[method](dict(options or {}), **settings)
