"""Scoring a deblur without ground truth: consecutive frames of a burst, registered, compared.

Also the gyro scale that registers consecutive frames best (:func:`estimate_gyro_scale`).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence

import cv2
import numpy as np
import torch
from kornia.filters import gaussian_blur2d
from kornia.geometry.transform import warp_perspective

from imuedge.edges import CannyEdgeHead
from imuedge.imu.io import CoverageError, IMULog, check_coverage, scale_rates
from imuedge.metrics.align import ncc as correlation
from imuedge.metrics.matching import correspond_pixels
from imuedge.real.calibration import luminance
from imuedge.real.rolling import RotationTrack, frame_blur, reference_time
from imuedge.score_curve import parabola_peak


def frame_homography(log: IMULog, t_from: float, t_to: float, intrinsics: torch.Tensor) -> torch.Tensor:
    """``(3, 3)``: maps a pixel of the view at ``t_from`` to the same scene point's pixel at ``t_to``."""
    span = (min(t_from, t_to), max(t_from, t_to))
    check_coverage(log, span, what="the time between the two frames")
    track = RotationTrack(log, span)
    relative = track.rotation(t_to) @ track.rotation(t_from).T
    return intrinsics @ relative @ torch.linalg.inv(intrinsics)


def register_frames(
    first: torch.Tensor, second: torch.Tensor, iterations: int = 300, min_correlation: float = 0.8
) -> torch.Tensor:
    """``(3, 3)`` float64 homography mapping ``first``'s pixels onto ``second``'s, from the images alone.

    A translation from phase correlation starts OpenCV's ECC maximisation (``MOTION_HOMOGRAPHY``)
    on the luminance. ``ValueError`` when ECC does not converge or the registered frames correlate
    less than ``min_correlation`` (frames that do not show the same scene).
    """
    a = luminance(first)[0, 0].float().numpy()
    b = luminance(second)[0, 0].float().numpy()
    window = cv2.createHanningWindow(a.shape[::-1], cv2.CV_64F)
    (dx, dy), _ = cv2.phaseCorrelate(a.astype(np.float64), b.astype(np.float64), window)
    # ECC's warp maps the template's (second's) pixels into the input (first): start at −shift.
    warp = np.array([[1, 0, -dx], [0, 1, -dy], [0, 0, 1]], np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iterations, 1e-6)
    try:
        correlation, warp = cv2.findTransformECC(b, a, warp, cv2.MOTION_HOMOGRAPHY, criteria, None, 5)
    except cv2.error as error:
        raise ValueError(f"register_frames: ECC did not converge ({str(error).strip().splitlines()[-1]})") from None
    if correlation < min_correlation:
        raise ValueError(f"register_frames: the registered frames correlate {correlation:.2f} < {min_correlation}")
    return torch.from_numpy(np.linalg.inv(warp.astype(np.float64)))


def compare_with_blurred(
    rows: list[dict], name: str, resamples: int = 2000, level: float = 0.95, measures=("ncc", "edge_f")
) -> dict:
    """Mean gain of ``name`` over ``"blurred"`` across pairs of frames, with a bootstrap interval.

    ``rows`` are per-pair ``{"blurred": {...}, name: {...}}`` of :func:`burst_consistency`. For each
    of ``measures`` (by default ``ncc``, ``edge_f``): ``mean`` of ``name − blurred``, ``interval``
    (percentile bootstrap over the pairs at ``level``), and ``verdict``: ``"above blurred"`` or
    ``"below blurred"`` only when the interval excludes 0, else ``"within the spread"`` (also for
    fewer than 2 pairs).
    """
    rng = np.random.default_rng(0)
    result = {}
    for measure in measures:
        gains = np.array([row[name][measure] - row["blurred"][measure] for row in rows])
        if gains.size < 2:
            result[measure] = {
                "mean": float(gains.mean()) if gains.size else float("nan"),
                "interval": None,
                "verdict": "within the spread",
                "pairs": int(gains.size),
            }
            continue
        means = gains[rng.integers(0, gains.size, (resamples, gains.size))].mean(1)
        low, high = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
        verdict = "above blurred" if low > 0 else "below blurred" if high < 0 else "within the spread"
        result[measure] = {
            "mean": float(gains.mean()),
            "interval": [float(low), float(high)],
            "verdict": verdict,
            "pairs": int(gains.size),
        }
    return result


