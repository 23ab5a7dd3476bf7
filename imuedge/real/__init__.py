"""Real photos with real IMU logs: calibration, tiled rolling-shutter deblurring, burst consistency.

The pipeline behind ``imuedge-deblur`` (:mod:`imuedge.cli.deblur`), one module per step, every
name importable from here (on first use: importing the package stays cheap):

1. :mod:`imuedge.real.calibration`: :class:`Calibration` (a small YAML file per device) gives the
   intrinsics at the resolution they were measured at, the crop the frames show of it, the IMU →
   camera axis mapping, the rolling-shutter readout, the lens distortion and the capture's
   ``imuedge-deblur`` settings (:mod:`imuedge.real.settings`); :meth:`Calibration.intrinsics`
   rescales the intrinsics to a working size.
2. :mod:`imuedge.real.rolling`: each readout line's exposure, the gyro's rotation track, the
   kernels of a grid of tiles, and the seamless blend of per-tile results.
3. :mod:`imuedge.real.time_offset`: the camera–IMU time offset and the gyro scale that make the
   tiles' kernels explain the frames' blur, each with an interval and "not observable" when the
   curve does not pin it down.
4. :mod:`imuedge.real.deblur`: :func:`deblur_frame` deblurs one frame in tiles with the method's
   restorer (:func:`make_restorer`) and the kernel the gyroscope predicts for each tile.
5. :mod:`imuedge.real.consistency`: :func:`burst_consistency` scores a deblur without ground
   truth: consecutive frames see the same scene through different blur; after warping one onto the
   other, a correct deblur makes them agree better than the blurred frames do (NCC of the overlap,
   and the boundary benchmark's F of one frame's Canny edges against the other's). The warp is
   :func:`register_frames`, estimated once from the *blurred* frames (OpenCV: phase correlation,
   then ECC), so every method of a capture is scored under one registration that none of its
   settings changes; :func:`compare_with_blurred` gives each method's gain over the pairs with a
   bootstrap interval.
6. :mod:`imuedge.real.refine`: the offset, gyro scale, bias, exposure and readout checked against
   the frames' blur, each with an interval or "not observable" (``refine=burst`` / ``frame``);
   :mod:`imuedge.real.echoes` scores a frame's echoes (edges repeated by blur, ghosts or ringing),
   the verdict of a run and the refinement's second criterion.
7. :mod:`imuedge.real.capture`: :func:`deblur_capture`, the whole run of ``imuedge-deblur`` on a
   capture folder or a photo with its log, as library steps with typed results
   (:class:`~imuedge.real.capture.DeblurRequest`, ``load_frames``, ``estimate_motion``,
   ``deblur_frames``, ``score_burst``, ``make_report``); what each frame writes is
   :mod:`imuedge.real.outputs`.
8. Video clips: :mod:`imuedge.real.video` decodes a clip's frames with their timestamps (PyAV)
   and writes a deblurred clip with the same ones; :mod:`imuedge.real.footage` makes a clip a
   capture (frame timing from the timestamps, the gyro and exposures from its telemetry);
   :mod:`imuedge.real.frame_store` reads frames on demand with a bounded cache;
   :mod:`imuedge.real.selection` parses ``frames=`` (indices, ranges, steps).

The log readers (DeepGyro, MARS logger, Gyroflow ``.gcsv``, CSV) are in :mod:`imuedge.imu.io`, frame timing in
:mod:`imuedge.imu.timing`.
"""

from imuedge._lazy import lazy_exports

_EXPORTS = {
    "imuedge.real.settings": ["DEBLUR_SETTINGS", "check_deblur_settings"],
    "imuedge.real.calibration": ["Calibration", "read_frame", "luminance"],
    "imuedge.methods": ["REAL_METHODS", "make_restorer"],  # the one registry of methods, shared with imuedge-eval
    "imuedge.real.deblur": ["deblur_frame", "frame_kernels", "fitting_kernel_size"],
    "imuedge.real.consistency": [
        "frame_homography",
        "register_frames",
        "compare_with_blurred",
        "burst_consistency",
        "ScaleEstimate",
        "estimate_gyro_scale",
        "reference_times",
    ],
    "imuedge.real.time_offset": [
        "estimate_time_offset",
        "estimate_kernel_scale",
        "OffsetEstimate",
        "KernelScaleEstimate",
    ],
    "imuedge.blur_spectra": ["blur_consistency", "residual_blur"],  # the core's blur score, on frames
    "imuedge.real.capture": [
        "deblur_capture",
        "describe_offset",
        "DeblurRequest",
        "load_frames",
        "estimate_motion",
        "deblur_frames",
        "score_burst",
        "make_report",
    ],
    "imuedge.real.refine": ["refine_motion", "refine_burst", "MotionCorrection"],
    "imuedge.real.video": ["probe_clip", "ClipWriter", "DecodedFrames"],
    "imuedge.real.footage": ["load_clip"],
    "imuedge.real.selection": ["parse_frames", "select_frames"],
    "imuedge.real.echoes": ["echo_score", "tile_echoes"],
    "imuedge.imu.io": ["scale_rates"],  # a log transform, used by every step here
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
