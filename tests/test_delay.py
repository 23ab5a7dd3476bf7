"""Camera–IMU delay from the blurred image (imuedge.delay), the measured log around the exposure, and
``kernel_source=recovered`` in the data, the evaluation and the training configs."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy import ndimage

from imuedge import kernel_blur, pinhole_intrinsics
from imuedge.data.deadleaves import dead_leaves
from imuedge.data.synthetic import KERNEL_SOURCES, SyntheticBlurDataset
from imuedge.delay import DelayEstimator, delay_kernels, estimate_delay, estimate_delay_options
from imuedge.geometry import imu_to_homographies
from imuedge.imu import delay_search_radius, extend_measured_log, load_preset, simulate_trace
from imuedge.kernels import kernel_from_homographies

SIZE, FOCAL, RATE = 192, 400.0, 200.0
EXPOSURE = 0.06


def _log(rates) -> dict:
    # A 200 Hz log from -0.2 to 0.3 s with the given rate function of time (rad/s, (T, 3)).
    times = torch.arange(-0.2, 0.3 + 1e-9, 1 / RATE, dtype=torch.float64)
    return {"timestamps": times, "gyro": rates(times), "accel": torch.zeros(len(times), 3, dtype=torch.float64)}


def _shake(times: torch.Tensor) -> torch.Tensor:
    # Hand-shake-like rates (smoothed white noise, fixed seed) that change within an exposure, so
    # the window's position shapes the kernel; sinusoids would make windows mirrored about a rate
    # extremum give the same kernel shape.
    noise = np.random.default_rng(7).standard_normal((len(times), 3))
    smooth = ndimage.gaussian_filter1d(noise, 6.0, axis=0)
    rates = smooth / smooth.std(0) * np.array([0.6, 0.6, 0.1])
    return torch.from_numpy(rates)


def _centre_kernel(log: dict, intrinsics: torch.Tensor, exposure: torch.Tensor) -> torch.Tensor:
    """The log's 65 × 65 kernel of the image centre over ``exposure``, ``(1, 1, 65, 65)``."""
    centre = torch.tensor([[(SIZE - 1) / 2, (SIZE - 1) / 2]], dtype=torch.float64)
    zero = torch.zeros(1, dtype=torch.float64)
    kernel, _ = delay_kernels(
        **log, intrinsics=intrinsics, exposure=exposure, delays=zero, centers=centre, kernel_size=65
    )
    return kernel


def _blurred(log: dict, delay: float, noise: float = 0.005, seed: int = 0):
    """A dead-leaves image blurred by the log over [0, EXPOSURE]; the reported window is delayed by ``delay``."""
    intrinsics = pinhole_intrinsics(FOCAL, (SIZE, SIZE), dtype=torch.float64)[0]
    true_kernel = _centre_kernel(log, intrinsics, torch.tensor([0.0, EXPOSURE]))
    sharp = torch.from_numpy(dead_leaves(SIZE, np.random.default_rng(seed))[0]).double()[None, None]
    generator = torch.Generator().manual_seed(seed)
    blurred = kernel_blur(sharp, true_kernel) + noise * torch.randn(
        sharp.shape, generator=generator, dtype=torch.float64
    )
    reported = torch.tensor([delay, delay + EXPOSURE], dtype=torch.float64)
    return blurred, intrinsics, reported, true_kernel[0]


def _estimate(blurred, log, intrinsics, reported, **options):
    # The search of these synthetic 192² images: ±75 ms, 2 × 2 tiles of 128², 65-px kernels.
    return estimate_delay(
        blurred,
        **log,
        intrinsics=intrinsics,
        exposure=reported,
        search=(-0.075, 0.075),
        grid=(2, 2),
        tile_size=128,
        kernel_size=65,
        **options,
    )


def _ncc(a: torch.Tensor, b: torch.Tensor) -> float:
    a, b = a.flatten() - a.mean(), b.flatten() - b.mean()
    return float(a @ b / (a.norm() * b.norm()))


