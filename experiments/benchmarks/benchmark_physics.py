"""Throughput of the inertial physics core: is it ever the bottleneck of training?

Measures, on this machine and in one run:

* kernels per second at batch 256 (IMU trace → homographies → 65 × 65 kernel) for the default
  windowed warp, the splat cross-check and the literal full-canvas warp of Algorithm 1, and the
  default once more as it was computed before issue 24 (components-last traces,
  ``torch.linalg.matrix_exp`` of every gyro increment, Hillis–Steele prefix products, every
  substep's orientation in full, each pose's 5 × 5 window warped by Kornia's ``warp_perspective``):
  the same kernels to rounding, timed in the same run;
* blurred 256 × 256 patches per second with 30 poses (eq. 1), grayscale and RGB, against a
  uniform 65 × 65 convolution of the same images as the in-run reference.

Targets: ≥ 10,000 kernels/s (issue 24; issue 2 asked 1,000) and ≥ 20 blurred patches/s on 2 cores. Run with
``python experiments/benchmarks/benchmark_physics.py [--threads 2] [--repeats 5]``; the table is printed and
written to ``experiments/results/physics_benchmark.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from contextlib import contextmanager
from pathlib import Path

import torch
from kornia.geometry.transform import warp_perspective
from rich.console import Console
from rich.table import Table

import imuedge.geometry as geometry
import imuedge.kernels as kernels
from imuedge import homography_blur, imu_to_homographies, imu_to_kernel, kernel_blur, pinhole_intrinsics
from imuedge.imu import constant_motion_trace
from imuedge.io import atomic_path, markdown_table

RESULTS = Path(__file__).resolve().parents[1] / "results"
KERNEL_TARGET = 10_000.0  # kernels/s, issue 24


def _hillis_steele(factors: torch.Tensor) -> torch.Tensor:
    prefix, offset = factors, 1
    while offset < prefix.shape[1]:
        prefix = torch.cat((prefix[:, :offset], prefix[:, :-offset] @ prefix[:, offset:]), dim=1)
        offset *= 2
    return prefix


def _poses_before_issue_24(timestamps, gyro, accel, exposure, num_poses=30, integration="exp", substeps=8):
    """``imu_to_poses`` as it was (``integration="exp"`` only): components last, matrix_exp of every
    increment, every Q_j in full."""
    geometry._check_trace(timestamps, gyro, accel, exposure, num_poses, integration)
    batch, steps, dtype = gyro.shape[0], (num_poses - 1) * substeps, gyro.dtype
    open_time = exposure[:, :1].double()
    times = (timestamps.double() - open_time).to(dtype)
    duration = (exposure[:, 1:].double() - open_time).to(dtype)
    grid = duration * torch.linspace(0, 1, steps + 1, dtype=dtype)
    dt = (duration / steps).unsqueeze(-1)
    step = times[:, 1:] - times[:, :-1]
    cumulative = torch.cat(
        (torch.zeros_like(gyro[:, :1]), torch.cumsum(0.5 * (gyro[:, 1:] + gyro[:, :-1]) * step.unsqueeze(-1), dim=1)),
        dim=1,
    )
    index = (torch.searchsorted(times.contiguous(), grid.contiguous(), right=True) - 1).clamp(0, times.shape[1] - 2)
    h = torch.gather(step, 1, index)
    alpha = ((grid - torch.gather(times, 1, index)) / h).unsqueeze(-1)
    idx3 = index.unsqueeze(-1).expand(-1, -1, 3)
    w0, w1 = torch.gather(gyro, 1, idx3), torch.gather(gyro, 1, idx3 + 1)
    angle = torch.gather(cumulative, 1, idx3) + h.unsqueeze(-1) * (alpha * w0 + 0.5 * alpha**2 * (w1 - w0))
    factors = torch.linalg.matrix_exp(geometry.skew(angle[:, 1:] - angle[:, :-1]))
    eye = torch.eye(3, dtype=dtype).expand(batch, 1, 3, 3)
    orientation = torch.cat((eye, _hillis_steele(factors)), dim=1)
    right = torch.searchsorted(times.contiguous(), grid.contiguous()).clamp(1, times.shape[1] - 1)
    closer_left = (grid - torch.gather(times, 1, right - 1)) <= (torch.gather(times, 1, right) - grid)
    nearest = torch.where(closer_left, right - 1, right).unsqueeze(-1).expand(-1, -1, 3)
    accel_world = (orientation @ torch.gather(accel, 1, nearest).unsqueeze(-1)).squeeze(-1)
    zero = torch.zeros_like(accel_world[:, :1])
    velocity = torch.cat((zero, torch.cumsum(0.5 * (accel_world[:, 1:] + accel_world[:, :-1]), dim=1) * dt), 1)
    position = torch.cat((zero, torch.cumsum(0.5 * (velocity[:, 1:] + velocity[:, :-1]), dim=1) * dt), 1)
    rotation = orientation[:, ::substeps].transpose(-1, -2)
    return rotation, -(rotation @ position[:, ::substeps].unsqueeze(-1)).squeeze(-1)


def _kornia_windows(local: torch.Tensor, offsets: torch.Tensor, kernel_size: int) -> torch.Tensor:
    """The "warp" kernel as it was rendered: Kornia's warp_perspective of a 3 x 3 delta patch per pose."""
    batch, poses = offsets.shape[:2]
    radius, size, window = kernel_size // 2, kernel_size + 2 * kernels._MARGIN, kernels._WINDOW
    origin = torch.floor(offsets.detach()) + radius - (window // 2)
    patch = offsets.new_zeros(batch * poses, 1, 3, 3)
    patch[:, :, 1, 1] = 1
    to_canvas = kernels._translation(offsets.new_tensor(radius - 1.0), offsets.new_tensor(radius - 1.0))
    to_window = kernels._translation(-origin[..., 0], -origin[..., 1])
    window_map = (to_window @ local @ to_canvas).reshape(-1, 3, 3)
    windows = warp_perspective(patch, window_map, (window, window), padding_mode="zeros", align_corners=True)
    steps = torch.arange(window)
    row = (origin[..., 1].long() + kernels._MARGIN)[..., None, None] + steps[:, None]
    col = (origin[..., 0].long() + kernels._MARGIN)[..., None, None] + steps[None, :]
    index = (row * size + col).reshape(batch, -1)
    canvas = offsets.new_zeros(batch, size * size).scatter_add(1, index, windows.reshape(batch, -1))
    return kernels._normalised_crop(canvas.view(batch, 1, size, size))


@contextmanager
def kernels_before_issue_24():
    """Kernels as they were computed before issue 24: `_poses_before_issue_24` and `_kornia_windows`."""
    saved = geometry.imu_to_poses, kernels._render_warp_windows
    geometry.imu_to_poses = _poses_before_issue_24
    kernels._render_warp_windows = _kornia_windows
    try:
        yield
    finally:
        geometry.imu_to_poses, kernels._render_warp_windows = saved


def median_seconds(fn, repeats: int) -> float:
    """Median wall time of ``fn`` over ``repeats`` calls after one warm-up call."""
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _shake_batch(batch: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """Random hand-shake traces, exposures 20–100 ms, blur up to ~25 px at f = 500 px."""
    gen = torch.Generator().manual_seed(seed)
    trace = constant_motion_trace(0.1, batch_size=batch)
    trace["gyro"] = 0.15 * torch.randn(trace["gyro"].shape, generator=gen)
    trace["accel"] = 0.2 * torch.randn(trace["accel"].shape, generator=gen)
    close = 0.02 + 0.08 * torch.rand(batch, generator=gen, dtype=torch.float64)
    trace["exposure"] = torch.stack((torch.zeros_like(close), close), dim=1)
    return trace


def run(repeats: int) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    batch = 256
    trace = _shake_batch(batch)
    k = pinhole_intrinsics(500.0, (256, 256), batch_size=batch)

    def add(task: str, variant: str, items: int, seconds: float, reference: float | None, target: float | None):
        rate = items / seconds
        rows.append(
            {
                "task": task,
                "variant": variant,
                "items_per_s": round(rate, 1),
                "ms_per_item": round(1000 * seconds / items, 3),
                "vs_reference": None if reference is None else round(reference / seconds, 2),
                "target_per_s": target,
                "meets_target": None if target is None else rate >= target,
            }
        )

    homography_s = median_seconds(lambda: imu_to_homographies(**trace, intrinsics=k), repeats)
    add("homographies (30 poses)", "imu_to_homographies", batch, homography_s, None, None)
    full_s = median_seconds(lambda: imu_to_kernel(**trace, intrinsics=k, method="warp_full"), max(1, repeats // 2))
    for method in ("warp", "splat"):
        seconds = median_seconds(lambda m=method: imu_to_kernel(**trace, intrinsics=k, method=m), repeats)
        add("kernels 65x65, batch 256", method, batch, seconds, full_s, KERNEL_TARGET)
    with kernels_before_issue_24():
        before = median_seconds(lambda: imu_to_kernel(**trace, intrinsics=k), repeats)
        old = imu_to_kernel(**trace, intrinsics=k)
    difference = float((old - imu_to_kernel(**trace, intrinsics=k)).abs().max())
    label = f"warp before issue 24 (max abs diff {difference:.1e})"
    add("kernels 65x65, batch 256", label, batch, before, full_s, None)
    add("kernels 65x65, batch 256", "warp_full (reference)", batch, full_s, full_s, None)

    single = {name: value[:4] for name, value in trace.items()}
    homographies = imu_to_homographies(**single, intrinsics=k[:4])
    kernels = imu_to_kernel(**single, intrinsics=k[:4])
    for channels, count in ((1, 1), (1, 4), (3, 4)):
        image = torch.rand(count, channels, 256, 256)
        h = homographies[:count]
        reference = median_seconds(lambda i=image, c=count: kernel_blur(i, kernels[:c]), repeats)
        seconds = median_seconds(lambda i=image, h=h: homography_blur(i, h), repeats)
        label = f"blur 256x256, {channels} ch, batch {count}"
        add(label, "homography_blur, 30 poses", count, seconds, reference, 20.0)
        add(label, "kernel_blur 65x65 (reference)", count, reference, reference, None)
    return rows


def write(rows: list[dict[str, object]], threads: int) -> None:
    meta = {
        "threads": threads,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or "unknown",
        "date": time.strftime("%Y-%m-%d"),
    }
    header = ["task", "variant", "items/s", "ms/item", "speed vs reference", "target/s", "meets target"]
    lines = [
        f"# Physics benchmark ({meta['date']}, {threads} threads, torch {meta['torch']}, {meta['machine']})",
        "",
        "`speed vs reference` = reference time / this time, measured in the same run.",
        "",
    ]
    keys = ("task", "variant", "items_per_s", "ms_per_item", "vs_reference", "target_per_s", "meets_target")
    lines += markdown_table(header, ([row[k] for k in keys] for row in rows))
    RESULTS.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS / "physics_benchmark.md") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    with atomic_path(RESULTS / "physics_benchmark.json") as tmp:
        tmp.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads (default 2)")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per case; the median is reported")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rows = run(args.repeats)
    table = Table(title=f"imuedge physics throughput ({args.threads} threads)")
    for column in ("task", "variant", "items/s", "ms/item", "vs reference", "target/s", "ok"):
        table.add_column(column)
    for row in rows:
        cells = [row["task"], row["variant"], row["items_per_s"], row["ms_per_item"], row["vs_reference"]]
        cells += [row["target_per_s"], row["meets_target"]]
        table.add_row(*("" if c is None else str(c) for c in cells))
    Console().print(table)
    write(rows, args.threads)
    print(f"wrote {RESULTS / 'physics_benchmark.md'} and .json")


if __name__ == "__main__":
    main()
