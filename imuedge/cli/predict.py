"""``imuedge-predict``: deblur a folder of images with their kernels and detect edges.

    imuedge-predict --ckpt run/checkpoints/last.ckpt --images DIR --kernels DIR --out DIR
    imuedge-predict --images DIR --kernels DIR --out DIR        # the shipped pretrained("small")

Each image ``<name>.png|jpg`` in ``--images`` needs a kernel ``<name>.npy`` (a 2-D float array,
odd size; it is normalised to sum 1) in ``--kernels``. Colour images are converted to luminance.
For every image it writes ``<name>_deblurred.png``, ``<name>_edges.png`` (binary Canny of the
output) and ``<name>_edge_probability.png`` into ``--out``, atomically. The kernels can come from
:func:`imuedge.imu_to_kernel` on the phone's IMU log.
"""

from __future__ import annotations

from pathlib import Path

from imuedge.cli.errors import OneLineParser
from imuedge.io import read_gray, read_kernel

__all__ = ["check_inputs", "main", "predict_folder", "read_gray", "read_kernel"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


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


def predict_folder(ckpt: Path, images: Path, kernels: Path, out: Path, device: str = "cpu") -> list[Path]:
    """Deblur every image of ``images`` with its kernel; returns the written deblurred paths.

    Every image and kernel is read and checked (:func:`check_inputs`) before torch and the model
    load and before anything is written, so a bad file stops the run with nothing written.
    """
    files = check_inputs(images, kernels)
    from imuedge.cli.predict_job import predict_files

    return predict_files(ckpt, files, kernels, out, device)


def main(argv: list[str] | None = None) -> None:
    parser = OneLineParser(prog="imuedge-predict", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--ckpt",
        "--model",
        default="small",
        help="an imuedge-train checkpoint (.ckpt), any method, or a shipped model by name (default: small)",
    )
    parser.add_argument("--images", type=Path, required=True, help="folder of blurred images")
    parser.add_argument("--kernels", type=Path, required=True, help="folder of <name>.npy kernels")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    args = parser.parse_args(argv)
    # Checked before torch is imported, so a usage error comes back at once (and nothing is written).
    from imuedge.paths import resolve_checkpoint

    args.ckpt = resolve_checkpoint(args.ckpt)
    if not args.ckpt.is_file():
        parser.error(f"argument --ckpt: {args.ckpt} does not exist")
    try:
        written = predict_folder(args.ckpt, args.images, args.kernels, args.out, args.device)
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    print(f"wrote {len(written)} deblurred images with edges to {args.out}")


if __name__ == "__main__":
    main()