def _warp_onto(first: torch.Tensor, homography: torch.Tensor, border: int) -> tuple[torch.Tensor, np.ndarray]:
    # ``first (1, 1, H, W)`` warped by ``homography``, and the (H, W) mask of the pixels it covers,
    # ``border`` pixels in from the overlap's edge.
    height, width = first.shape[-2:]
    h = homography.to(torch.float32)[None]
    warped = warp_perspective(first, h, (height, width), align_corners=True)
    valid = warp_perspective(torch.ones_like(first), h, (height, width), align_corners=True)[0, 0] > 0.999
    kernel = np.ones((2 * border + 1, 2 * border + 1), np.uint8)
    return warped, cv2.erode(valid.numpy().astype(np.uint8), kernel).astype(bool)


def burst_consistency(
    first: torch.Tensor, second: torch.Tensor, homography: torch.Tensor, border: int = 16
) -> dict[str, float]:
    """Agreement of two frames after warping ``first`` onto ``second`` with ``homography``.

    Args:
        first, second: ``(1, C, H, W)`` frames (deblurred or blurred), in [0, 1].
        homography: ``(3, 3)`` mapping ``first``'s pixels to ``second``'s (:func:`register_frames`
            or :func:`frame_homography`).
        border: pixels of the overlap's edge left out.

    Returns:
        ``{"ncc": …, "edge_f": …, "overlap": …}``: normalised cross-correlation of the grey images
        over the overlap, and the F-measure of ``first``'s binary Canny edges against
        ``second``'s with the boundary benchmark's matching (tolerance 0.75 % of the diagonal),
        both inside the overlap; ``overlap`` is its share of the frame.
    """
    target = luminance(second).float()
    warped, mask = _warp_onto(luminance(first).float(), homography, border)
    if mask.sum() < 100:
        raise ValueError("the two frames barely overlap after warping; check the axes and the time offset")
    ncc = correlation(warped[0, 0].numpy()[mask], target[0, 0].numpy()[mask])
    head = CannyEdgeHead()
    edges_a = head.binary(warped)[0, 0].numpy().astype(bool) & mask
    edges_b = head.binary(target)[0, 0].numpy().astype(bool) & mask
    return {"ncc": ncc, "edge_f": edge_agreement(edges_a, edges_b), "overlap": float(mask.mean())}


def _detail(image: torch.Tensor) -> torch.Tensor:
    # The band that a blur removes first: a difference of Gaussians (σ 1 and 2 px) of the grey frame.
    fine = gaussian_blur2d(image, (7, 7), (1.0, 1.0), border_type="reflect")
    coarse = gaussian_blur2d(image, (13, 13), (2.0, 2.0), border_type="reflect")
    return fine - coarse


def cross_frame_prediction(
    estimate: torch.Tensor,
    observed: torch.Tensor,
    homography: torch.Tensor,
    log: IMULog,
    frames,
    index: int,
    intrinsics: torch.Tensor,
    time_offset: float,
    margin: int = 16,
) -> dict[str, float]:
    """How well one frame's estimate of the sharp scene predicts *another* blurred frame of the burst.

    ``estimate`` (frame a deblurred, or the blurred frame itself, as seen at its reference time) is
    warped onto frame ``index``'s view with ``homography``, blurred there with that frame's own
    rolling-shutter blur (:func:`imuedge.real.rolling.frame_blur`: the kernels of ``log`` and
    ``frames`` at ``time_offset``) and compared with ``observed``, that frame as recorded. A better
    estimate of the scene predicts a frame it was not made from better, and the two frames' noise
    is independent, so a deblur cannot score by keeping its own frame's noise; the blurred frame
    itself, blurred once more with the other frame's kernels, is the baseline of doing nothing.

    Args:
        estimate, observed: ``(1, C, H, W)`` frames in [0, 1] at the working scale of ``intrinsics``.
        homography: ``(3, 3)`` mapping the estimate's pixels to ``observed``'s.
        log, frames, index, intrinsics, time_offset: frame ``index``'s blur, as the run models it.
        margin: pixels left out at the overlap's edge (at least half the kernel support: the blur
            there reaches outside the warped estimate).

    Returns:
        ``{"ncc": …, "detail": …}``: normalised cross-correlation of the prediction and the
        observed frame over the overlap, of the grey images and of their detail band (a difference
        of Gaussians at 1 and 2 px, what a blur removes first).
    """
    warped, mask = _warp_onto(luminance(estimate).float(), homography, margin)
    if mask.sum() < 100:
        raise ValueError("the two frames barely overlap after warping; check the axes and the time offset")
    prediction = frame_blur(warped.double(), log, frames, index, intrinsics, time_offset).float()
    target = luminance(observed).float()
    pairs = {"ncc": (prediction, target), "detail": (_detail(prediction), _detail(target))}
    return {name: correlation(a[0, 0].numpy()[mask], b[0, 0].numpy()[mask]) for name, (a, b) in pairs.items()}


