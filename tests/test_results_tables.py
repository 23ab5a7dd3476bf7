"""The committed result tables are rebuilt byte for byte from the committed result rows."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str, folder: str = "paper"):
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / folder / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _write_row(folder, name, ods, f, psnr=20.0):
    summary = {"names": ["a", "b", "c", "d", "e", "f"], "image_best": [[0.5, 0.5, 0.5, v] for v in f]}
    record = {"row": {"name": name, "ODS": ods, "OIS": ods, "AP": ods, "PSNR": psnr}, "summary": summary}
    (folder / f"{name}.json").write_text(json.dumps(record))


def test_table2_is_rebuilt_from_its_rows():
    folder = ROOT / "experiments" / "results" / "eval" / "bsds500_calibrated"
    assert _script("table2_summary").render(folder) == (folder / "table2.md").read_text()


def test_table2_gap_and_paired_test_on_made_up_rows(tmp_path):
    _write_row(tmp_path, "sharp", 0.6, [0.6] * 6)
    _write_row(tmp_path, "blurred", 0.4, [0.4] * 6)
    _write_row(tmp_path, "ours_none_lr3e-4", 0.5, [0.50, 0.51, 0.52, 0.53, 0.54, 0.55])
    _write_row(tmp_path, "ours_all", 0.55, [0.60, 0.62, 0.64, 0.66, 0.68, 0.70])
    text = _script("table2_summary").render(tmp_path)
    assert "| +50 % |" in text and "| +75 % |" in text  # (0.5 − 0.4) / 0.2 and (0.55 − 0.4) / 0.2
    # Differences 0.10 … 0.15: mean 0.125; all six positive, so the exact two-sided p is 2 / 2⁶.
    assert "mean +0.1250" in text and "6 images better, 0 worse" in text and "p = 0.0312" in text


def test_the_recovered_kernel_table_is_rebuilt_from_its_rows():
    summary = _script("delay_summary", "delay")
    assert summary.text(summary.load()) == summary.OUT.read_text()


def test_the_recovered_kernel_table_reads_the_hl_distance_and_the_gap_on_made_up_rows(tmp_path):
    estimated, recovered = tmp_path / "bsds500_calibrated", tmp_path / "bsds500_delay_test"
    estimated.mkdir()
    recovered.mkdir()
    for name, ods in (("sharp", 0.6), ("blurred", 0.4), ("hl", 0.38)):
        _write_row(estimated, name, ods, [ods] * 6)
    for name, ods in (("hl_recovered", 0.47), ("hl_oracle_delay", 0.50), ("ours_none_recovered", 0.58)):
        _write_row(recovered, name, ods, [ods] * 6)
    summary = _script("delay_summary", "delay")
    text = summary.text(summary.load(tmp_path))
    assert "covers 75 % of the distance" in text  # (0.47 − 0.38) / (0.50 − 0.38)
    assert "`ours_none_recovered` closes 90 % of the sharp − blurred gap" in text  # (0.58 − 0.4) / 0.2
    assert "| HL | **recovered** (delay from the image) | 0.4700 |" in text and "Not scored yet: `wiener`" in text


def test_table1_is_rebuilt_from_its_rows():
    folder = ROOT / "experiments" / "results" / "eval" / "bsds500_table1"
    table2 = ROOT / "experiments" / "results" / "eval" / "bsds500_calibrated"
    assert _script("table1_summary").render(folder, table2) == (folder / "table1.md").read_text()


def test_table1_seed_statistics_and_paired_test_on_made_up_rows(tmp_path):
    table1, table2 = tmp_path / "t1", tmp_path / "t2"
    table1.mkdir()
    table2.mkdir()
    # none: seed 0 from Table 2's folder, seeds 1 and 2 here; all: three seeds here, each image
    # 0.05 … 0.10 above none's seed mean.
    base = [0.50, 0.51, 0.52, 0.53, 0.54, 0.55]
    _write_row(table2, "ours_none_lr3e-4", 0.50, base)
    _write_row(table1, "t1_none_s1", 0.52, base)
    _write_row(table1, "t1_none_s2", 0.54, base)
    for seed, ods in enumerate((0.55, 0.56, 0.60)):
        _write_row(table1, f"t1_all_s{seed}", ods, [v + 0.05 + 0.01 * i for i, v in enumerate(base)])
    text = _script("table1_summary").render(table1, table2, tmp_path / "no_training.json")
    assert "| no edge information (`loss=none`) | 0, 1, 2 | 0.5200 ± 0.0200 |" in text
    assert "| edge loss on every stage (`loss=all`) | 0, 1, 2 | 0.5700 ± 0.0265 |" in text
    # Six positive differences (mean 0.075): the exact two-sided Wilcoxon p is 2 / 2⁶.
    assert "- all − none: mean +0.0750" in text and "6 images better, 0 worse; Wilcoxon p = 0.0312" in text
    assert "- output − none: needs runs of both" in text
    assert "The paper's order none < output < all: needs at least 2 seeds of every loss." in text


def test_table1_order_verdict_on_made_up_rows(tmp_path):
    table1 = tmp_path / "t1"
    table1.mkdir()
    base = [0.50, 0.51, 0.52, 0.53, 0.54, 0.55]
    for offset, loss in enumerate(("none", "output", "all")):
        for seed, jitter in enumerate((0.0, 0.001, 0.002)):
            _write_row(
                table1,
                f"t1_{loss}_s{seed}",
                0.50 + 0.05 * offset + jitter,
                [v + 0.05 * offset + 0.001 * i for i, v in enumerate(base)],
            )
    text = _script("table1_summary").render(table1, tmp_path / "no_table2", tmp_path / "no_training.json")
    assert (
        "order none < output < all holds beyond the seed spread: the ODS means order as none < output < all, "
        "0.1000 apart at most against a seed standard deviation of up to 0.0010; the smallest paired p is 0.0312."
        in text
    )
    _write_row(table1, "t1_output_s2", 0.40, base)  # one bad seed: output's mean falls below none's
    text = _script("table1_summary").render(table1, tmp_path / "no_table2", tmp_path / "no_training.json")
    assert "order none < output < all does not hold: the ODS means order as output < none < all" in text


def test_paper_suite_page_is_rebuilt_from_the_result_files():
    assert _script("paper_suite").render() == (ROOT / "docs" / "paper-suite.md").read_text()


def _row(name, ods, seconds=60.0):
    return {"row": {"name": name, "ODS": ods, "OIS": ods + 0.01, "AP": ods - 0.1, "PSNR": 20.0, "seconds": seconds}}


def test_fig4_findings_on_made_up_rows():
    suite = _script("paper_suite")
    stages = {n: _row(f"stages_n{n}", ods) for n, ods in ((1, 0.40), (2, 0.45), (4, 0.50), (6, 0.51))}
    training = {"stages_n4": {"steps": 321}}
    text = "\n".join(suite._fig4_part(stages, training, {}, spread=0.002))
    assert "| 4 | 0.5000 | 0.5100 | 0.4000 | 20.0 | 321 | 1 |" in text
    assert "| 6 | 0.5100 | 0.5100 |" not in text  # OIS is ODS + 0.01
    assert "Best N here: 6 (ODS 0.5100)." in text
    assert "From N = 4 to N = 6: +0.0100 ODS; from N = 1 to N = 4: +0.1000." in text
    assert "up to 0.0020" in text
    assert "Not measured yet" in "\n".join(suite._fig4_part({4: stages[4]}, training, {}, spread=None))


def test_fig7_findings_on_made_up_rows():
    suite = _script("paper_suite")
    level1 = {"blurred": _row("blurred", 0.48), "fdn": _row("fdn", 0.52), "ours_all": _row("ours_all", 0.53)}
    level2 = {"blurred": _row("blurred", 0.46), "fdn": _row("fdn", 0.45), "ours_all": _row("ours_all", 0.50)}
    level3 = {"blurred": _row("blurred", 0.44), "fdn": _row("fdn", 0.40)}
    text = "\n".join(suite._fig7_part({1: level1, 2: level2, 3: level3}, {}))
    assert "| FDN | 0.5200 | 0.4500 | 0.4000 | -0.0700 | -0.1200 |" in text
    assert "| ours, loss=all | 0.5300 | 0.5000 |  | -0.0300 |  |" in text
    assert (
        "×2: highest ODS ours, loss=all (0.5000, blurred 0.4600); smallest drop among the deblurring "
        "methods ours, loss=all (-0.0300)." in text
    )
    assert "×3: 1 of 3 methods not scored yet." in text


def test_rerun_verdict_on_made_up_rows():
    suite = _script("paper_suite")
    assert suite._rerun_verdict({"fdn_12-20": _row("fdn_12-20", 0.52)}) == []  # incomplete: no line
    rows = {"ours_none_lr3e-4_12-20": _row("ours", 0.53), "fdn_12-20": _row("fdn", 0.52)}
    [line] = suite._rerun_verdict(rows)
    assert "mean ODS over 1 seed(s) ours (loss=none) 0.5300, FDN 0.5200, ours ahead by 0.0100;" in line
    rows["fdn_12-20_s1"] = _row("fdn", 0.54)  # FDN's mean 0.53; ours has one seed only
    assert "over 1 seed(s) ours (loss=none) 0.5300, FDN 0.5300, FDN level or ahead" in suite._rerun_verdict(rows)[0]


def test_suite_verdict_on_made_up_rows():
    suite = _script("paper_suite")
    stages = {n: _row(f"stages_n{n}", ods) for n, ods in ((2, 0.50), (4, 0.52))}
    level1 = {"blurred": _row("blurred", 0.48), "fdn": _row("fdn", 0.52), "ours_all": _row("ours_all", 0.53)}
    level3 = {"blurred": _row("blurred", 0.46), "fdn": _row("fdn", 0.40), "ours_all": _row("ours_all", 0.50)}
    fig4, fig7 = suite._suite_verdict(stages, {1: level1, 3: level3})
    assert fig4.startswith("* **Fig. 4:** under one 10-minute budget the best N is 4 (ODS 0.5200; N = 2: 0.5000)")
    assert fig7 == (
        "* **Fig. 7, held:** at ×3 ours, loss=all still beat the blurred input (0.4600); ours drops "
        "-0.0300 from ×1 against the blurred input's -0.0200 (the paper: ours drops least)."
    )
    level3["ours_all"] = _row("ours_all", 0.45)  # ours now drops -0.08, still less than FDN's -0.12
    assert suite._suite_verdict({}, {1: level1, 3: level3})[0].startswith("* **Fig. 7, held:** at ×3 no method")
    level3["fdn"] = _row("fdn", 0.50)  # FDN drops -0.02, less than ours' -0.08
    assert suite._suite_verdict({}, {1: level1, 3: level3})[0].startswith("* **Fig. 7, not held:** at ×3 FDN still")


def test_table1_multirun_scoring_finds_jobs_resumes_and_builds_the_table(tmp_path, capsys):
    score = _script("score_table1_multirun")
    multirun = tmp_path / "multirun"
    for job, (loss, seed, finished) in enumerate(
        [("none", 0, True), ("all", 0, True), ("none", 1, True), ("all", 1, True), ("output", 0, False)]
    ):
        (multirun / str(job) / ".hydra").mkdir(parents=True)
        (multirun / str(job) / ".hydra" / "overrides.yaml").write_text(f"- loss={loss}\n- seed={seed}\n")
        if finished:
            (multirun / str(job) / "checkpoints").mkdir()
            (multirun / str(job) / "checkpoints" / "last.ckpt").write_bytes(b"")
    found = score.jobs(multirun)
    assert sorted(found) == ["t1_all_s0", "t1_all_s1", "t1_none_s0", "t1_none_s1"]  # output's job has no checkpoint
    assert found["t1_all_s1"] == multirun / "3" / "checkpoints" / "last.ckpt"
    results = tmp_path / "rows"
    score.main([str(multirun), "--results", str(results), "--dry-run", "workers=4"])
    printed = capsys.readouterr().out
    assert f"name=t1_none_s1 results_dir={results} workers=4" in printed and printed.count("imuedge-eval") == 4
    # Every row scored already (an interrupted run resumed): nothing is evaluated, the table is built.
    results.mkdir()
    base = [0.50, 0.51, 0.52, 0.53, 0.54, 0.55]
    for name, ods in (("t1_none_s0", 0.50), ("t1_none_s1", 0.52), ("t1_all_s0", 0.55), ("t1_all_s1", 0.57)):
        _write_row(results, name, ods, [v + (0.05 if "all" in name else 0.0) for v in base])
    score.main([str(multirun), "--results", str(results)])
    text = (results / "table1.md").read_text()
    assert "| edge loss on every stage (`loss=all`) | 0, 1 | 0.5600 ± 0.0141 |" in text
    assert "imuedge-eval" not in capsys.readouterr().out.split("# Table 1")[0]


def test_table1_multirun_scoring_rejects_a_folder_without_jobs(tmp_path):
    score = _script("score_table1_multirun")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        score.jobs(tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match="sets loss= and seed="):
        score.jobs(tmp_path)