@pytest.mark.parametrize(
    ("criterion", "refine"), [("consistency", "grid"), ("consistency", "gradient"), ("likelihood", "grid")]
)
@pytest.mark.parametrize("delay", [0.031, -0.018])
def test_a_known_delay_is_recovered_from_the_blurred_image(criterion, refine, delay):
    log = _log(_shake)
    blurred, intrinsics, reported, true_kernel = _blurred(log, delay)
    estimate = _estimate(blurred, log, intrinsics, reported, criterion=criterion, refine=refine)
    assert abs(estimate.delay - delay) < 0.002
    assert estimate.observable and estimate.reason == ""
    assert estimate.interval[0] <= delay <= estimate.interval[1]
    assert estimate.interval[1] - estimate.interval[0] < 0.03
    assert _ncc(estimate.kernel[0, 0], true_kernel[0]) > 0.8
    # The measured window alone (no correction) gives a kernel that is far from the truth.
    reported_kernel = _centre_kernel(log, intrinsics, reported)
    assert _ncc(reported_kernel[0, 0], true_kernel[0]) < _ncc(estimate.kernel[0, 0], true_kernel[0]) - 0.3


def test_a_constant_rotation_rate_makes_the_delay_not_observable():
    # Every window of a constant rate gives the same kernel shape, only moved: the curve is flat.
    log = _log(lambda t: torch.tensor([0.0, 0.5, 0.1], dtype=torch.float64).expand(len(t), 3).clone())
    blurred, intrinsics, reported, _ = _blurred(log, 0.03)
    estimate = _estimate(blurred, log, intrinsics, reported)
    assert not estimate.observable and "end of the search" in estimate.reason
    assert estimate.interval == pytest.approx((-0.0775, 0.0775))
    finite = estimate.curve[torch.isfinite(estimate.curve)]
    assert float(finite.max() - finite.min()) < 1e-6


def test_the_kernel_is_differentiable_in_the_delay():
    log = {key: value[30:60] for key, value in _log(_shake).items()}  # -0.05 … 0.095 s: enough around [0, 0.03]
    intrinsics = pinhole_intrinsics(FOCAL, (64, 64), dtype=torch.float64)[0]
    centre = torch.tensor([[31.5, 31.5]], dtype=torch.float64)
    delays = torch.tensor([0.0123, -0.0071], dtype=torch.float64, requires_grad=True)

    def kernels(d):
        exposure = torch.tensor([0.0, 0.03], dtype=torch.float64)
        kernel, fits = delay_kernels(
            **log, intrinsics=intrinsics, exposure=exposure, delays=d, centers=centre, kernel_size=41, num_poses=6
        )
        assert bool(fits.all())
        return kernel

    assert torch.autograd.gradcheck(kernels, (delays,), eps=1e-7, atol=1e-5, fast_mode=True)
    # Not a constant: moving the window moves the kernel's mass.
    weights = torch.arange(41.0, dtype=torch.float64)
    (gradient,) = torch.autograd.grad((kernels(delays) * weights).sum(), delays)
    assert bool((gradient.abs() > 1.0).all())


def test_delay_kernels_match_the_kernel_of_the_shifted_window():
    # Two routes: a candidate delay d is the window exposure - d.
    log = _log(_shake)
    intrinsics = pinhole_intrinsics(FOCAL, (SIZE, SIZE), dtype=torch.float64)[0]
    centres = torch.tensor([[40.0, 50.0], [150.0, 120.0]], dtype=torch.float64)
    exposure = torch.tensor([0.02, 0.08], dtype=torch.float64)
    kernels, fits = delay_kernels(
        **log,
        intrinsics=intrinsics,
        exposure=exposure,
        delays=torch.tensor([0.01, -0.02], dtype=torch.float64),
        centers=centres,
        kernel_size=65,
    )
    assert bool(fits.all()) and kernels.shape == (2, 2, 65, 65)
    for row, delay in enumerate((0.01, -0.02)):
        homographies = imu_to_homographies(
            log["timestamps"][None], log["gyro"][None], log["accel"][None], intrinsics, (exposure - delay)[None]
        )
        for column in range(2):
            direct = kernel_from_homographies(homographies, centres[column : column + 1], 65)
            torch.testing.assert_close(kernels[row, column], direct[0, 0])