def edge_agreement(edges: np.ndarray, reference: np.ndarray) -> float:
    """F-measure of binary ``edges`` against ``reference`` ``(H, W)``, matched as the boundary benchmark does.

    Precision: the share of ``edges`` matched to a reference pixel within the benchmark's tolerance
    (0.75 % of the diagonal); recall: the share of ``reference`` matched; 0 when neither has any.
    """
    matched_a, matched_b = correspond_pixels(edges, reference)
    precision = matched_a.sum() / max(edges.sum(), 1)
    recall = matched_b.sum() / max(reference.sum(), 1)
    return 0.0 if precision + recall == 0 else float(2 * precision * recall / (precision + recall))


@dataclasses.dataclass(frozen=True)
class ScaleEstimate:
    """Result of :func:`estimate_gyro_scale`."""

    gyro_scale: float
    uncertainty: float
    pairs: tuple[tuple[int, int], ...]
    per_pair: tuple[float, ...]
    scales: tuple[float, ...]
    ncc: tuple[float, ...]  # mean NCC over the pairs at each scale


def registrable_pairs(
    indices, size: tuple[int, int], log: IMULog, capture_frames, time_offset: float
) -> list[tuple[int, int]]:
    """The pairs ``(i, i + 1)`` of ``indices`` the gyro can register: both reference times inside the
    log, with no gap of it between them (:func:`estimate_gyro_scale` scores these)."""
    indices = sorted(indices)
    times = reference_times(capture_frames, indices, size, time_offset)

    def covered(a: int, b: int) -> bool:
        try:
            check_coverage(log, (min(times[a], times[b]), max(times[a], times[b])))
        except CoverageError:
            return False
        return True

    present = set(indices)
    return [(a, a + 1) for a in indices if a + 1 in present and covered(a, a + 1)]


