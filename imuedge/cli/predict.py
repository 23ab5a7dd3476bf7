"""``imuedge-predict``: deblur a folder of images with their kernels and detect edges.

    imuedge-predict --ckpt run/checkpoints/last.ckpt --images DIR --kernels DIR --out DIR

Each image ``<name>.png|jpg`` in ``--images`` needs a kernel ``<name>.npy`` (a 2-D float array,
odd size; it is normalised to sum 1) in ``--kernels``. Colour images are converted to luminance.
For every image it writes ``<name>_deblurred.png``, ``<name>_edges.png`` (binary Canny of the
output) and ``<name>_edge_probability.png`` into ``--out``, atomically. The kernels can come from
:func:`imuedge.imu_to_kernel` on the phone's IMU log.
"""

from __future__ import annotations

from pathlib import Path

from imuedge.cli.errors import OneLineParser


def predict_folder(ckpt: Path, images: Path, kernels: Path, out: Path, device: str = "cpu") -> list[Path]:
    """Deblur every image of ``images`` (:func:`imuedge.cli.predict_job.predict_folder`)."""
    from imuedge.cli.predict_job import predict_folder as predict

    return predict(ckpt, images, kernels, out, device)


def main(argv: list[str] | None = None) -> None:
    parser = OneLineParser(prog="imuedge-predict", description=__doc__.split("\n\n")[0])
    parser.add_argument("--ckpt", type=Path, required=True, help="an imuedge-train checkpoint (.ckpt), any method")
    parser.add_argument("--images", type=Path, required=True, help="folder of blurred images")
    parser.add_argument("--kernels", type=Path, required=True, help="folder of <name>.npy kernels")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    args = parser.parse_args(argv)
    # Checked before torch is imported, so a usage error comes back at once.
    if not args.ckpt.is_file():
        parser.error(f"argument --ckpt: {args.ckpt} does not exist")
    for name, folder in (("--images", args.images), ("--kernels", args.kernels)):
        if not folder.is_dir():
            parser.error(f"argument {name}: folder {folder} does not exist")
    try:
        written = predict_folder(args.ckpt, args.images, args.kernels, args.out, args.device)
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    print(f"wrote {len(written)} deblurred images with edges to {args.out}")


if __name__ == "__main__":
    main()
