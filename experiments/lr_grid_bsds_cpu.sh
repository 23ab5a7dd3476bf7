#!/usr/bin/env bash
# The learning-rate grid of Table 2 at CPU scale (issue 11): every learned method trained for
# MINUTES (default 10) on the bsds_cpu protocol at each lr of the same 3-value grid, each scored on
# the 100 BSDS500 validation images; the best lr of each method is the one its 30-minute test row uses.
#
#   experiments/lr_grid_bsds_cpu.sh [MINUTES]      # two runs at a time, one torch thread each
#
# Rows land in experiments/results/lr_grid/bsds500_val (results.md); runs in logs/table2_bsds_cpu/grid_*.
set -euo pipefail
minutes=${1:-10}
ours="loss=all loss.edge_head.soft=gradient loss.balance=true loss.tolerance=2 loss.image_weight=1000.0 \
+model.overrides.learn_lambdas=true +model.overrides.padding=64 +model.overrides.lambdas=[2.0,0.5] data.recenter_kernel=true"
jobs=()
for lr in 1e-4 3e-4 1e-3; do
  jobs+=("grid_ours_all_lr$lr model.lr=$lr $ours")
  jobs+=("grid_fdn_lr$lr model=fdn model.lr=$lr")
  jobs+=("grid_deblurgan_v2_lr$lr model=deblurgan_v2 model.lr=$lr")
  jobs+=("grid_ircnn_lr$lr model=ircnn model.lr=$lr")
done
export RESULTS=experiments/results/lr_grid/bsds500_val
mkdir -p logs/table2_bsds_cpu "$RESULTS"
printf '%s\n' "${jobs[@]}" | xargs -P 2 -I JOB sh -c \
  'set -- JOB; name=$1; shift; experiments/table2_bsds_cpu.sh "$name" val '"$minutes"' "~callbacks.progress" "$@" \
   > "logs/table2_bsds_cpu/$name.log" 2>&1 && echo "done $name" || echo "FAILED $name"'