def test_the_module_twin_matches_the_function_per_image():
    log = _log(_shake)
    images, reported = [], []
    for seed, delay in ((0, 0.02), (1, -0.01)):
        blurred, intrinsics, window, _ = _blurred(log, delay, seed=seed)
        images.append(blurred)
        reported.append(window)
    options = {"search": (-0.05, 0.05), "grid": (2, 2), "tile_size": 128, "refine": "none"}
    out = DelayEstimator(**options)(
        torch.cat(images),
        log["timestamps"].expand(2, -1),
        log["gyro"].expand(2, -1, -1),
        log["accel"].expand(2, -1, -1),
        intrinsics.expand(2, 3, 3),
        torch.stack(reported),
    )
    for i in range(2):
        single = estimate_delay(
            images[i], **log, intrinsics=intrinsics, exposure=reported[i], kernel_size=129, **options
        )
        assert float(out["delay"][i]) == pytest.approx(single.delay)
        torch.testing.assert_close(out["kernel"][i], single.kernel[0])
    assert out["delay"].tolist() == pytest.approx([0.02, -0.01], abs=0.005)


def test_bad_searches_and_options_are_named():
    log = _log(_shake)
    blurred, intrinsics, reported, _ = _blurred(log, 0.0)
    with pytest.raises(ValueError, match="narrow the search or pass a longer log"):
        estimate_delay(blurred, **log, intrinsics=intrinsics, exposure=reported, search=(-0.5, 0.5))
    with pytest.raises(ValueError, match="search must be"):
        estimate_delay(blurred, **log, intrinsics=intrinsics, exposure=reported, search=(0.05, -0.05))
    with pytest.raises(ValueError, match="criterion"):
        estimate_delay(blurred, **log, intrinsics=intrinsics, exposure=reported, criterion="sharpness")
    with pytest.raises(ValueError, match=r"unknown delay_estimator option\(s\) \['stepsize'\]"):
        estimate_delay_options({"stepsize": 0.001})
    with pytest.raises(ValueError, match="step must be"):
        estimate_delay_options({"step": 0.0})
    with pytest.raises(ValueError, match="one grey image"):
        estimate_delay(blurred.expand(1, 3, -1, -1), **log, intrinsics=intrinsics, exposure=reported)


@pytest.mark.parametrize("process", ["smooth", "white", "hold"])
def test_the_measured_log_continues_the_measured_trace_around_the_search(process):
    config = load_preset("handshake").__class__(**{**load_preset("handshake").as_dict(), "process": process})
    for level in (1.0, 3.0):
        trace = simulate_trace(config, np.random.default_rng(0), level)
        log = extend_measured_log(trace, config, np.random.default_rng(1), level)
        extra = (len(log["log_timestamps"]) - len(trace["timestamps"])) // 2
        np.testing.assert_array_equal(log["log_gyro"][extra:-extra], trace["gyro_measured"])
        np.testing.assert_array_equal(log["log_accel"][extra:-extra], trace["accel_measured"])
        assert np.allclose(np.diff(log["log_timestamps"]), 1 / config.rate_hz)
        radius = delay_search_radius(config, level)
        # Every candidate window exposure_measured - d, |d| <= radius, lies inside the log.
        assert log["log_timestamps"][0] <= trace["exposure_measured"][0] - radius
        assert log["log_timestamps"][-1] >= trace["exposure_measured"][1] + radius
        if process == "hold":
            assert np.allclose(log["log_gyro"][0] - log["log_gyro"][extra], 0, atol=6 * config.noise_ratio * level)


def test_every_kernel_source_has_the_same_blurred_image_and_the_oracles_are_what_they_say():
    # Noise-free sensor and zero delay spread: the true-delay kernel from the log is the true kernel.
    common = {"source": "deadleaves", "split": "val", "image_size": 96, "kernel_size": 65, "length": 2}
    items = {
        source: SyntheticBlurDataset(kernel_source=source, imu="handshake_mild", **common)[0]
        for source in KERNEL_SOURCES
    }
    for source in KERNEL_SOURCES:
        torch.testing.assert_close(items[source]["blurred"], items["estimated"]["blurred"], rtol=0, atol=0)
        torch.testing.assert_close(items[source]["kernel_true"], items["estimated"]["kernel_true"], rtol=0, atol=0)
    # Two routes to today's estimate: the measured trace over exposure_measured, and the log at delay 0.
    log = {name: items["estimated"][f"log_{name}"] for name in ("timestamps", "gyro", "accel")}
    at_zero = SyntheticBlurDataset(imu="handshake_mild", **common)._kernel_at_delay(
        {**log, "exposure": items["estimated"]["exposure_measured"]},
        items["estimated"]["intrinsics"][None],
        torch.tensor([[47.5, 47.5]]),
        0.0,
    )
    torch.testing.assert_close(at_zero, items["estimated"]["kernel"], atol=2e-5, rtol=0)
    quiet = {**load_preset("handshake_mild").as_dict(), "noise_ratio": 0.0}
    oracle = SyntheticBlurDataset(kernel_source="oracle_delay", imu=quiet, **common)[0]
    torch.testing.assert_close(oracle["kernel"], oracle["kernel_true"], atol=2e-5, rtol=0)
    recovered = items["recovered"]
    assert {"delay_recovered", "delay_interval", "delay_observable"} <= set(recovered)
    assert recovered["delay_interval"][0] <= recovered["delay_recovered"] <= recovered["delay_interval"][1]