def estimate_gyro_scale(
    images: Mapping[int, torch.Tensor],
    log: IMULog,
    capture_frames,
    intrinsics: torch.Tensor,
    time_offset: float,
    scales: np.ndarray | None = None,
    border: int = 16,
) -> ScaleEstimate:
    """The factor on the angular rates that makes the gyroscope register consecutive frames best.

    Between two frames the camera turns by the integral of its rate; warping one blurred frame onto
    the next with that rotation, scaled by ``s``, aligns them best at the true ``s`` (1 for a
    correct gyroscope gain and focal length; about the angle-to-pixel error otherwise, since both
    enter as their product for rotations about the x and y axes). Blurred frames are used as they
    are: consecutive frames of a burst have similar blur.

    Args:
        images: ``{frame index: (1, C, H, W)}``; pairs ``(i, i + 1)`` present in it, with both
            reference times inside the log, are scored.
        log: gyroscope log in the camera frame.
        capture_frames: the frame timing.
        intrinsics: ``(3, 3)`` at the images' size.
        time_offset: ``camera_time = imu_time + time_offset``.
        scales: candidate factors (default: 0.5 … 2.0 in steps of 0.1, then steps of 0.02 within
            0.1 of the best).
        border: pixels of the overlap's edge left out.

    Returns:
        :class:`ScaleEstimate`: the parabola-refined best factor of the mean NCC, its uncertainty
        (standard error of the per-pair best factors; 0.01 with one pair) and the whole curve.
    """
    indices = sorted(images)
    size = tuple(next(iter(images.values())).shape[-2:])
    times = reference_times(capture_frames, indices, size, time_offset)
    pairs = registrable_pairs(indices, size, log, capture_frames, time_offset)
    if not pairs:
        raise ValueError(f"estimate_gyro_scale needs two consecutive frames inside the IMU log, got frames {indices}")
    greys = {index: luminance(images[index]).float() for index in indices}

    def curve(candidates: np.ndarray) -> np.ndarray:
        ncc = np.zeros((len(pairs), len(candidates)))
        for row, (a, b) in enumerate(pairs):
            target = greys[b][0, 0].numpy()
            for column, scale in enumerate(candidates):
                homography = frame_homography(scale_rates(log, float(scale)), times[a], times[b], intrinsics)
                warped, mask = _warp_onto(greys[a], homography, border)
                ncc[row, column] = correlation(warped[0, 0].numpy()[mask], target[mask]) if mask.sum() > 100 else -1.0
        return ncc

    if scales is None:
        coarse = np.round(np.arange(0.5, 2.0 + 1e-9, 0.1), 4)
        best = coarse[int(np.argmax(curve(coarse).mean(0)))]
        scales = np.round(np.arange(best - 0.1, best + 0.1 + 1e-9, 0.02), 4)
    scales = np.asarray(scales, dtype=float)
    ncc = curve(scales)
    per_pair = [parabola_peak(scales, ncc[row]) for row in range(len(pairs))]
    spread = float(np.std(per_pair, ddof=1) / np.sqrt(len(pairs))) if len(pairs) > 1 else 0.01
    return ScaleEstimate(
        parabola_peak(scales, ncc.mean(0)),
        max(spread, 0.005),
        tuple(pairs),
        tuple(per_pair),
        tuple(float(v) for v in scales),
        tuple(float(v) for v in ncc.mean(0)),
    )


#: Where :func:`estimate_gyro_scale`'s coarse search ends: a best factor beyond these is at its edge.
REGISTRATION_RANGE = (0.5, 2.0)


def _registration_unread(estimate: ScaleEstimate, max_uncertainty: float = 0.05, min_ncc: float = 0.5) -> str:
    # Why the registration says nothing of the motion ("" when it does): fewer than two pairs,
    # pairs that disagree by more than `max_uncertainty`, frames that do not register (best mean
    # NCC under `min_ncc`: different scenes, or no overlap).
    if len(estimate.pairs) < 2:
        return "one pair of frames"
    if estimate.uncertainty > max_uncertainty:
        return f"the pairs disagree (+-{estimate.uncertainty:.3f})"
    if max(estimate.ncc) < min_ncc:
        return f"the frames do not register (best NCC {max(estimate.ncc):.2f})"
    return ""


def registration_unpinned(estimate: ScaleEstimate, edge: float = 0.1) -> str:
    """Why :func:`estimate_gyro_scale`'s factor is not pinned down ("" when it is): fewer than two
    pairs, pairs that disagree by more than 0.05, frames that do not register (best mean NCC under
    0.5: different scenes, or no overlap), a best within ``edge`` of the search's ends."""
    unread = _registration_unread(estimate)
    if unread:
        return unread
    low, high = REGISTRATION_RANGE
    if not low + edge < estimate.gyro_scale < high - edge:
        return f"the best, {estimate.gyro_scale:.3f}, is at an end of the search [{low:g}, {high:g}]"
    return ""


def registration_warning(estimate: ScaleEstimate, used: float, ratio: float = 1.33) -> str:
    """A warning ("" for none) when consecutive frames move ``ratio`` × more or less than the gyro
    scale ``used`` predicts, the pairs agreeing: the focal length (``fx``, ``image_size``) or the
    gyro's unit is off, and every kernel with it, or the footage was stabilised in the camera (the
    shared GoPro clip, HyperSmooth on, registers at 0.4: its frames are moved, not its blur).
    Frames that do not register say nothing."""
    factor = estimate.gyro_scale / used
    if _registration_unread(estimate) or 1 / ratio <= factor <= ratio:
        return ""
    edge = " or more" if estimate.gyro_scale >= REGISTRATION_RANGE[1] - 0.1 else ""
    return (
        f"warning: consecutive frames move {factor:.2f}x{edge} what the gyro predicts at gyro_scale {used:.3f} "
        f"(registration {estimate.gyro_scale:.3f} +- {estimate.uncertainty:.3f}): check fx/fy and image_size "
        "in the calibration and the gyro's unit, whose errors the kernels share; footage stabilised in the "
        "camera moves less than the camera turns (its blur still follows the gyro)"
    )


