"""IMU trace → camera poses → homographies (paper eqs. 2–4, Algorithm 1 steps 1–3).

Conventions (shared by the whole package)
-----------------------------------------
* Camera frame: x right, y down, z forward (the optical axis). Gyro rates (rad/s) and
  accelerations (m/s², gravity already removed, as the paper assumes) are measured in this
  frame, i.e. they are body rates of the moving camera.
* Pixel coordinates: ``(x, y)`` = (column, row) with pixel centres on integers, so the centre of
  a ``W × H`` image is ``((W - 1) / 2, (H - 1) / 2)``; this is Kornia's ``align_corners=True``.
* Camera motion: ``Q_t`` is the camera orientation at time ``t`` relative to shutter open
  (it maps camera-``t`` coordinates to camera-0 coordinates) and ``c_t`` the camera centre in
  camera-0 coordinates. A static point with camera-0 coordinates ``X`` has camera-``t``
  coordinates ``R_t X + T_t`` with ``R_t = Q_tᵀ`` and ``T_t = -Q_tᵀ c_t``.
* **Homography direction.** ``H_t = K (R_t + T_t nᵀ / d) K⁻¹`` (eq. 2, ``n = (0, 0, 1)``) maps a
  pixel of the sharp image at shutter open to the pixel where the same scene point (on the
  fronto-parallel plane at depth ``d``) is seen at time ``t``: the *source → destination* matrix
  that :func:`kornia.geometry.transform.warp_perspective` takes. The blurred image is therefore
  ``g(y) = mean_t f(H_t⁻¹ y)``; the paper's eq. (1), ``g(x) = mean_t f(H_t x)``, uses the opposite
  (destination → source) direction for the same symbol. A camera panning to its right
  (positive rate about +y) moves the image content to the left: ``H_t`` maps the principal
  point to ``x = c_x - f tan(ω t)``.
* Integration: the rate is interpolated linearly between samples and integrated exactly per
  substep; the rotation is updated by the exact exponential map (``integration="exp"``) or by
  the paper's first-order update ``I + [dθ]×`` (``"first_order"``, eq. 4 with its sign typo at
  entry (3, 2) corrected), right-multiplied because gyro rates are body rates. The
  acceleration is held at the nearest sample (as in the generator the paper follows), rotated
  into the shutter-open frame and integrated twice with the trapezoidal rule, starting at rest.
"""

from __future__ import annotations

import torch

from imuedge._checks import (
    check_choice,
    check_finite,
    check_int,
    check_same_batch,
    check_same_device_dtype,
    check_shape,
    check_tensor,
)

INTEGRATION_METHODS = ("exp", "first_order")


def skew(vector: torch.Tensor) -> torch.Tensor:
    """Cross-product matrix ``[v]×`` with ``[v]× w = v × w``: ``(..., 3) → (..., 3, 3)``."""
    x, y, z = vector.unbind(-1)
    zero = torch.zeros_like(x)
    rows = (
        torch.stack((zero, -z, y), dim=-1),
        torch.stack((z, zero, -x), dim=-1),
        torch.stack((-y, x, zero), dim=-1),
    )
    return torch.stack(rows, dim=-2)


