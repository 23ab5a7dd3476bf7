#!/usr/bin/env bash
# Real captures (issue 12): imuedge-deblur on both shared captures with every method, the burst
# consistency of each, and the table of experiments/results/real/results.md.
#
#   experiments/real_deblur.sh [REAL_DIR]        # default ../shared/real
#
# The shipped model (tls) runs first with time_offset=auto; the other methods reuse its offset, so
# every row of a capture deblurs with the same kernels. Images go to outputs/real/ (never committed:
# the captures have no licence); only the reports (numbers) are copied into experiments/results/real/.
set -euo pipefail
real=${1:-../shared/real}
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}" MKL_NUM_THREADS="${MKL_NUM_THREADS:-1}"
results=experiments/results/real
run_capture() {  # name input calibration settings...
  local name=$1 input=$2 calibration=$3; shift 3
  mkdir -p "$results/$name"
  imuedge-deblur "input=$input" "calibration=$calibration" method=tls time_offset=auto "out=outputs/real/$name/tls" "$@"
  cp "outputs/real/$name/tls/report.json" "$results/$name/tls.json"
  offset=$(python -c "import json; print(json.load(open('$results/$name/tls.json'))['time_offset_s'])")
  for method in wiener hl; do
    imuedge-deblur "input=$input" "calibration=$calibration" "method=$method" "time_offset=$offset" \
      "out=outputs/real/$name/$method" "$@"
    cp "outputs/real/$name/$method/report.json" "$results/$name/$method.json"
  done
}
run_capture deepgyro_shield "$real/deepgyro-shield" experiments/real/deepgyro_shield.yaml \
  scale=0.5 kernel_size=201 grid=[3,4] offset_tile_size=256
run_capture mars_logger "$real/mars-logger" experiments/real/mars_logger.yaml \
  scale=0.5 kernel_size=65 grid=[4,2] offset_tile_size=128 offset_search=[-0.03,0.03] offset_step=0.003
python experiments/real_table.py "$results"