def reference_times(capture_frames, indices, image_size: tuple[int, int], time_offset: float) -> dict[int, float]:
    """Reference time (IMU clock) of each frame of ``image_size = (H, W)``: the middle line's mid-exposure."""
    lines = capture_frames.lines(image_size)
    return {index: reference_time(capture_frames, index, lines, time_offset) for index in indices}


def _registered_ncc(first: np.ndarray, second: np.ndarray, homography: np.ndarray, border: int) -> float:
    # NCC of `first` warped by `homography` (OpenCV: the same pixel map as _warp_onto, 2500 of them
    # a check) against `second` over the overlap, `border` px in from its edge; -1 without one.
    height, width = second.shape
    warped = cv2.warpPerspective(
        first, homography, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan
    )
    inside = cv2.erode(np.isfinite(warped).astype(np.uint8), np.ones((2 * border + 1,) * 2, np.uint8)).astype(bool)
    return correlation(warped[inside], second[inside]) if inside.sum() > 100 else -1.0


def _shrunk(image: torch.Tensor, factor: float) -> torch.Tensor:
    if factor >= 1.0:
        return image
    size = tuple(max(8, round(side * factor)) for side in image.shape[-2:])
    return torch.nn.functional.interpolate(image, size=size, mode="area")


def _scaled_intrinsics(intrinsics: torch.Tensor, size: float = 1.0, focal: float = 1.0) -> torch.Tensor:
    # The frame resized by `size` (pixel centres: x' = (x + 1/2) s - 1/2, as Calibration.intrinsics
    # scales them), the focal length then times `focal`.
    scaled = intrinsics.clone()
    scaled[:2, :2] *= size * focal
    scaled[:2, 2] = (intrinsics[:2, 2] + 0.5) * size - 0.5
    return scaled


def _signed_permutations() -> list[np.ndarray]:
    # The 48 ways to map three axes onto three with signs, the identity first.
    found = [np.eye(3)]
    for order in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            matrix = np.zeros((3, 3))
            matrix[range(3), order] = signs
            if not np.array_equal(matrix, np.eye(3)):
                found.append(matrix)
    return found


def _changed_turn(turn: torch.Tensor, change: np.ndarray) -> torch.Tensor:
    # The turn between two frames had the rates been `change @ rates`: exact for a rotation
    # (P R Pᵀ); for a reflection P = −Q the turn about the reversed axis, Q Rᵀ Qᵀ (exact while
    # the axis of the turn holds still between the two frames, nearly so 30–250 ms apart).
    matrix = torch.as_tensor(change, dtype=turn.dtype)
    if np.linalg.det(change) > 0:
        return matrix @ turn @ matrix.T
    return -matrix @ turn.T @ -matrix.T


@dataclasses.dataclass(frozen=True)
class AxisCheck:
    """Result of :func:`check_axes_against_frames`: the mean NCC of the registered pairs with the
    log's camera axes as given (``given``), and of the best of the 47 other signed permutations of
    them (``best``, ``change``: camera rates ``change @`` the given ones); ``better`` whether that
    one registers better beyond the pairs' spread; ``pairs`` how many pairs were scored."""

    given: float
    best: float
    change: tuple[tuple[float, ...], ...]
    better: bool
    pairs: int