def _rotations(x: torch.Tensor, y: torch.Tensor, z: torch.Tensor, exact: bool = True) -> torch.Tensor:
    """Rotation matrices ``(..., 3, 3)`` of the rotation vectors with components ``x, y, z`` (each ``(...)``).

    ``exact``: Rodrigues' formula ``cos θ I + (sin θ / θ) [v]× + ((1 − cos θ) / θ²) v vᵀ``, i.e.
    ``matrix_exp([v]×)`` to rounding, with Taylor series below ``θ² = √eps`` (where the closed forms'
    gradients lose accuracy, and at 0 divide by zero); else the first-order ``I + [v]×``. From the
    components, written entry by entry: Kornia's ``axis_angle_to_rotation_matrix`` on ``(..., 3)`` vectors
    was 2.4-3.5 x slower on a kernel batch's 59,000 increments, its arithmetic on 3-wide rows.
    """
    if exact:
        t2 = x * x + y * y + z * z
        small = t2 < torch.finfo(x.dtype).eps ** 0.5
        theta = torch.where(small, 1.0, t2).sqrt()  # no sqrt(0): its gradient is infinite
        half = 0.5 * theta
        sinc_half = half.sin() / half  # (1 - cos θ) / θ² = sinc(θ / 2)² / 2, without cancellation
        a = torch.where(small, 1 - t2 / 6 * (1 - t2 / 20), theta.sin() / theta)
        b = torch.where(small, 0.5 - t2 / 24 * (1 - t2 / 30), 0.5 * sinc_half.square())
        c = torch.where(small, 1 - t2 / 2 * (1 - t2 / 12), theta.cos())
    else:
        a, b, c = 1.0, 0.0, 1.0
    ax, ay, az = a * x, a * y, a * z
    bx, by = b * x, b * y
    bxy, bxz, byz = bx * y, bx * z, by * z
    out = x.new_empty(*x.shape, 9)
    out[..., 0], out[..., 1], out[..., 2] = c + bx * x, bxy - az, bxz + ay
    out[..., 3], out[..., 4], out[..., 5] = bxy + az, c + by * y, byz - ax
    out[..., 6], out[..., 7], out[..., 8] = bxz - ay, byz + ax, c + b * z * z
    return out.unflatten(-1, (3, 3))


def pinhole_intrinsics(
    focal: float | torch.Tensor,
    image_size: tuple[int, int],
    batch_size: int = 1,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
    principal_shift: torch.Tensor | None = None,
) -> torch.Tensor:
    """Intrinsics ``K`` (eq. 3) with the principal point at the image centre, optionally shifted.

    Args:
        focal: focal length in pixels, a float or a ``(B,)`` tensor.
        image_size: ``(H, W)`` of the image.
        batch_size: ``B`` when neither ``focal`` nor ``principal_shift`` gives it.
        principal_shift: ``(B, 2)`` or ``(2,)`` pixels added to the centre (the rotation-centre
            offset of the synthetic data).

    Returns:
        ``(B, 3, 3)`` with ``c_x = (W - 1) / 2 + shift_x`` and ``c_y = (H - 1) / 2 + shift_y``.
    """
    height, width = image_size
    focal = torch.as_tensor(focal, dtype=dtype, device=device).reshape(-1)
    if principal_shift is not None:
        principal_shift = torch.as_tensor(principal_shift, dtype=dtype, device=device).reshape(-1, 2)
        batch_size = max(batch_size, principal_shift.shape[0])
    if focal.numel() == 1:
        focal = focal.expand(batch_size)
    if not bool((focal > 0).all()):
        raise ValueError(f"focal must be > 0, got {focal.tolist()}")
    k = torch.zeros(focal.shape[0], 3, 3, dtype=dtype, device=device)
    k[:, 0, 0] = focal
    k[:, 1, 1] = focal
    k[:, 0, 2] = (width - 1) / 2
    k[:, 1, 2] = (height - 1) / 2
    if principal_shift is not None:
        k[:, :2, 2] += principal_shift
    k[:, 2, 2] = 1
    return k


#: Up to this many items, the products before each block are a Hillis-Steele scan instead of a loop over the
#: blocks: K log2 K products in log2 K calls beat K calls there (B = 1, K = 5,000: 2.5 against 50 ms here;
#: at B = 256, K = 29 the loop is 1.4 x faster).
_SCAN_BATCH = 16


