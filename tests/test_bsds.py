"""The BSDS boundary benchmark against the original's own reference outputs and independent solvers."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from skimage.morphology import thin

from imuedge.metrics import (
    average_precision,
    bwmorph_thin,
    correspond_pixels,
    evaluate_folder,
    evaluate_image,
    max_f,
    read_ground_truth,
    read_prediction,
    recall_at_precision,
    run_benchmark,
    seg_to_boundaries,
    summarize,
    thresholds,
)
from imuedge.metrics.bsds import ImageCounts
from imuedge.metrics.io import find_pairs, format_g
from imuedge.metrics.matching import numba, outlier_weight, solve_assignment
from imuedge.paths import PROJECT_ROOT, bsds500_root, bsds_bench_dir

SOLVERS = ["scipy"] + (["numba"] if numba is not None else [])


def _bench_data() -> Path:
    data = bsds_bench_dir() / "data"
    if not (data / "groundTruth").is_dir() or not (data / "test_2" / "eval_bdry.txt").is_file():
        pytest.skip(f"BSDS benchmark example not found at {data} (set IMUEDGE_BSDS_BENCH)")
    return data


@pytest.fixture(scope="module")
def bench() -> Path:
    return _bench_data()


@pytest.fixture(scope="module")
def png_run(bench, tmp_path_factory):
    out = tmp_path_factory.mktemp("png")
    return run_benchmark(bench / "png", bench / "groundTruth", out, nthresh=5, workers=1), out


def _check_against_reference(run, reference_dir: Path) -> None:
    expected = np.loadtxt(reference_dir / "eval_bdry.txt")
    s = run.summary
    ours = np.array([s.ods_threshold, s.ods_recall, s.ods_precision, s.ods_f, s.ois_recall, s.ois_precision, s.ois_f])
    # ODS, OIS and AP within 0.001 (the original's own runs differ by ~1e-4: CSA is randomised).
    assert abs(s.ods_f - expected[3]) < 1e-3
    assert abs(s.ois_f - expected[6]) < 1e-3
    assert abs(s.ap - expected[7]) < 1e-3
    assert ours[0] == pytest.approx(expected[0], abs=1e-5)  # same best threshold
    np.testing.assert_allclose(ours[1:], expected[1:7], atol=2e-3)
    thr = np.loadtxt(reference_dir / "eval_bdry_thr.txt")
    np.testing.assert_allclose(s.thresholds, thr[:, 0], atol=5e-6)
    np.testing.assert_allclose(np.stack([s.recall, s.precision, s.f], 1), thr[:, 1:], atol=2e-3)
    img = np.loadtxt(reference_dir / "eval_bdry_img.txt")
    np.testing.assert_allclose(np.array(s.image_best)[:, 1:], img[:, 2:], atol=2e-3)


def test_png_example_matches_reference(bench, png_run):
    run, _ = png_run
    _check_against_reference(run, bench / "test_2")


def test_ucm2_example_matches_reference(bench, tmp_path):
    run = run_benchmark(bench / "ucm2", bench / "groundTruth", tmp_path, nthresh=5, workers=1)
    _check_against_reference(run, bench / "test_1")


def test_written_reports_have_the_original_format(bench, png_run):
    run, out = png_run
    pattern = re.compile(r"^(?:[ \S]{10})(?: [ \S]{10})*$")
    for name in ("eval_bdry.txt", "eval_bdry_img.txt", "eval_bdry_thr.txt"):
        ours = (out / name).read_text().splitlines()
        ref = (bench / "test_2" / name).read_text().splitlines()
        assert len(ours) == len(ref), name
        for a, b in zip(ours, ref, strict=True):
            assert pattern.match(a) and len(a) == len(b), (name, a, b)
    first = (out / "eval_bdry.txt").read_text().split()
    assert float(first[3]) == pytest.approx(run.summary.ods_f, abs=1e-6)
    assert (out / "eval_bdry_img.txt").read_text().split()[0] == "1"


def test_summary_formulas_rebuild_the_reference_from_its_curve(bench):
    """max_f and the AP reproduce eval_bdry.txt from the original's own eval_bdry_thr.txt."""
    for test in ("test_1", "test_2"):
        thr = np.loadtxt(bench / test / "eval_bdry_thr.txt")
        expected = np.loadtxt(bench / test / "eval_bdry.txt")
        t, r, p, f = max_f(thr[:, 0], thr[:, 1], thr[:, 2])
        np.testing.assert_allclose([t, r, p, f], expected[:4], atol=2e-6)
        assert average_precision(thr[:, 1], thr[:, 2]) == pytest.approx(expected[7], abs=2e-6)