def check_axes_against_frames(
    images: Mapping[int, torch.Tensor],
    log: IMULog,
    capture_frames,
    intrinsics: torch.Tensor,
    time_offset: float,
    z: float = 2.0,
    agreeing: float = 0.8,
    registered: float = 0.5,
    gains: Sequence[float] = (0.5, 0.71, 1.0, 1.41, 2.0),
    focals: Sequence[float] = tuple(2 ** (k / 4) for k in range(-8, 9)),
    longest: int = 320,
    most_pairs: int = 6,
    border: int = 8,
) -> AxisCheck | None:
    """Do consecutive frames register better with the gyro's camera axes swapped or reversed?

    A wrong IMU → camera mapping turns the predicted motion the wrong way: the blur is predicted
    mirrored or across itself, and the deblur makes ghosts. Between two frames of a burst the
    camera turns far more than the blur's length, so the frames themselves show the mapping:
    warping each frame onto the next with the log as given, and with each of the 47 other signed
    permutations of its axes, the best registration is the right mapping. Each is scored at its
    best of ``gains`` on the rates, and the given axes and the three best others also at their best
    of ``focals`` on the focal length (¼ to 4 ×; the focal length changes a turn's perspective too:
    fx off by 2 made a reversed roll register better at the given one), on frames shrunk to
    ``longest`` px a side, over at most ``most_pairs`` pairs spread over the burst. The best other
    mapping is ``better`` only when it registers better on a share ``agreeing`` of the pairs that
    tell (NCC apart by over 0.002), on average by more than ``z`` standard errors over all of them
    (and by 0.005 NCC at least), and registers the frames (mean NCC ≥ ``registered``: frames of
    different scenes register with nothing). A rotation too small to be seen about an axis (the
    roll of the MARS capture) decides nothing: there its sign is not observable. ``None`` with
    fewer than two registrable pairs.
    """
    indices = sorted(images)
    size = tuple(next(iter(images.values())).shape[-2:])
    pairs = registrable_pairs(indices, size, log, capture_frames, time_offset)
    if len(pairs) < 2:
        return None
    pairs = [pairs[i] for i in np.unique(np.linspace(0, len(pairs) - 1, most_pairs).round().astype(int))]
    times = reference_times(capture_frames, indices, size, time_offset)
    shrink = min(1.0, longest / max(size))  # a mapping shows at any size; 48 of them are scored
    greys = {index: _shrunk(luminance(images[index]).float(), shrink)[0, 0].numpy() for index in indices}
    intrinsics = _scaled_intrinsics(intrinsics, size=shrink)
    changes = _signed_permutations()
    turns = []  # per pair, per gain: the turn between the two frames (0.5-ms track: not the path within an exposure)
    for a, b in pairs:
        span = (min(times[a], times[b]), max(times[a], times[b]))
        tracks = [RotationTrack(IMULog(log.time, gain * log.gyro, None, log.source), span, 5e-4) for gain in gains]
        turns.append([track.rotation(times[b]) @ track.rotation(times[a]).T for track in tracks])

    def score(row: int, change: np.ndarray, focal_range: Sequence[float]) -> float:
        (a, b), best = pairs[row], -1.0
        for gain, turn in zip(gains, turns[row], strict=True):
            for focal in focal_range if gain == 1.0 else (1.0,):
                k = _scaled_intrinsics(intrinsics, focal=focal)
                homography = (k @ _changed_turn(turn, change) @ torch.linalg.inv(k)).numpy()
                best = max(best, _registered_ncc(greys[a], greys[b], homography, border))
        return best

    ncc = np.array([[score(row, change, (1.0,)) for change in changes] for row in range(len(pairs))])
    top = [0] + [int(i) + 1 for i in np.argsort(-ncc[:, 1:].mean(0))[:3]]
    for column in top:  # the given axes and the three best others at every focal length too
        ncc[:, column] = [score(row, changes[column], focals) for row in range(len(pairs))]
    best = max(top[1:], key=lambda column: ncc[:, column].mean())
    gain = ncc[:, best] - ncc[:, 0]
    spread = gain.std(ddof=1) / np.sqrt(len(pairs))
    # A pair whose frames barely turn about the axes in question says nothing either way (|gain|
    # under 0.002): the share that agrees is counted over the others.
    telling = np.abs(gain) > 0.002
    agrees = telling.sum() >= 2 and (gain[telling] > 0).mean() >= agreeing
    better = bool(agrees and ncc[:, best].mean() >= registered and gain.mean() > max(z * spread, 0.005))
    change = tuple(tuple(float(v) for v in row) for row in changes[best])
    return AxisCheck(float(ncc[:, 0].mean()), float(ncc[:, best].mean()), change, better, len(pairs))