def _block_prefix_products(factors: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Prefix products ``P_j = A_0 A_1 … A_j`` of 3 × 3 factors in blocks, in two parts.

    ``factors (S, B, K, 3, 3)`` holds factor ``A_{S·b + r}`` of item ``i`` at ``[r, i, b]`` (block-major,
    so each step below multiplies contiguous ``(B, K)`` batches). Returns ``(within, leading)``:
    ``within (S, B, K, 3, 3)``, the prefixes inside each block, and ``leading (B, K + 1, 3, 3)``, the
    products of all blocks before each one (``leading[:, 0] = I``, ``leading[:, K] = P_{S·K − 1}``), so
    ``P_{S·b + r} = leading[:, b] @ within[r, :, b]``. About ``N`` products in ``S + K`` calls, where a
    Hillis–Steele scan needs ``N log2 N`` in ``log2 N``: the products are tiny, so the work is what
    costs. For at most ``_SCAN_BATCH`` items the leading products are a scan over the ``K`` blocks
    instead (there the number of calls is what costs). The caller forms only the ``P_j`` it needs.
    """
    inner = [factors[0]]
    for r in range(1, factors.shape[0]):
        inner.append(inner[-1] @ factors[r])
    within = torch.stack(inner)
    batch, blocks = factors.shape[1:3]
    eye = torch.eye(3, dtype=factors.dtype, device=factors.device).expand(batch, 1, 3, 3)
    if batch <= _SCAN_BATCH:
        # Few items, many blocks (a real photo's pose track: 1 item, thousands of poses): the loop below
        # would be thousands of calls on 3 x 3 batches; a Hillis-Steele scan is log2 K calls.
        prefix, offset = within[-1], 1
        while offset < blocks:
            prefix = torch.cat((prefix[:, :offset], prefix[:, :-offset] @ prefix[:, offset:]), dim=1)
            offset *= 2
        return within, torch.cat((eye, prefix), dim=1)
    before = [eye[:, 0]]
    for b in range(blocks):
        before.append(before[-1] @ within[-1, :, b])
    return within, torch.stack(before, dim=1)


def _rate_integral(times: torch.Tensor, rates: torch.Tensor, query: torch.Tensor) -> torch.Tensor:
    """Integral from ``times[:, 0]`` to ``query`` of the linear interpolant of ``rates``.

    ``times (B, T)``, ``rates (B, T, 3)``, ``query (B, N)`` inside the trace → ``(B, 3, N)``: components
    first, because gathers and broadcasts over a 3-wide last dimension are several times slower.
    """
    rates = rates.transpose(1, 2).contiguous()  # (B, 3, T)
    step = times[:, 1:] - times[:, :-1]
    cumulative = torch.cat(
        (
            torch.zeros_like(rates[..., :1]),
            torch.cumsum(0.5 * (rates[..., 1:] + rates[..., :-1]) * step.unsqueeze(1), dim=-1),
        ),
        dim=-1,
    )
    index = (torch.searchsorted(times.contiguous(), query.contiguous(), right=True) - 1).clamp(0, times.shape[1] - 2)
    t0 = torch.gather(times, 1, index)
    h = torch.gather(step, 1, index)
    alpha = ((query - t0) / h).unsqueeze(1)
    idx3 = index.unsqueeze(1).expand(-1, 3, -1)
    w0 = torch.gather(rates, 2, idx3)
    w1 = torch.gather(rates, 2, idx3 + 1)
    partial = h.unsqueeze(1) * (alpha * w0 + 0.5 * alpha**2 * (w1 - w0))
    return torch.gather(cumulative, 2, idx3) + partial


def _nearest_sample(times: torch.Tensor, values: torch.Tensor, query: torch.Tensor) -> torch.Tensor:
    """Values ``(B, T, 3)`` at the sample nearest to each query time ``(B, N)`` → ``(B, N, 3)``."""
    right = torch.searchsorted(times.contiguous(), query.contiguous()).clamp(1, times.shape[1] - 1)
    left = right - 1
    closer_left = (query - torch.gather(times, 1, left)) <= (torch.gather(times, 1, right) - query)
    index = torch.where(closer_left, left, right)
    # Rows of the flattened (B * T, 3) values: one index_select instead of a gather over a 3-wide dim.
    rows = index + times.shape[1] * torch.arange(index.shape[0], device=index.device).unsqueeze(1)
    return values.reshape(-1, 3).index_select(0, rows.reshape(-1)).view(*index.shape, 3)


def _check_trace(
    timestamps: torch.Tensor,
    gyro: torch.Tensor,
    accel: torch.Tensor,
    exposure: torch.Tensor,
    num_poses: int,
    integration: str,
) -> None:
    for name, value in (("timestamps", timestamps), ("gyro", gyro), ("accel", accel), ("exposure", exposure)):
        check_tensor(name, value)
    check_shape("timestamps", timestamps, ("B", "T"))
    check_shape("gyro", gyro, ("B", "T", 3))
    check_shape("accel", accel, ("B", "T", 3))
    check_shape("exposure", exposure, ("B", 2))
    check_same_batch((("timestamps", timestamps), ("gyro", gyro), ("accel", accel), ("exposure", exposure)))
    if gyro.shape[1] != timestamps.shape[1] or accel.shape[1] != timestamps.shape[1]:
        raise ValueError(
            f"gyro and accel must have one sample per timestamp: timestamps has {timestamps.shape[1]}, "
            f"gyro {gyro.shape[1]}, accel {accel.shape[1]}"
        )
    if timestamps.shape[1] < 2:
        raise ValueError(f"timestamps must hold at least 2 samples, got {timestamps.shape[1]}")
    check_same_device_dtype(("gyro", gyro), ("accel", accel))
    for name, value in (("timestamps", timestamps), ("exposure", exposure)):
        if value.device != gyro.device:
            raise TypeError(f"{name} is on {value.device} but gyro is on {gyro.device}")
    for name, value in (("timestamps", timestamps), ("gyro", gyro), ("accel", accel), ("exposure", exposure)):
        check_finite(name, value)
    check_int("num_poses", num_poses, 2)
    check_choice("integration", integration, INTEGRATION_METHODS)
    steps = timestamps[:, 1:] - timestamps[:, :-1]
    if not bool((steps > 0).all()):
        item, sample = (int(v) for v in (steps <= 0).nonzero()[0])
        later, earlier = float(timestamps[item, sample + 1]), float(timestamps[item, sample])
        raise ValueError(
            f"timestamps must be strictly increasing; batch item {item}: sample {sample + 1} ({later} s) "
            f"is not after sample {sample} ({earlier} s)"
        )
    if not bool((exposure[:, 1] > exposure[:, 0]).all()):
        item = int((exposure[:, 1] <= exposure[:, 0]).nonzero()[0])
        raise ValueError(
            f"exposure must be [shutter open, shutter close] with open < close; item {item} is "
            f"{exposure[item].tolist()}"
        )
    t64, e64 = timestamps.double(), exposure.double()
    uncovered = (e64[:, 0] < t64[:, 0]) | (e64[:, 1] > t64[:, -1])
    if bool(uncovered.any()):
        item = int(uncovered.nonzero()[0])
        raise ValueError(
            f"exposure window {e64[item].tolist()} of item {item} is not covered by its timestamps "
            f"[{float(t64[item, 0])}, {float(t64[item, -1])}]; simulate or record a longer IMU trace"
        )


def _check_camera(intrinsics: torch.Tensor, depth: float | torch.Tensor, reference: torch.Tensor):
    check_tensor("intrinsics", intrinsics)
    if intrinsics.dim() == 2:
        intrinsics = intrinsics.unsqueeze(0)
    check_shape("intrinsics", intrinsics, ("B", 3, 3))
    check_same_device_dtype(("gyro", reference), ("intrinsics", intrinsics))
    check_finite("intrinsics", intrinsics)
    batch = reference.shape[0]
    if intrinsics.shape[0] not in (1, batch):
        raise ValueError(f"intrinsics must have batch size 1 or {batch}, got {intrinsics.shape[0]}")
    last_row = intrinsics.new_tensor([0.0, 0.0, 1.0])
    if not bool((intrinsics[:, 2] == last_row).all()):
        raise ValueError("intrinsics must have last row (0, 0, 1)")
    if not bool(((intrinsics[:, 0, 0] > 0) & (intrinsics[:, 1, 1] > 0)).all()):
        raise ValueError("intrinsics must have positive focal lengths K[0, 0] and K[1, 1]")
    if isinstance(depth, torch.Tensor):
        check_tensor("depth", depth)
        depth = depth.to(reference.dtype).reshape(-1)
        if depth.numel() not in (1, batch):
            raise ValueError(f"depth must be a float or a ({batch},) tensor, got shape {tuple(depth.shape)}")
        if depth.device != reference.device:
            raise TypeError(f"depth is on {depth.device} but gyro is on {reference.device}")
        check_finite("depth", depth)
        if not bool((depth > 0).all()):
            raise ValueError(f"depth must be > 0 metres, got {depth.min().item()}")
    else:
        if isinstance(depth, bool) or not isinstance(depth, int | float):
            raise TypeError(f"depth must be a float or a tensor, got {type(depth).__name__}")
        if not depth > 0 or depth == float("inf"):
            raise ValueError(f"depth must be a finite value > 0 metres, got {depth}")
        depth = torch.full((1,), float(depth), dtype=reference.dtype, device=reference.device)
    return intrinsics.expand(batch, 3, 3), depth.expand(batch)


def imu_to_poses(
    timestamps: torch.Tensor,
    gyro: torch.Tensor,
    accel: torch.Tensor,
    exposure: torch.Tensor,
    num_poses: int = 30,
    integration: str = "exp",
    substeps: int = 8,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Camera motion over the exposure (Algorithm 1 steps 1–2).

    Args:
        timestamps: ``(B, T)`` seconds, strictly increasing. Use float64 for clock values far
            from zero (phone timestamps): only differences to the shutter-open time are used,
            and they are formed in float64.
        gyro: ``(B, T, 3)`` rad/s, camera frame.
        accel: ``(B, T, 3)`` m/s², camera frame, gravity removed. Same dtype as ``gyro``.
        exposure: ``(B, 2)`` = [shutter open, shutter close] on the IMU clock, inside the trace.
        num_poses: ``P ≥ 2`` poses spread evenly over the exposure; pose 0 is shutter open.
        integration: ``"exp"`` (exact exponential map) or ``"first_order"`` (paper's eq. 4).
        substeps: integration steps between consecutive poses.

    Returns:
        ``(R, T)``: ``(B, P, 3, 3)`` rotations and ``(B, P, 3)`` translations (metres) with
        ``X_t = R_t X_0 + T_t`` for a static point; ``R_0 = I`` and ``T_0 = 0``.
    """
    _check_trace(timestamps, gyro, accel, exposure, num_poses, integration)
    check_int("substeps", substeps, 1)
    dtype = gyro.dtype
    batch = gyro.shape[0]
    steps = (num_poses - 1) * substeps
    # Relative times are formed in float64: clock values like 1e5 s lose milliseconds in float32.
    open_time = exposure[:, :1].double()
    times = (timestamps.double() - open_time).to(dtype)
    duration = (exposure[:, 1:].double() - open_time).to(dtype)
    fraction = torch.linspace(0, 1, steps + 1, dtype=dtype, device=gyro.device)
    grid = duration * fraction  # (B, N) fine integration grid from shutter open to close
    dt = duration / steps  # (B, 1)

    angle = _rate_integral(times, gyro, grid)
    gaps = num_poses - 1
    # Increments in block-major order (substep, item, pose gap): see _block_prefix_products. Components
    # first and contiguous, so that the rotations' arithmetic runs on contiguous arrays.
    increments = (angle[..., 1:] - angle[..., :-1]).view(batch, 3, gaps, substeps).permute(1, 3, 0, 2)
    factors = _rotations(*increments.contiguous().unbind(0), exact=integration == "exp")
    # Orientation Q_j = A_0 … A_{j-1} (Q_0 = I). In blocks of one pose gap, the products before each block
    # are the poses' orientations; the other Q_j are needed only applied to the acceleration, which is
    # rotated through the block's inner prefix first (matrix-vector products instead of a full product).
    within, orientation = _block_prefix_products(factors)  # (s, B, P - 1, 3, 3), (B, P, 3, 3)
    accel_grid = _nearest_sample(times, accel, grid)  # (B, N + 1, 3)
    inner = within @ accel_grid[:, 1:].view(batch, gaps, substeps, 3).permute(2, 0, 1, 3).unsqueeze(-1)
    rotated = orientation[:, :-1] @ inner.squeeze(-1).permute(1, 2, 3, 0)  # (B, P - 1, 3, s)
    accel_world = torch.cat((accel_grid[:, :1], rotated.transpose(-1, -2).reshape(batch, steps, 3)), dim=1)
    zero = torch.zeros_like(accel_world[:, :1])
    velocity = torch.cat(
        (zero, torch.cumsum(0.5 * (accel_world[:, 1:] + accel_world[:, :-1]), dim=1) * dt.unsqueeze(-1)), 1
    )
    position = torch.cat((zero, torch.cumsum(0.5 * (velocity[:, 1:] + velocity[:, :-1]), dim=1) * dt.unsqueeze(-1)), 1)

    rotation = orientation.transpose(-1, -2)
    translation = -(rotation @ position[:, ::substeps].unsqueeze(-1)).squeeze(-1)
    return rotation, translation


def poses_to_homographies(
    rotation: torch.Tensor,
    translation: torch.Tensor,
    intrinsics: torch.Tensor,
    depth: float | torch.Tensor = 1.0,
) -> torch.Tensor:
    """Eq. (2): ``H_t = K (R_t + T_t nᵀ / d) K⁻¹`` with ``n = (0, 0, 1)``.

    Args:
        rotation: ``(B, P, 3, 3)``; translation: ``(B, P, 3)`` metres (see :func:`imu_to_poses`).
        intrinsics: ``(B, 3, 3)`` or ``(3, 3)`` pixels. depth: float or ``(B,)``, metres, > 0.

    Returns:
        ``(B, P, 3, 3)`` source → destination homographies (module docstring).
    """
    check_tensor("rotation", rotation)
    check_tensor("translation", translation)
    check_shape("rotation", rotation, ("B", "P", 3, 3))
    check_shape("translation", translation, ("B", "P", 3))
    intrinsics, depth = _check_camera(intrinsics, depth, rotation)
    plane = torch.zeros_like(rotation)
    plane[..., :, 2] = translation / depth.view(-1, 1, 1)
    k = intrinsics.unsqueeze(1)
    return k @ (rotation + plane) @ torch.linalg.inv(k)


def imu_to_homographies(
    timestamps: torch.Tensor,
    gyro: torch.Tensor,
    accel: torch.Tensor,
    intrinsics: torch.Tensor,
    exposure: torch.Tensor,
    depth: float | torch.Tensor = 1.0,
    num_poses: int = 30,
    integration: str = "exp",
    substeps: int = 8,
) -> torch.Tensor:
    """IMU trace → per-pose homographies (Algorithm 1 steps 1–3).

    Args:
        timestamps: ``(B, T)`` s, strictly increasing (float64 advised for large clock values).
        gyro: ``(B, T, 3)`` rad/s; accel: ``(B, T, 3)`` m/s² (gravity removed); camera frame.
        intrinsics: ``(B, 3, 3)`` (or ``(3, 3)``), same dtype as ``gyro``.
        exposure: ``(B, 2)`` [shutter open, shutter close] on the IMU clock, inside the trace.
        depth: scene depth in metres, float or ``(B,)``.
        num_poses: ``P ≥ 2``; integration: ``"exp"`` or ``"first_order"``; substeps: per pose gap.

    Returns:
        ``(B, P, 3, 3)`` homographies, pose 0 the identity; each maps a sharp-image pixel to where
        its scene point is seen at that pose (source → destination, as ``warp_perspective``).

    Examples:
        >>> from imuedge.imu import constant_motion_trace
        >>> trace = constant_motion_trace(duration=0.1, gyro=(0.0, 0.2, 0.0))
        >>> k = pinhole_intrinsics(500.0, (256, 256))
        >>> imu_to_homographies(**trace, intrinsics=k).shape
        torch.Size([1, 30, 3, 3])
    """
    rotation, translation = imu_to_poses(timestamps, gyro, accel, exposure, num_poses, integration, substeps)
    return poses_to_homographies(rotation, translation, intrinsics, depth)


def project_points(homographies: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Pixels ``(B, 2)`` (x, y) pushed through every homography ``(B, P, 3, 3)`` → ``(B, P, 2)``."""
    ones = torch.ones_like(points[:, :1])
    mapped = (homographies @ torch.cat((points, ones), dim=1)[:, None, :, None]).squeeze(-1)
    return mapped[..., :2] / mapped[..., 2:]
