"""``imuedge-deblur``: deblur real photos with the camera's own gyroscope log.

    imuedge-deblur input=../shared/real/deepgyro-shield calibration=experiments/real/deepgyro_shield.yaml \\
        time_offset=auto method=tls kernel_size=201 out=outputs/shield

``input`` is a capture folder (:func:`imuedge.imu.io.load_capture`: the DeepGyro or the MARS
logger layout), one photo with ``imu_log=<file>`` (``.gcsv``, Android ``.txt`` or CSV; not
``imu=``, which is the simulator's config group), ``frame_start_s=`` (first row's exposure start,
camera clock) and ``exposure_s=``, or a video clip (anything FFmpeg reads: each frame timed by its
timestamp, the gyro from a ``.gcsv`` of its name beside it or its embedded telemetry,
:mod:`imuedge.real.footage`; ``frames=0:300:10`` picks frames by index ranges);
``calibration`` a device file (:class:`imuedge.real.Calibration`). The camera–IMU time offset is
estimated from the frames (``time_offset=auto``) or given in seconds, and so may
a gain error of the gyroscope (``gyro_scale=auto``: the factor whose kernels explain the blur,
:func:`imuedge.real.time_offset.estimate_kernel_scale`, reported beside the one that registers
consecutive frames, :func:`imuedge.real.estimate_gyro_scale`).
Every frame the IMU log covers is deblurred in tiles at ``scale`` (rolling shutter: each tile has
its own kernel; the method deblurs the luminance, a Wiener filter the colour differences) and
gets, in ``out``: ``<frame>_deblurred.png`` (colour), ``<frame>_edges.png`` (binary Canny),
``<frame>_edge_probability.png`` and ``<frame>_panel.jpg`` (blurred | kernels drawn on the photo |
deblurred | edges); with ``out=<name>.mp4`` and a clip, the deblurred frames go into that video
instead, losslessly at the input's timestamps, and the rest into the folder ``<name>`` beside it.
``report.json`` holds the offset and the gyro scale with their uncertainties,
the kernels' extents, the method, the timing and the burst consistency of consecutive frames
(blurred and deblurred). Every file is written atomically.
"""

from __future__ import annotations

from omegaconf import DictConfig

from imuedge.cli.errors import hydra_command
from imuedge.cli.settings import check_deblur


def run(cfg: DictConfig) -> dict:
    """Deblur the capture of ``cfg`` (``conf/deblur.yaml``) and write its outputs; returns the report."""
    check_deblur(cfg)
    from imuedge.cli.deblur_job import run as run_job

    return run_job(cfg)


@hydra_command(
    "imuedge-deblur",
    "deblur",
    check=check_deblur,
    interrupted="the frames written so far are complete; report.json was not written",
)
def main(cfg: DictConfig) -> None:
    from imuedge.cli.deblur_job import run as run_job  # the settings are checked: hydra_command

    run_job(cfg)


if __name__ == "__main__":
    main()