def test_a_recovered_search_wider_than_the_simulated_log_is_refused():
    with pytest.raises(ValueError, match=r"delay_estimator.search .* must lie within"):
        SyntheticBlurDataset(
            kernel_source="recovered",
            imu="handshake_mild",
            image_size=64,
            kernel_size=33,
            delay_estimator={"search": [-0.5, 0.5]},
        )
    with pytest.raises(ValueError, match="unknown delay_estimator option"):
        SyntheticBlurDataset(kernel_source="recovered", image_size=64, kernel_size=33, delay_estimator={"bogus": 1})


@pytest.mark.parametrize("method", ["wiener", "hl"])
def test_the_training_free_methods_evaluate_with_recovered_kernels(method):
    from imuedge.evaluation import evaluate_method, make_method

    dataset = SyntheticBlurDataset(
        source="deadleaves",
        split="test",
        image_size=64,
        length=2,
        kernel_size=41,
        imu="handshake_mild",
        kernel_source="recovered",
    )
    summary, extra = evaluate_method(dataset, make_method(method), nthresh=9, workers=1, progress=False)
    assert 0 < summary.ods_f <= 1 and len(extra["psnr_per_image"]) == 2


@pytest.mark.parametrize("model", ["small", "ircnn", "fdn", "deblurgan_v2"])
def test_every_method_trains_with_recovered_kernels(tmp_path, model):
    # The same option for every family (DeblurGAN-v2 is blind: it composes and ignores the kernel).
    from helpers import TINY_TRAIN
    from test_competitors import CHEAP, TINY
    from test_train import _compose

    from imuedge.cli.train_job import train

    tiny = TINY_TRAIN if model == "small" else [*TINY, *CHEAP[model], "trainer.max_epochs=1"]
    cfg = _compose(tmp_path, *tiny, f"model={model}", "data.kernel_source=recovered", "+trainer.fast_dev_run=true")
    assert cfg.data.kernel_source == "recovered"
    result = train(cfg)
    assert torch.isfinite(torch.tensor(result["test"]["test/loss"]))


def test_the_parabola_vertex_ignores_a_neighbour_that_was_not_scored():
    from imuedge.score_curve import parabola_peak

    offsets = np.array([0.0, 1.0, 2.0, 3.0])
    assert parabola_peak(offsets, np.array([0.0, -np.inf, 2.0, 1.0])) == 2.0
    assert parabola_peak(offsets, np.array([0.0, 1.0, 2.0, 1.0])) == 2.0
    assert parabola_peak(offsets, np.array([0.0, 1.5, 2.0, 1.0])) == pytest.approx(2.0 + 0.5 * 0.5 / -1.5)


# Made by the data set before the measured log existed (commit ae6be83): per item, the sum and the
# sum of squares of the blurred image, and the sums of squares of the estimated and the true kernel.
_BEFORE_THE_LOG = {
    "train": [
        (7611.3541, 3628.8942, 0.0357639, 0.03776651),
        (6057.2268, 2930.6936, 0.06601169, 0.04713106),
        (11325.3126, 8108.6972, 0.02044416, 0.02036848),
    ],
    "test": [
        (4065.3554, 1076.6014, 0.0181111, 0.01682776),
        (9420.1037, 5502.8177, 0.01549056, 0.01504398),
        (12727.4835, 10150.666, 0.04681585, 0.03590502),
    ],
}


