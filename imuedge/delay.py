"""The camera–IMU clock delay, recovered from the blurred image itself.

Convention (the simulator's, :mod:`imuedge.imu.simulator`): the exposure window the camera
reports, mapped to the IMU clock, is the true one delayed by ``t_d``: ``exposure_measured =
exposure + t_d``. The gyro samples that blurred the image are therefore those of ``exposure - d``
for the right ``d``; this module finds that ``d`` without knowing the delay's distribution.

Search. Every candidate ``d`` of a grid over ``search`` gives a kernel: the measured log integrated
over ``exposure - d`` (:func:`delay_kernels`, differentiable in ``d``). Each is scored by how well
it explains the blur of a grid of square tiles of the image, each tile with the kernel of its own
centre (roll and perspective make the blur vary over the frame). Two criteria:

* ``"consistency"`` (default): the correlation of the tiles' ring-whitened log power spectra with
  their kernels' (:func:`imuedge.blur_spectra.spectra_consistency`, the same score as the real-photo
  time offset): a blur's stripes and spectral zeros must sit where the kernel puts them;
* ``"likelihood"``: the Whittle log-likelihood of the tiles' periodograms under a Gaussian image
  whose gradients are white, ``|G|² ~ s |K|² / |D|² + σ²`` (``D`` the finite-difference gradient,
  ``σ²`` read off the highest frequencies, ``s`` fitted per candidate), per frequency averaged.

Only the kernel's *shape* is observable: an image blurred by a shifted kernel is the shifted
image blurred by the kernel, so a constant rotation rate, whose windows all give the same shape,
makes every delay look alike.

Refinement around the best grid point: ``"grid"`` (a grid five times finer over ±1 step and the
vertex of the parabola through the best three) or ``"gradient"`` (L-BFGS on the delay through the
differentiable IMU → kernel path, kept within ±1 step).

Uncertainty. The tiles give a paired spread: a candidate ``d`` is as good as the best ``b`` when
the mean over tiles of ``score(b) − score(d)`` is within ``z`` standard errors of that difference.
The interval is the span of those candidates, widened by half a grid step; the estimate is **not observable** when the
interval reaches either end of the search (a flat curve or a peak at the edge) or covers more than
``max_interval`` of it. Then the delay is still the best candidate, but it means little.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Mapping

import torch
from torch import nn

from imuedge._checks import check_choice, check_image, check_int, check_odd_size, check_tensor
from imuedge.blur_spectra import kernel_power, spectra_consistency, square_tiles, tile_centres, tile_spectra
from imuedge.deconv.fft import spectral_power
from imuedge.geometry import imu_to_homographies, project_points
from imuedge.kernels import kernel_from_homographies
from imuedge.score_curve import parabola_peak, read_score_curve

CRITERIA = ("consistency", "likelihood")
REFINEMENTS = ("grid", "gradient", "none")
_INVALID = float("-inf")


@dataclasses.dataclass(frozen=True)
class DelayEstimate:
    """Result of :func:`estimate_delay` (seconds).

    Attributes:
        delay: the estimate: the log window that blurred the image is ``exposure - delay``.
        delays: the coarse candidates ``(D,)``; ``tile_scores`` ``(tiles, D)`` their scores
            (``-inf`` where a kernel leaves the support); ``curve`` the mean over tiles.
        interval: ``(low, high)`` span of the candidates as good as the best (module docstring).
        observable: False when the interval reaches an end of the search or is too wide.
        reason: why it is not observable ("" when it is).
        kernel: ``(1, 1, k, k)`` kernel of ``center`` at ``delay`` (:func:`delay_kernel`).
        grid_delay: the best coarse candidate (before refinement).
    """

    delay: float
    delays: torch.Tensor
    tile_scores: torch.Tensor
    interval: tuple[float, float]
    observable: bool
    reason: str
    kernel: torch.Tensor
    grid_delay: float

    @property
    def curve(self) -> torch.Tensor:
        """``(D,)`` mean score of every coarse candidate over the tiles (``-inf`` where not scored)."""
        return self.tile_scores.mean(0)


def _as_batch(value: torch.Tensor, dims: int) -> torch.Tensor:
    return value[None] if value.dim() == dims else value


def delay_kernels(
    timestamps: torch.Tensor,
    gyro: torch.Tensor,
    accel: torch.Tensor,
    intrinsics: torch.Tensor,
    exposure: torch.Tensor,
    delays: torch.Tensor,
    centers: torch.Tensor,
    kernel_size: int,
    depth: float = 1.0,
    num_poses: int = 30,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Kernels of one IMU log for every candidate delay and pixel: the log over ``exposure - d``.

    Args:
        timestamps: ``(T,)`` or ``(1, T)`` s; gyro, accel: ``(T, 3)`` or ``(1, T, 3)``: one log.
        intrinsics: ``(3, 3)`` or ``(1, 3, 3)``. exposure: ``(2,)`` or ``(1, 2)``, the reported window.
        delays: ``(D,)`` seconds (differentiable). centers: ``(C, 2)`` pixels (x, y).
        kernel_size: odd support. depth, num_poses: as in :func:`imuedge.imu_to_homographies`.

    Returns:
        ``(kernels (D, C, k, k), fits (D,) bool)``: a candidate whose trajectory leaves the
        support at any centre has ``fits`` False and zero kernels.
    """
    check_tensor("delays", delays)
    check_odd_size("kernel_size", kernel_size)
    timestamps, exposure = _as_batch(timestamps, 1), _as_batch(exposure, 1)
    gyro, accel, intrinsics = _as_batch(gyro, 2), _as_batch(accel, 2), _as_batch(intrinsics, 2)
    count = delays.shape[0]
    windows = exposure.to(delays.dtype) - delays[:, None]
    homographies = imu_to_homographies(
        timestamps.expand(count, -1),
        gyro.expand(count, -1, -1),
        accel.expand(count, -1, -1),
        intrinsics.expand(count, 3, 3),
        windows,
        depth=depth,
        num_poses=num_poses,
    )
    centers = centers.to(homographies)
    tiles = centers.shape[0]
    repeated = homographies.repeat_interleave(tiles, dim=0)  # (D·C, P, 3, 3), centre fastest
    where = centers.repeat(count, 1)
    offsets = project_points(repeated, where) - where[:, None]
    fits = (offsets.detach().abs().amax(dim=(1, 2)) <= kernel_size // 2 - 1).view(count, tiles).all(1)
    kernels = homographies.new_zeros(count * tiles, 1, kernel_size, kernel_size)
    rows = fits.repeat_interleave(tiles)
    if bool(rows.any()):
        kernels = kernels.index_put((rows,), kernel_from_homographies(repeated[rows], where[rows], kernel_size))
    return kernels.view(count, tiles, kernel_size, kernel_size), fits


def delay_kernel(
    timestamps: torch.Tensor,
    gyro: torch.Tensor,
    accel: torch.Tensor,
    intrinsics: torch.Tensor,
    exposure: torch.Tensor,
    delay: float,
    center: torch.Tensor,
    kernel_size: int,
    depth: float = 1.0,
    num_poses: int = 30,
    margin: int = 32,
) -> torch.Tensor:
    """The kernel ``(1, 1, k, k)`` of pixel ``center (2,)`` at one delay, for a fixed support.

    Rendered on a support ``2 · margin`` px wider and cropped to ``kernel_size`` (renormalised):
    a kernel whose trajectory just leaves the support loses its outermost mass instead of failing
    (sensor noise can carry the measured trajectory a few pixels past the true one's). One that
    leaves even the wider support raises ``ValueError``.
    """
    wide = kernel_size + 2 * margin
    kernels, fits = delay_kernels(
        timestamps,
        gyro,
        accel,
        intrinsics,
        exposure,
        torch.tensor([float(delay)], dtype=torch.float64),
        center.reshape(1, 2).double(),
        wide,
        depth=depth,
        num_poses=num_poses,
    )
    if not bool(fits.all()):
        raise ValueError(
            f"the kernel at delay {float(delay):.4f} s leaves kernel_size={kernel_size} by over {margin} px"
        )
    cropped = kernels[:, :, margin : margin + kernel_size, margin : margin + kernel_size]
    total = cropped.sum(dim=(-2, -1), keepdim=True)
    if not bool((total > 0).all()):
        raise ValueError(f"the kernel at delay {float(delay):.4f} s has no mass inside kernel_size={kernel_size}")
    return (cropped / total).to(gyro.dtype)


@dataclasses.dataclass(frozen=True)
class _Tiles:
    """The scored tiles, with what each criterion needs of them (computed once per image)."""

    centers: torch.Tensor  # (C, 2)
    size: int
    spectra: object = None  # "consistency": their TileSpectra
    band: torch.Tensor | None = None  # "likelihood": the frequencies used, (S, S // 2 + 1) bool
    power: torch.Tensor | None = None  # their periodograms in the band, (C, M)
    noise: torch.Tensor | None = None  # noise power per frequency, (C, 1)
    prior: torch.Tensor | None = None  # 1 / |D|² in the band, (M,): white gradients


def _prepare_tiles(blurred: torch.Tensor, grid: tuple[int, int], tile_size: int, criterion: str) -> _Tiles:
    height, width = blurred.shape[-2:]
    size = min(tile_size, height, width)
    size -= size % 2
    tiles, centers = square_tiles(blurred, tile_centres(height, width, *grid), size)
    if criterion == "consistency":
        return _Tiles(centers, size, spectra=tile_spectra(tiles))
    window = torch.hann_window(size, periodic=False, dtype=torch.float64)
    centred = tiles.double() - tiles.double().mean(dim=(-2, -1), keepdim=True)
    power = spectral_power(torch.fft.rfft2(centred[:, 0] * (window[:, None] * window[None, :])))
    power = power / window.square().sum() ** 2
    fy = torch.fft.fftfreq(size, dtype=torch.float64)[:, None]
    fx = torch.fft.rfftfreq(size, dtype=torch.float64)[None, :]
    radius = (fy.square() + fx.square()).sqrt()
    band = (radius >= 0.02) & (radius <= 0.45)
    gradient = 4 * torch.sin(math.pi * fx).square() + 4 * torch.sin(math.pi * fy).square()
    noise = power[:, radius > 0.4].median(dim=1).values[:, None]
    return _Tiles(centers, size, band=band, power=power[:, band], noise=noise, prior=1 / gradient[band])


def _whittle(tiles: _Tiles, kernels: torch.Tensor) -> torch.Tensor:
    # Mean Whittle log-likelihood per frequency, (D, C); the signal scale s profiled on a log grid.
    shape = kernel_power(kernels, tiles.size)[..., tiles.band] * tiles.prior  # (D, C, M)
    values = []
    for log_scale in torch.linspace(-14, 2, 33, dtype=torch.float64).tolist():
        model = math.exp(log_scale) * shape + tiles.noise
        values.append(-(tiles.power / model + model.log()).mean(-1))
    values = torch.stack(values, -1)  # (D, C, scales)
    # The vertex of the parabola through the best scale and its neighbours: a grid in s alone would
    # leave steps in the curve as the best scale jumps.
    best = values.argmax(-1, keepdim=True).clamp(1, values.shape[-1] - 2)
    left, middle, right = (values.gather(-1, best + o)[..., 0] for o in (-1, 0, 1))
    bend = (left - 2 * middle + right).clamp(max=-1e-12)
    return middle - (right - left).square() / (8 * bend)


def _scores(tiles: _Tiles, kernels: torch.Tensor, criterion: str) -> torch.Tensor:
    # (D, C) score of every candidate on every tile.
    count, tile_count = kernels.shape[:2]
    if criterion == "consistency":
        spectra = tiles.spectra
        flat = kernels.reshape(count * tile_count, 1, *kernels.shape[-2:])
        repeated = dataclasses.replace(spectra, whitened=spectra.whitened.repeat(count, 1))
        return spectra_consistency(repeated, flat).view(count, tile_count)
    return _whittle(tiles, kernels)


def _check_search(search: tuple[float, float], step: float) -> None:
    if len(search) != 2 or not float(search[1]) > float(search[0]):
        raise ValueError(f"search must be (low, high) seconds with low < high, got {search}")
    if not step > 0 or step > float(search[1]) - float(search[0]):
        raise ValueError(f"step must be > 0 s and at most the search width, got {step}")


def _check_coverage(timestamps: torch.Tensor, exposure: torch.Tensor, search: tuple[float, float]) -> None:
    first, last = float(timestamps.reshape(-1)[0]), float(timestamps.reshape(-1)[-1])
    low = float(exposure.reshape(-1)[0]) - float(search[1])
    high = float(exposure.reshape(-1)[1]) - float(search[0])
    if low < first or high > last:
        raise ValueError(
            f"search {tuple(search)} s needs the IMU log to cover [{low:.4f}, {high:.4f}] s but timestamps cover "
            f"[{first:.4f}, {last:.4f}] s; narrow the search or pass a longer log"
        )


def estimate_delay(
    blurred: torch.Tensor,
    timestamps: torch.Tensor,
    gyro: torch.Tensor,
    accel: torch.Tensor,
    intrinsics: torch.Tensor,
    exposure: torch.Tensor,
    search: tuple[float, float] = (-0.075, 0.075),
    step: float = 0.005,
    depth: float = 1.0,
    criterion: str = "consistency",
    refine: str = "grid",
    grid: tuple[int, int] = (2, 3),
    tile_size: int = 192,
    kernel_size: int = 129,
    num_poses: int = 30,
    center: torch.Tensor | None = None,
    z: float = 2.0,
    max_interval: float = 0.5,
) -> DelayEstimate:
    """The clock delay whose kernels best explain the blur of one image (module docstring).

    Args:
        blurred: ``(1, 1, H, W)`` or ``(1, H, W)`` grey blurred image.
        timestamps, gyro, accel: the measured IMU log, ``(T,)``, ``(T, 3)`` (or with a batch of 1),
            covering ``exposure - d`` for every ``d`` in ``search``.
        intrinsics: ``(3, 3)``. exposure: ``(2,)`` the window the camera reports, on the log's clock.
        search: ``(low, high)`` candidate delays, seconds. step: coarse grid step, seconds.
        depth: scene depth, metres. criterion: ``"consistency"`` or ``"likelihood"``.
        refine: ``"grid"``, ``"gradient"`` or ``"none"``.
        grid: ``(rows, cols)`` of scored tiles. tile_size: tile side, px (at most the image's).
        kernel_size: odd support of the returned kernel (scoring uses at most the tile's).
        num_poses: poses per exposure. center: ``(2,)`` pixel of the returned kernel (default the
            image centre). z: standard errors of the interval. max_interval: widest interval, as a
            fraction of the search, that is still observable.
    """
    check_choice("criterion", criterion, CRITERIA)
    check_choice("refine", refine, REFINEMENTS)
    _check_search(search, step)
    check_int("tile_size", tile_size, 16)
    check_odd_size("kernel_size", kernel_size)
    blurred = blurred if blurred.dim() == 4 else blurred[None]
    check_image("blurred", blurred)
    if blurred.shape[:2] != (1, 1):
        raise ValueError(f"blurred must be one grey image (1, 1, H, W), got {tuple(blurred.shape)}")
    _check_coverage(timestamps, exposure, search)
    height, width = blurred.shape[-2:]
    tiles = _prepare_tiles(blurred, grid, tile_size, criterion)
    score_size = min(kernel_size, tiles.size - 1)
    log = {"timestamps": timestamps, "gyro": gyro, "accel": accel, "intrinsics": intrinsics, "exposure": exposure}
    common = {"centers": tiles.centers, "kernel_size": score_size, "depth": depth, "num_poses": num_poses}
    low, high = float(search[0]), float(search[1])
    delays = torch.linspace(low, high, int(round((high - low) / step)) + 1, dtype=torch.float64)
    with torch.no_grad():
        kernels, fits = delay_kernels(**log, delays=delays, **common)
        tile_scores = _scores(tiles, kernels, criterion).T.clone()  # (C, D)
    tile_scores[:, ~fits] = _INVALID
    if not bool(fits.any()):
        raise ValueError(f"no candidate delay in {tuple(search)} s gives a kernel inside kernel_size={score_size}")
    valid = fits.numpy()
    reading = read_score_curve(tile_scores.numpy(), valid, z, max_interval)
    best, first, last = reading.best, reading.first, reading.last
    grid_delay = float(delays[best])
    delay = grid_delay
    if refine == "grid" and 0 < best < len(delays) - 1:
        fine = torch.linspace(grid_delay - step, grid_delay + step, 11, dtype=torch.float64)
        with torch.no_grad():
            fine_kernels, fine_fits = delay_kernels(**log, delays=fine, **common)
            fine_scores = _scores(tiles, fine_kernels, criterion).mean(1)
        fine_scores[~fine_fits] = _INVALID
        delay = parabola_peak(fine.numpy(), fine_scores.numpy())
    elif refine == "gradient":
        delay = _refine_by_gradient(tiles, log, common, criterion, grid_delay, step)
    centre = torch.tensor([[(width - 1) / 2, (height - 1) / 2]], dtype=torch.float64) if center is None else center
    with torch.no_grad():
        kernel = delay_kernel(
            **log, delay=delay, center=centre, kernel_size=kernel_size, depth=depth, num_poses=num_poses
        )
    return DelayEstimate(
        delay=float(delay),
        delays=delays,
        tile_scores=tile_scores,
        # The grid resolves no finer than its step: half a step beyond the outermost candidates.
        interval=(min(float(delays[first]) - step / 2, delay), max(float(delays[last]) + step / 2, delay)),
        observable=reading.observable,
        reason=reading.reason,
        kernel=kernel,
        grid_delay=grid_delay,
    )


def _refine_by_gradient(tiles: _Tiles, log: dict, common: dict, criterion: str, start: float, step: float) -> float:
    # L-BFGS on u, delay = start + step · tanh(u): within one coarse step of the grid's best, in float64.
    unit = torch.zeros(1, dtype=torch.float64, requires_grad=True)
    optimizer = torch.optim.LBFGS([unit], lr=1.0, max_iter=10, line_search_fn="strong_wolfe")
    log64 = {k: v.double() if k != "timestamps" else v for k, v in log.items()}

    def objective():
        optimizer.zero_grad()
        if not bool(torch.isfinite(unit).all()):  # a flat curve can send L-BFGS's curvature to 0/0
            raise FloatingPointError
        kernels, fits = delay_kernels(**log64, delays=start + step * torch.tanh(unit), **common)
        loss = -_scores(tiles, kernels, criterion).mean() if bool(fits.all()) else (unit * 0).sum() + 1e3
        loss.backward()
        return loss

    try:
        optimizer.step(objective)
    except FloatingPointError:
        return start
    value = start + step * math.tanh(float(unit.detach()))
    return value if math.isfinite(value) else start


# Options a caller may set; the image, the log and the kernel's pixel come from the data.
_OPTION_NAMES = ("search", "step", "criterion", "refine", "grid", "tile_size", "z", "max_interval")


def estimate_delay_options(options: Mapping) -> dict:
    """Check settings of :func:`estimate_delay` (a config's ``delay_estimator``); returns them as a dict.

    Unknown names and bad values raise ``ValueError`` naming them.
    """
    options = dict(options)
    unknown = sorted(set(options) - set(_OPTION_NAMES))
    if unknown:
        raise ValueError(f"unknown delay_estimator option(s) {unknown}; valid: {list(_OPTION_NAMES)}")
    defaults = inspect.signature(estimate_delay).parameters
    merged = {name: options.get(name, defaults[name].default) for name in _OPTION_NAMES}
    check_choice("delay_estimator.criterion", merged["criterion"], CRITERIA)
    check_choice("delay_estimator.refine", merged["refine"], REFINEMENTS)
    _check_search(tuple(merged["search"]), float(merged["step"]))
    check_int("delay_estimator.tile_size", merged["tile_size"], 16)
    if len(merged["grid"]) != 2 or min(int(v) for v in merged["grid"]) < 1:
        raise ValueError(f"delay_estimator.grid must be (rows, cols) >= 1, got {merged['grid']}")
    if not merged["z"] > 0 or not 0 < merged["max_interval"] <= 1:
        raise ValueError(
            f"delay_estimator.z must be > 0 and max_interval in (0, 1], got {merged['z']}, {merged['max_interval']}"
        )
    return options


class DelayEstimator(nn.Module):
    """Module form of :func:`estimate_delay`, batched: one estimate per image.

    Args: the keyword arguments of :func:`estimate_delay` (``search``, ``step``, ``criterion``, …).

    Shape:
        ``forward(blurred (B, 1, H, W), timestamps (B, T), gyro (B, T, 3), accel (B, T, 3),
        intrinsics (B, 3, 3), exposure (B, 2), depth=1.0)`` → dict with ``delay (B,)``,
        ``interval (B, 2)``, ``observable (B,)`` bool and ``kernel (B, 1, k, k)``; the full
        :class:`DelayEstimate` of each image is kept in ``estimates``.
    """

    def __init__(self, **options):
        super().__init__()
        self.options = estimate_delay_options(options)
        self.estimates: list[DelayEstimate] = []

    def forward(self, blurred, timestamps, gyro, accel, intrinsics, exposure, depth: float = 1.0) -> dict:
        check_image("blurred", blurred)
        self.estimates = [
            estimate_delay(
                blurred[i : i + 1],
                timestamps[i],
                gyro[i],
                accel[i],
                intrinsics[i],
                exposure[i],
                depth=float(depth if not torch.is_tensor(depth) or depth.dim() == 0 else depth[i]),
                **self.options,
            )
            for i in range(blurred.shape[0])
        ]
        return {
            "delay": torch.tensor([e.delay for e in self.estimates], dtype=torch.float64),
            "interval": torch.tensor([e.interval for e in self.estimates], dtype=torch.float64),
            "observable": torch.tensor([e.observable for e in self.estimates]),
            "kernel": torch.cat([e.kernel for e in self.estimates]),
        }

    def extra_repr(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.options.items())