def test_thresholds_are_the_original_ones(bench):
    np.testing.assert_allclose(thresholds(5), np.loadtxt(bench / "test_2" / "eval_bdry_thr.txt")[:, 0], atol=5e-7)
    t = thresholds()
    assert t.shape == (99,) and t[0] == pytest.approx(0.01, abs=1e-15) and t[-1] == pytest.approx(0.99, abs=1e-15)
    np.testing.assert_allclose(t, np.arange(1, 100) / 100, atol=1e-15)
    with pytest.raises(ValueError, match="nthresh"):
        thresholds(0)


def test_ois_is_a_micro_average_at_each_images_first_best_threshold():
    thr = thresholds(3)
    a = ImageCounts("a", thr, np.array([8, 6, 2]), np.full(3, 10), np.array([8, 6, 2]), np.array([16, 8, 2]))
    b = ImageCounts("b", thr, np.array([1, 1, 1]), np.full(3, 100), np.array([1, 1, 1]), np.array([2, 1, 1]))
    s = summarize([a, b])
    # a: F = (.615, .667, .333) -> threshold 2; b: F = (.0196, .0198, .0198) -> the first max, threshold 2.
    r = (6 + 1) / (10 + 100)
    p = (6 + 1) / (8 + 1)
    assert s.ois_recall == pytest.approx(r) and s.ois_precision == pytest.approx(p)
    assert s.ois_f == pytest.approx(2 * p * r / (p + r))
    assert s.names == ["a", "b"] and len(s.image_best) == 2
    # ODS is computed on the summed counts, not by averaging F.
    recall = np.array([9, 7, 3]) / 110
    precision = np.array([9, 7, 3]) / np.array([18, 9, 3])
    assert s.ods_f == pytest.approx(max_f(thr, recall, precision)[3])