@pytest.mark.parametrize("split", ["train", "test"])
def test_the_measured_log_changes_no_blurred_image_and_no_estimated_kernel(split):
    dataset = SyntheticBlurDataset(source="deadleaves", split=split, imu="handshake", kernel_size=129)
    for index, expected in enumerate(_BEFORE_THE_LOG[split]):
        item = dataset[index]
        blurred, kernel, true = (item[k].double() for k in ("blurred", "kernel", "kernel_true"))
        got = (blurred.sum(), blurred.square().sum(), kernel.square().sum(), true.square().sum())
        assert [float(v) for v in got[:2]] == pytest.approx(expected[:2], rel=1e-6)
        # Kernel energies to float32's own accuracy: the stored ones (matrix_exp, Hillis-Steele scan)
        # are up to 2.9e-5 from the same kernels in float64, today's (closed-form exponential, blocked
        # products; issue 24) up to 8.5e-6, so the two differ by up to 3.4e-5. A change of the data
        # moves them far more.
        assert [float(v) for v in got[2:]] == pytest.approx(expected[2:], rel=5e-5)


_CACHED = {
    "source": "deadleaves",
    "split": "train",
    "image_size": 64,
    "length": 3,
    "kernel_size": 41,
    "imu": "handshake_mild",
    "kernel_source": "recovered",
}


def test_a_cached_recovered_delay_gives_the_same_item_without_a_second_search(tmp_path, monkeypatch):
    import imuedge.delay

    searched = SyntheticBlurDataset(**_CACHED)
    cached = SyntheticBlurDataset(**_CACHED, delay_cache_dir=tmp_path)
    assert cached.fill_delay_cache([0, 2], progress=False) == 2
    assert cached.fill_delay_cache([0, 1, 2], progress=False) == 1  # resumable: only the missing one
    stored = sorted(p.name for p in cached.delay_cache_dir.iterdir())
    assert stored == ["000000.json", "000001.json", "000002.json", "manifest.json"]

    def no_search(*args, **kwargs):
        raise AssertionError("a stored delay was searched again")

    again = SyntheticBlurDataset(**_CACHED, delay_cache_dir=tmp_path)  # a later run reads the same folder
    for index in range(3):
        reference = searched[index]
        with monkeypatch.context() as patch:
            patch.setattr(imuedge.delay, "estimate_delay", no_search)
            item = again[index]
        for key, value in reference.items():
            if isinstance(value, torch.Tensor):
                torch.testing.assert_close(item[key], value, rtol=0, atol=0, msg=f"{key} of item {index}")
            else:
                assert item[key] == value, key


def test_the_delay_cache_is_keyed_by_the_settings_a_delay_depends_on(tmp_path):
    base = SyntheticBlurDataset(**_CACHED, delay_cache_dir=tmp_path)
    # The training crop and the kernel re-centring act after the search: they share the delays.
    cropped = SyntheticBlurDataset(**_CACHED, delay_cache_dir=tmp_path, crop_size=48, recenter_kernel=True)
    assert cropped.delay_cache_dir == base.delay_cache_dir
    for change in ({"seed": 1}, {"noise_std": 0.02}, {"delay_estimator": {"step": 0.01}}, {"error_level": 2.0}):
        other = SyntheticBlurDataset(**{**_CACHED, **change}, delay_cache_dir=tmp_path)
        assert other.delay_cache_dir != base.delay_cache_dir, change
    # Sources that need no search ignore the setting; an unreadable entry is searched again.
    estimated = SyntheticBlurDataset(**{**_CACHED, "kernel_source": "estimated"}, delay_cache_dir=tmp_path)
    assert estimated.delay_cache_dir is None
    base[0]
    (base.delay_cache_dir / "000000.json").write_text('{"delay": ')
    torch.testing.assert_close(base[0]["kernel"], SyntheticBlurDataset(**_CACHED)[0]["kernel"], rtol=0, atol=0)
    assert json_delay(base.delay_cache_dir / "000000.json") == float(base[0]["delay_recovered"])
    with pytest.raises(ValueError, match="fill_delay_cache needs"):
        SyntheticBlurDataset(**_CACHED).fill_delay_cache()


def json_delay(path) -> float:
    import json

    return json.loads(path.read_text())["delay"]
