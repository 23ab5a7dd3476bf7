"""``imuedge-predict``: deblur a folder of images with their kernels and detect edges.

    imuedge-predict --ckpt run/checkpoints/last.ckpt --images DIR --kernels DIR --out DIR
    imuedge-predict --images DIR --kernels DIR --out DIR        # the shipped pretrained("small")
    imuedge-predict --method fstep --options '{"lam": 0.5}' --images DIR --kernels DIR --out DIR   # training-free
    imuedge-predict --method hl --images DIR --kernels DIR --out DIR   # hl, wiener, fstep, blurred: no Lightning

Each image ``<name>.png|jpg`` in ``--images`` needs a kernel ``<name>.npy`` (a 2-D float array,
odd size; it is normalised to sum 1) in ``--kernels``. Colour images are converted to luminance.
For every image it writes ``<name>_deblurred.png``, ``<name>_edges.png`` (binary Canny of the
output) and ``<name>_edge_probability.png`` into ``--out``, atomically. The kernels can come from
:func:`imuedge.imu_to_kernel` on the phone's IMU log.
"""

from __future__ import annotations

import json
from pathlib import Path

from imuedge.cli.errors import OneLineParser
from imuedge.io import read_gray, read_kernel
from imuedge.methods import RESTORERS

__all__ = ["check_inputs", "main", "predict_folder", "read_gray", "read_kernel"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
#: Every restorer of :data:`imuedge.methods.RESTORERS`, ``checkpoint`` first (the default).
PREDICT_METHODS = ("checkpoint", *(name for name in RESTORERS if name != "checkpoint"))


def check_inputs(images: Path, kernels: Path) -> list[Path]:
    """Read and check every image and its kernel (nothing is kept); returns the image files in order."""
    for name, folder in (("--images", images), ("--kernels", kernels)):
        if not folder.is_dir():
            raise FileNotFoundError(f"{name} folder {folder} does not exist")
    files = sorted(p for p in images.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise FileNotFoundError(f"--images folder {images} holds no {'/'.join(IMAGE_SUFFIXES)} file")
    for path in files:
        height, width = read_gray(path).shape[:2]
        size = read_kernel(kernels / f"{path.stem}.npy").shape[-1]
        if size > min(height, width):
            raise ValueError(
                f"kernel file {kernels / f'{path.stem}.npy'} is {size} px wide, larger than its image "
                f"{path} ({width}x{height} px)"
            )
    return files


def predict_folder(
    ckpt: Path | None,
    images: Path,
    kernels: Path,
    out: Path,
    device: str = "cpu",
    method: str = "checkpoint",
    options: dict | None = None,
) -> list[Path]:
    """Deblur every image of ``images`` with its kernel; returns the written deblurred paths.

    Every image and kernel is read and checked (:func:`check_inputs`) before torch and the model
    load and before anything is written, so a bad file stops the run with nothing written.
    """
    files = check_inputs(images, kernels)
    from imuedge.cli.predict_job import predict_files

    return predict_files(ckpt, files, kernels, out, device, method, options)


def main(argv: list[str] | None = None) -> None:
    parser = OneLineParser(prog="imuedge-predict", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--ckpt",
        "--model",
        default="small",
        help="an imuedge-train checkpoint (.ckpt), any method, or a shipped model by name (default: small)",
    )
    parser.add_argument(
        "--method",
        default="checkpoint",
        choices=PREDICT_METHODS,
        help="checkpoint (--ckpt, default), tls (the shipped model) or a training-free method: fstep (TLS f0), "
        "wiener, hl, blurred",
    )
    parser.add_argument("--options", default="{}", help="the training-free method's settings, JSON: '{\"lam\": 0.5}'")
    parser.add_argument("--images", type=Path, required=True, help="folder of blurred images")
    parser.add_argument("--kernels", type=Path, required=True, help="folder of <name>.npy kernels")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    args = parser.parse_args(argv)
    # Checked before torch is imported, so a usage error comes back at once (and nothing is written).
    from imuedge.paths import resolve_checkpoint

    args.ckpt = resolve_checkpoint(args.ckpt)
    if args.method == "checkpoint" and not args.ckpt.is_file():
        parser.error(f"argument --ckpt: {args.ckpt} does not exist")
    try:
        options = json.loads(args.options)
    except ValueError as error:
        parser.error(f"argument --options: not JSON ({error})")
    if not isinstance(options, dict):
        parser.error(f"argument --options: must be a JSON object, got {args.options!r}")
    try:
        written = predict_folder(args.ckpt, args.images, args.kernels, args.out, args.device, args.method, options)
    except (FileNotFoundError, ValueError, TypeError) as error:
        parser.error(str(error))
    print(f"wrote {len(written)} deblurred images with edges to {args.out}")


if __name__ == "__main__":
    main()