def test_max_f_interpolates_between_thresholds():
    # R and P cross between thresholds: the interpolated F beats both end points.
    t, r, p, f = max_f(np.array([0.25, 0.75]), np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    assert f == pytest.approx(0.5, abs=1e-3) and 0.25 < t < 0.75
    assert max_f(np.array([0.5]), np.array([0.3]), np.array([0.6]))[3] == pytest.approx(0.4)


def test_recall_at_precision_50():
    recall = np.array([0.9, 0.7, 0.4, 0.1])
    precision = np.array([0.3, 0.45, 0.55, 0.9])
    assert recall_at_precision(recall, precision) == pytest.approx(0.7 + (0.05 / 0.1) * (0.4 - 0.7))
    assert recall_at_precision(recall, precision + 0.3) == pytest.approx(0.9)  # min P > 0.5: R at min P
    assert np.isnan(recall_at_precision(recall, precision * 0.5))  # P never reaches 0.5


def test_recall_at_precision_ignores_a_point_that_found_nothing():
    # The highest threshold finds no boundary: recall 0 with precision exactly 0.5 (as some committed
    # rows had); R50 read 0.0 off it instead of the crossing.
    recall = np.array([0.9, 0.7, 0.4, 0.1, 0.0])
    precision = np.array([0.3, 0.45, 0.55, 0.9, 0.5])
    assert recall_at_precision(recall, precision) == pytest.approx(0.55)
    # Any order of the points, and a curve whose precision dips back under 0.5: the first crossing
    # from the largest recall.
    order = np.array([3, 0, 4, 2, 1])
    assert recall_at_precision(recall[order], precision[order]) == pytest.approx(0.55)
    dipping = np.array([0.3, 0.6, 0.48, 0.9, 0.5])
    assert recall_at_precision(recall, dipping) == pytest.approx(0.9 + (0.2 / 0.3) * (0.7 - 0.9))


# ---- matching --------------------------------------------------------------------------------


def _brute_force_objective(n_rows, n_cols, row, col, cost, ow) -> int:
    """The CSA objective's optimum by a dense assignment with outlier columns (independent solver)."""
    big = 10**9
    dense = np.full((n_rows, n_cols + n_rows), big, dtype=np.int64)
    dense[row, col] = cost
    dense[np.arange(n_rows), n_cols + np.arange(n_rows)] = ow
    r, c = linear_sum_assignment(dense)
    return int(dense[r, c].sum())


@pytest.mark.parametrize("solver", SOLVERS)
def test_solvers_reach_the_exact_optimum_on_random_graphs(solver):
    rng = np.random.default_rng(7)
    for trial in range(60):
        n_rows, n_cols = int(rng.integers(1, 40)), int(rng.integers(1, 40))
        mask = rng.random((n_rows, n_cols)) < rng.uniform(0.05, 0.4)
        row, col = np.nonzero(mask)
        cost = rng.choice([0, 100, 141, 200, 224, 283, 300, 316, 361, 400, 412, 424], size=row.size)
        ow = int(rng.choice([500, 43371]))
        row_partner, col_partner = solve_assignment(n_rows, n_cols, row, col, cost, ow, solver=solver)
        matched = row_partner >= 0
        lookup = dict(zip(zip(row.tolist(), col.tolist(), strict=True), cost.tolist(), strict=True))
        total = sum(lookup[(r, int(row_partner[r]))] for r in np.nonzero(matched)[0]) + ow * int((~matched).sum())
        assert total == _brute_force_objective(n_rows, n_cols, row, col, cost, ow), trial
        # One-to-one and consistent both ways.
        assert np.array_equal(col_partner[row_partner[matched]], np.nonzero(matched)[0])
        assert (col_partner >= 0).sum() == matched.sum()


def test_correspond_pixels_tolerance_is_a_fraction_of_the_diagonal():
    shape = (321, 481)  # tolerance 0.0075 * 578.3 = 4.337 px: d² = 18 matches, d² = 20 does not
    for solver in SOLVERS:
        for (dy, dx), expected in (((0, 0), True), ((3, 3), True), ((4, 1), True), ((4, 2), False), ((5, 0), False)):
            a = np.zeros(shape, bool)
            b = np.zeros(shape, bool)
            a[100, 200] = True
            b[100 + dy, 200 + dx] = True
            m1, m2 = correspond_pixels(a, b, solver=solver)
            assert bool(m1[100, 200]) is expected and bool(m2[100 + dy, 200 + dx]) is expected, (dy, dx)
    assert outlier_weight(shape) == 43371


def test_correspond_pixels_is_one_to_one_and_prefers_near_partners():
    a = np.zeros((300, 400), bool)  # tolerance 3.75 px
    b = np.zeros((300, 400), bool)
    a[30, 10:50] = True  # 40 machine pixels
    b[31, 10:30] = True  # 20 reference pixels one row below
    b[33, 30:40] = True  # 10 more three rows below
    for solver in SOLVERS:
        m1, m2 = correspond_pixels(a, b, solver=solver)
        assert m1.sum() == m2.sum() == 30
        assert m2.sum() == b.sum()
        assert not m1[30, 45:].any()  # nothing within reach there


def _match_summary(matcher, pred_yx) -> tuple[int, int]:
    """(matches, total integer cost) of one matching, after checking it is one-to-one and in range."""
    pred_partner, ref_partner = matcher.match(pred_yx)
    hit = pred_partner >= 0
    d = np.sqrt(((pred_yx[hit] - matcher.ref_yx[pred_partner[hit]]) ** 2).sum(1))
    assert (d <= 4.34).all()
    assert np.array_equal(ref_partner[pred_partner[hit]], np.nonzero(hit)[0])
    assert (ref_partner >= 0).sum() == hit.sum()
    return int(hit.sum()), int(np.rint(d * 100).sum())


@pytest.mark.skipif(numba is None, reason="numba not installed: only the scipy solver exists")
def test_fast_and_reference_solvers_agree_on_the_bench_maps(bench):
    """Same number of matches and same cost for every threshold and annotator of one image."""
    from imuedge.metrics.matching import PixelMatcher

    pb = read_prediction(bench / "png" / "8068.png")
    for g in read_ground_truth(bench / "groundTruth" / "8068.mat"):
        fast, ref = PixelMatcher(g, solver="numba"), PixelMatcher(g, solver="scipy")
        for t in thresholds(5):
            pred_yx = np.argwhere(bwmorph_thin(pb >= t))
            assert _match_summary(fast, pred_yx) == _match_summary(ref, pred_yx), t


# ---- thinning and ground truth --------------------------------------------------------------


def test_thinning_rebuilds_the_ground_truth_boundaries(bench):
    """BSDS Boundaries were made by MATLAB as bwmorph(seg2bdry(Segmentation), 'thin', inf)."""
    import scipy.io

    files = sorted((bench / "groundTruth").glob("*.mat"))
    extra = bsds500_root() / "data" / "groundTruth" / "test"
    if extra.is_dir():
        files += sorted(extra.glob("*.mat"))[:6]
    count = 0
    for path in files:
        for annotator in scipy.io.loadmat(path, simplify_cells=True)["groundTruth"]:
            rebuilt = bwmorph_thin(seg_to_boundaries(annotator["Segmentation"]))
            assert np.array_equal(rebuilt, annotator["Boundaries"] != 0), path.name
            count += 1
    assert count >= 25


def test_thinning_equals_skimage_thin():
    rng = np.random.default_rng(3)
    for trial in range(150):
        image = rng.random((int(rng.integers(5, 60)), int(rng.integers(5, 60)))) < rng.uniform(0.1, 0.9)
        if trial % 2:
            image = cv2.dilate(image.astype(np.uint8), np.ones((3, 2), np.uint8)) > 0
        assert np.array_equal(bwmorph_thin(image), thin(image)), trial
    square = np.zeros((9, 9), bool)
    square[2:7, 2:7] = True
    assert bwmorph_thin(square).sum() == 1
    assert np.array_equal(bwmorph_thin(square, backend="skimage"), thin(square))


# ---- per-image evaluation -------------------------------------------------------------------


def test_evaluate_image_counts_on_a_synthetic_case():
    shape = (100, 120)  # tolerance 0.0075 · 156.2 = 1.17 px: only the 4-neighbours and the pixel itself
    gt1 = np.zeros(shape, bool)
    gt1[50, 10:110] = True
    gt2 = np.zeros(shape, bool)
    gt2[52, 10:60] = True
    pb = np.zeros(shape)
    pb[51, 10:110] = 0.9  # within tolerance of both annotators
    pb[51:54, 60:70] = np.maximum(pb[51:54, 60:70], 0.5)  # a blob, thinned away at low thresholds
    pb[10, 10:40] = 0.3  # far from everything
    counts = evaluate_image(pb, [gt1, gt2], nthresh=3)  # thresholds 0.25, 0.5, 0.75
    np.testing.assert_array_equal(counts.thresholds, [0.25, 0.5, 0.75])
    np.testing.assert_array_equal(counts.sum_r, [150, 150, 150])
    for t in range(3):
        assert counts.sum_p[t] == bwmorph_thin(pb >= counts.thresholds[t]).sum()
    assert counts.sum_p[2] == 100
    # At 0.75 only the 100-pixel line: all of gt1 and all of gt2 match it, and every machine pixel matches.
    assert counts.cnt_r[2] == 150 and counts.cnt_p[2] == 100
    assert counts.cnt_p[0] <= counts.sum_p[0] - 30  # the far segment never matches
    np.testing.assert_array_equal(evaluate_image(pb, [gt1, gt2], nthresh=3, solver="scipy").cnt_r, counts.cnt_r)


def test_evaluate_image_rejects_bad_arguments():
    with pytest.raises(ValueError, match="pb"):
        evaluate_image(np.zeros((4, 4, 3)), [np.zeros((4, 4))])
    with pytest.raises(ValueError, match=r"ground_truth\[0\]"):
        evaluate_image(np.zeros((4, 4)), [np.zeros((5, 4))])
    with pytest.raises(ValueError, match="solver"):
        evaluate_image(np.zeros((4, 4)), [np.zeros((4, 4))], solver="csa")


# ---- files ----------------------------------------------------------------------------------


def test_prediction_formats_agree(bench, tmp_path):
    png = read_prediction(bench / "png" / "2018.png")
    ucm = read_prediction(bench / "ucm2" / "2018.mat")
    assert png.shape == ucm.shape == (481, 321)
    assert np.abs(png - ucm).max() <= 0.5 / 255 + 1e-12  # the PNG is round(255 · ucm2(3:2:end, 3:2:end))
    cv2.imwrite(str(tmp_path / "a.png"), np.round(png * 65535).astype(np.uint16))
    np.testing.assert_allclose(read_prediction(tmp_path / "a.png"), png, atol=1e-12)
    np.save(tmp_path / "b.npy", ucm.astype(np.float32))
    np.testing.assert_allclose(read_prediction(tmp_path / "b.npy"), ucm, atol=1e-7)


def test_bad_files_are_named(tmp_path):
    missing = tmp_path / "nope.mat"
    with pytest.raises(FileNotFoundError, match="nope.mat"):
        read_ground_truth(missing)
    corrupt = tmp_path / "corrupt.mat"
    corrupt.write_bytes(b"MATLAB 5.0 MAT-file" + bytes(range(256)) * 3)
    with pytest.raises(ValueError, match="corrupt.mat"):
        read_ground_truth(corrupt)
    with pytest.raises(ValueError, match="corrupt.mat"):
        read_prediction(corrupt)
    (tmp_path / "bad.png").write_bytes(b"\x89PNG not really")
    with pytest.raises(ValueError, match="bad.png"):
        read_prediction(tmp_path / "bad.png")
    np.save(tmp_path / "range.npy", np.full((4, 4), 2.0))
    with pytest.raises(ValueError, match="range.npy"):
        read_prediction(tmp_path / "range.npy")
    np.save(tmp_path / "ints.npy", np.zeros((4, 4), np.int32))
    with pytest.raises(ValueError, match="ints.npy"):
        read_prediction(tmp_path / "ints.npy")
    import scipy.io

    scipy.io.savemat(tmp_path / "noucm.mat", {"pb": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="noucm.mat.*ucm2"):
        read_prediction(tmp_path / "noucm.mat")
    scipy.io.savemat(tmp_path / "nogt.mat", {"other": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="nogt.mat.*groundTruth"):
        read_ground_truth(tmp_path / "nogt.mat")
    with pytest.raises(FileNotFoundError, match="missing.png"):
        read_prediction(tmp_path / "missing.png")


def test_folder_pairing_errors_name_the_argument(bench, tmp_path):
    with pytest.raises(FileNotFoundError, match="pred_dir"):
        find_pairs(tmp_path / "none", bench / "groundTruth")
    with pytest.raises(FileNotFoundError, match="gt_dir"):
        find_pairs(bench / "png", tmp_path / "none")
    (tmp_path / "preds").mkdir()
    with pytest.raises(ValueError, match="pred_dir: no edge map"):
        find_pairs(tmp_path / "preds", bench / "groundTruth")
    (tmp_path / "preds" / "2018.png").write_bytes((bench / "png" / "2018.png").read_bytes())
    with pytest.raises(ValueError, match="4 of 5"):
        find_pairs(tmp_path / "preds", bench / "groundTruth")
    assert [name for name, _, _ in find_pairs(tmp_path / "preds", bench / "groundTruth", allow_missing=True)] == [
        "2018"
    ]


def test_a_corrupt_file_in_a_folder_is_named_from_the_workers(bench, tmp_path):
    preds = tmp_path / "preds"
    preds.mkdir()
    for p in (bench / "png").glob("*.png"):
        (preds / p.name).write_bytes(p.read_bytes())
    calls = []
    counts = evaluate_folder(preds, bench / "groundTruth", nthresh=2, progress=lambda d, n: calls.append((d, n)))
    assert [c.name for c in counts] == ["2018", "3063", "5096", "6046", "8068"]
    assert calls == [(i, 5) for i in range(1, 6)]
    (preds / "3063.png").write_bytes(b"broken")
    with pytest.raises(ValueError, match="3063.png"):
        evaluate_folder(preds, bench / "groundTruth", nthresh=2, workers=1)
    with pytest.raises(ValueError, match="3063.png"):
        evaluate_folder(preds, bench / "groundTruth", nthresh=2, workers=2)


def test_format_g_matches_matlab():
    assert (
        format_g(0.166667) == "  0.166667" and format_g(1.0) == "         1" and format_g(float("nan")) == "       NaN"
    )


# ---- command line ---------------------------------------------------------------------------


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "imuedge.cli.bsds", *args], capture_output=True, text=True, cwd=PROJECT_ROOT, timeout=300
    )


def test_cli_end_to_end_on_the_example(bench, tmp_path):
    out = tmp_path / "out"
    done = _cli(
        "--pred",
        str(bench / "png"),
        "--gt",
        str(bench / "groundTruth"),
        "--out",
        str(out),
        "--nthresh",
        "5",
        "--workers",
        "2",
    )
    assert done.returncode == 0, done.stderr
    for name in ("eval_bdry.txt", "eval_bdry_img.txt", "eval_bdry_thr.txt", "eval_bdry.json", "pr_curve.png"):
        assert (out / name).is_file(), name
    expected = np.loadtxt(bench / "test_2" / "eval_bdry.txt")
    ours = np.loadtxt(out / "eval_bdry.txt")
    assert np.abs(ours[[3, 6, 7]] - expected[[3, 6, 7]]).max() < 1e-3
    summary = json.loads((out / "eval_bdry.json").read_text())
    assert summary["ods"]["f"] == pytest.approx(ours[3], abs=1e-6) and summary["n_images"] == 5
    assert summary["settings"]["workers"] == 2 and len(summary["curve"]["recall"]) == 5
    figure = cv2.imread(str(out / "pr_curve.png"))
    assert figure is not None and figure.shape[0] > 300 and figure.std() > 10
    assert "ODS" in done.stdout


def test_cli_errors_name_the_argument(bench, tmp_path, capsys):
    from imuedge.cli.bsds import main

    def error_of(*args: str) -> str:
        with pytest.raises(SystemExit) as stop:
            main(list(args))
        assert stop.value.code == 2
        return capsys.readouterr().err

    gt, out = str(bench / "groundTruth"), str(tmp_path / "o")
    message = error_of("--pred", str(tmp_path / "none"), "--gt", gt, "--out", out)
    assert "--pred" in message and "does not exist" in message
    assert "--gt" in error_of("--pred", str(bench / "png"), "--gt", str(tmp_path / "none"), "--out", out)
    (tmp_path / "empty").mkdir()
    message = error_of("--pred", str(tmp_path / "empty"), "--gt", gt, "--out", out)
    assert "--pred" in message and "no edge map" in message
    assert "--nthresh" in error_of("--pred", str(bench / "png"), "--gt", gt, "--out", out, "--nthresh", "0")
    assert "--workers" in error_of("--pred", str(bench / "png"), "--gt", gt, "--out", out, "--workers", "0")
    assert not (tmp_path / "o").exists()  # nothing written on a usage error


# ---- slow: a real BSDS500 image at the default 99 thresholds ---------------------------------


@pytest.mark.slow
@pytest.mark.skipif(numba is None, reason="numba not installed")
def test_fast_solver_matches_the_reference_solver_at_99_thresholds():
    root = bsds500_root() / "data"
    gt_path = root / "groundTruth" / "test" / "100007.mat"
    image_path = root / "images" / "test" / "100007.jpg"
    if not gt_path.is_file() or not image_path.is_file():
        pytest.skip(f"BSDS500 test image 100007 not found under {root} (set IMUEDGE_BSDS500)")
    import kornia
    import torch

    grey = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE).astype(np.float32) / 255
    magnitude = kornia.filters.canny(torch.from_numpy(grey)[None, None])[0][0, 0].double().numpy()
    pb = magnitude / magnitude.max()
    gts = read_ground_truth(gt_path)
    fast = evaluate_image(pb, gts, solver="numba")
    ref = evaluate_image(pb, gts, solver="scipy")
    np.testing.assert_array_equal(fast.cnt_r, ref.cnt_r)  # same optimum cardinality everywhere
    np.testing.assert_array_equal(fast.sum_p, ref.sum_p)
    # cntP is a union over annotators and may differ between equally good matchings.
    assert abs(summarize([fast]).ods_f - summarize([ref]).ods_f) < 1e-3


