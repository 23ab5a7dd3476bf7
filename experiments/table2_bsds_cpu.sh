#!/usr/bin/env bash
# Table 2 at CPU scale on the paper's protocol (issue 11): one learned method trained on BSDS500
# training patches (experiment=bsds_cpu: 256² patches blurred with the calibrated handshake shake,
# cropped to 128², fresh every step) for a wall-clock budget, then its last checkpoint scored on a
# BSDS500 split by imuedge-eval, into the folder every other row of that split is in.
#
#   experiments/table2_bsds_cpu.sh NAME SPLIT MINUTES [imuedge-train overrides...]
#
#   NAME     row name (and run folder logs/table2_bsds_cpu/NAME)
#   SPLIT    val (learning-rate grid, shorter budgets) or test (the table's rows)
#   MINUTES  trainer.max_time budget (the table: 30; the grid: 10)
#
# Rows run on 2026-12-16 (one torch thread each, two jobs sharing the 2 cores):
#   ours (loss=all, tolerant edge loss + eq. 12, the fixes of docs/results.md):
#     experiments/table2_bsds_cpu.sh ours_all test 30 loss=all loss.edge_head.soft=gradient loss.balance=true \
#       loss.tolerance=2 loss.image_weight=1.0 model.lr=1e-3 +model.overrides.learn_lambdas=true \
#       +model.overrides.padding=64 +model.overrides.lambdas=[2.0,0.5] data.recenter_kernel=true
#   ours (loss=none), the same without the edge loss: loss=none instead of the loss.* settings.
# The competitors, not yet run on this protocol: model=fdn | ircnn | deblurgan_v2 with model.lr from the grid.
set -euo pipefail
name=$1 split=$2 minutes=$3
shift 3
run="logs/table2_bsds_cpu/$name"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}" MKL_NUM_THREADS="${MKL_NUM_THREADS:-1}"
imuedge-train experiment=bsds_cpu "trainer.max_time=00:00:$minutes:00" "hydra.run.dir=$run" "$@"
results="experiments/results/eval/bsds500_calibrated"
[ "$split" = "val" ] && results="experiments/results/diagnostics/bsds500_val"
# RESULTS: another results folder (the learning-rate grid writes to experiments/results/lr_grid/bsds500_val).
results="${RESULTS:-$results}"
# EVAL_CACHE: an optional folder for imuedge-eval's generated items (shared by the rows of a split).
imuedge-eval data=bsds500 "split=$split" method=checkpoint "checkpoint=$run/checkpoints/last.ckpt" "name=$name" \
  "results_dir=$results" workers=1 ${EVAL_CACHE:+"data.cache_dir=$EVAL_CACHE"}
