"""The work of ``imuedge-deblur`` (:mod:`imuedge.cli.deblur`), imported only once its inputs are checked.

The run itself is the library's :func:`imuedge.real.capture.deblur_capture`; this adds its summary.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from imuedge.real.capture import CALIBRATION_FALLBACK, deblur_capture, describe_offset, output_folder
from imuedge.real.refine import describe_refinement


def single_frame_scale_hint(report: dict) -> str:
    """A line (or "") for a run whose gyro scale fell back to the calibration's with no pair of frames
    to measure the motion by: one frame of a burst gets the calibration's gain, not the burst's (MARS
    frame 5 alone ran at 1.0 instead of the burst's 1.196, and its door handles came out doubled)."""
    fell_back = report.get("gyro_scale_source") == CALIBRATION_FALLBACK
    if not fell_back or report.get("gyro_scale_registration") is not None or len(report.get("frames", [])) != 1:
        return ""
    return (
        "one frame: no pair of frames to measure the gyro scale by their motion, so the calibration's is used; "
        "for one frame of a burst, give gyro_scale= from a run on the whole burst\n"
    )


def print_summary(report: dict, out: Path) -> None:
    """The lines ``imuedge-deblur`` prints after a run: scale, offset, timing, consistency and its gains."""
    consistency = report["burst_consistency"]
    total = report["timing_s"]["total"]
    print(f"gyro scale {report['gyro_scale']:.3f}; time offset {describe_offset(report)}")
    print(single_frame_scale_hint(report), end="")
    if report.get("motion_refinement"):
        print(describe_refinement(report["motion_refinement"]))
    skipped = report.get("skipped_frames", [])
    note = f"; skipped {len(skipped)} ({', '.join(r['file'] for r in skipped)}: see skipped_frames)" if skipped else ""
    print(f"deblurred {len(report['frames'])} frame(s) with {report['method']} in {total:.0f} s{note}")
    detail, size = report.get("detail_resolution"), report.get("output_size")
    if report.get("deconvolved_at") == "native" and detail and size != detail["working_size"]:
        (h, w), (height, width) = detail["working_size"], size
        print(f"deconvolved at the photos' own {width} x {height}; the searches and scores at {w} x {h}")
    elif report.get("deconvolved_at") == "bands" and detail and size != detail["working_size"]:
        (h, w), (height, width) = detail["working_size"], size
        print(
            f"deconvolved at {w} x {h} for the coarse detail and at the photos' own {width} x {height} for the "
            "fine; the searches and scores at the first"
        )
    elif detail and size != detail["working_size"]:
        (h, w), (height, width) = detail["working_size"], size
        scale = detail["scale"]
        print(f"the sharpening is made at {w} x {h} (scale {scale:g}) and added to the {width} x {height} frames")
    print_verdict(report)
    passed = report.get("passed_through", [])
    if passed and not report.get("echoes_mean"):  # print_verdict names them where some were deblurred
        limit = report["settings"]["passthrough_px"]
        print(f"passed through (predicted blur under {limit:g} px): {len(passed)} of {len(report['frames'])} frame(s)")
    residual = report.get("residual_blur_mean")
    if residual and report["method"] != "blurred":
        print(
            f"residual blur of the gyro kernels (0: none left): blurred {residual['blurred']:.3f}, "
            f"{report['method']} {residual[report['method']]:.3f}; nearer 0 on {report['residual_blur_smaller']} "
            f"of {len(report['frames'])} frame(s)"
        )
    if consistency:
        for name, values in report["burst_consistency_mean"].items():
            print(f"burst consistency {name}: NCC {values['ncc']:.4f}, edge F {values['edge_f']:.4f}")
        for measure, gain in report.get("burst_consistency_gain", {}).items():
            spread = "" if gain["interval"] is None else " [{:+.4f}, {:+.4f}]".format(*gain["interval"])
            pairs = f"{gain['pairs']} pairs"
            print(f"  {measure} gain over blurred {gain['mean']:+.4f}{spread} ({pairs}): {gain['verdict']}")
        for name, values in report.get("prediction_mean", {}).items():
            print(f"next frame predicted by {name}: NCC {values['ncc']:.4f}, detail NCC {values['detail']:.4f}")
        for measure, gain in report.get("prediction_gain", {}).items():
            spread = "" if gain["interval"] is None else " [{:+.4f}, {:+.4f}]".format(*gain["interval"])
            print(f"  prediction {measure} gain over blurred {gain['mean']:+.4f}{spread}: {gain['verdict']}")
    if report.get("output_video"):
        print(f"wrote {report['output_video']} ({len(report['frames'])} frame(s) at their input timestamps)")
    print(f"wrote {output_folder(out) / 'report.json'}")


def print_verdict(report: dict) -> None:
    """One line a person can read: frames sharper by the echoes (:mod:`imuedge.real.echoes`), the burst's edge F."""
    echoes, method = report.get("echoes_mean"), report["method"]
    if not echoes or method == "blurred":
        return
    scored = len(report["frames"]) - len(report.get("passed_through", []))
    change = 100 * (echoes[method] / max(echoes["blurred"], 1e-9) - 1)
    line = (
        f"verdict: sharper on {report['echoes_fewer']} of {scored} frame(s) by the echoes ({change:+.0f} % on average)"
    )
    gain = report.get("burst_consistency_gain", {}).get("edge_f")
    if gain is not None:
        spread = "" if gain["interval"] is None else " [{:+.2f}, {:+.2f}]".format(*gain["interval"])
        line += f"; burst edge F {gain['mean']:+.2f}{spread} ({gain['verdict']})"
    if report.get("worse_than_input"):
        line += f"; flagged worse: frames {report['worse_than_input']}"
    if report.get("passed_through"):
        line += f"; passed through (blur under {report['settings']['passthrough_px']:g} px): {report['passed_through']}"
    print(line)


def run(cfg: DictConfig) -> dict:
    """``imuedge-deblur``'s job: :func:`deblur_capture`, then its summary."""
    report = deblur_capture(cfg)
    print_summary(report, Path(cfg.out))
    return report