def _counts(name: str, matched: np.ndarray, found: np.ndarray) -> ImageCounts:
    # One image's counts at 3 thresholds: 20 true boundary pixels, `found` detections of which
    # `matched` are true.
    thr = np.array([0.25, 0.5, 0.75])
    return ImageCounts(name, thr, matched, np.full(3, 20), matched, found)


def test_ods_gain_is_the_summaries_difference_with_a_paired_bootstrap_interval():
    from imuedge.metrics.bsds import ods_gain

    rng = np.random.default_rng(3)
    names = [f"im{i}" for i in range(12)]
    plain = [_counts(n, np.array([12, 9, 4]), np.array([30, 16, 6])) for n in names]
    # Better on every image by a varying amount: more matches among as many detections.
    better = [_counts(n, np.array([12, 9, 4]) + rng.integers(1, 4, 3), np.array([30, 16, 6])) for n in names]
    result = ods_gain(better, plain, resamples=400)
    assert result["gain"] == pytest.approx(summarize(better).ods_f - summarize(plain).ods_f)
    low, high = result["interval"]
    assert 0 < low <= result["gain"] <= high and result["verdict"] == "above" and result["images"] == 12
    # The same counts: no gain and no spread; mixed images (better on half, worse on half): within.
    assert ods_gain(plain, plain, resamples=50)["interval"] == [0.0, 0.0]
    worse = [_counts(n, np.array([8, 6, 2]), np.array([30, 16, 6])) for n in names]
    mixed = better[:6] + worse[6:]
    # (measured: -0.039 [-0.119, +0.038]: the images disagree, so the interval holds 0)
    assert ods_gain(mixed, plain, resamples=400)["verdict"] == "within the spread"
    assert ods_gain(plain, better, resamples=400)["verdict"] == "below"


def test_ods_gain_refuses_images_that_are_not_paired():
    from imuedge.metrics.bsds import ods_gain

    a = [_counts("x", np.array([1, 1, 1]), np.array([2, 2, 2]))]
    b = [_counts("y", np.array([1, 1, 1]), np.array([2, 2, 2]))]
    with pytest.raises(ValueError, match="first apart: x"):
        ods_gain(a, b)
    with pytest.raises(ValueError, match="same images"):
        ods_gain(a, a + a)
    with pytest.raises(ValueError, match="level"):
        ods_gain(a, a, level=1.5)
