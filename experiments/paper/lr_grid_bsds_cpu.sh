#!/usr/bin/env bash
# The learning-rate grid of Table 2 at CPU scale (issue 11): every learned method trained for
# MINUTES (default 10) on the bsds_cpu protocol at each lr of the same 3-value grid, each scored on
# the 100 BSDS500 validation images; the best lr of each method is the one its 30-minute test row uses.
#
#   experiments/paper/lr_grid_bsds_cpu.sh [MINUTES]      # two runs at a time, one torch thread each
#
# Rows land in experiments/results/lr_grid/bsds500_val (results.md); runs in logs/table2_bsds_cpu/grid_*.
set -euo pipefail
minutes=${1:-10}
export RESULTS=experiments/results/lr_grid/bsds500_val
mkdir -p logs/table2_bsds_cpu "$RESULTS"
# The runs (name, lr and overrides per method) come from table2_from_grid.py, which also reads the grid.
python experiments/paper/table2_from_grid.py --grid-jobs | xargs -P 2 -I JOB sh -c \
  'set -- JOB; name=$1; shift; experiments/paper/table2_bsds_cpu.sh "$name" val '"$minutes"' "~callbacks.progress" "$@" \
   > "logs/table2_bsds_cpu/$name.log" 2>&1 && echo "done $name" || echo "FAILED $name"'
