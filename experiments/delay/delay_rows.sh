#!/usr/bin/env bash
# Issue 22: the BSDS500 rows that judge the kernel alone, with each kernel source on the same
# blurred images (the training-free methods need no checkpoint):
#   estimated     the measured IMU window, delayed by t_d (today's kernel)
#   recovered     the delay found in the blurred image (imuedge.delay.estimate_delay)
#   mean_delay    oracle: the delay distribution's mean (a calibrated mean offset)
#   oracle_delay  oracle: the true delay (only the gyro noise is left)
#   exact         oracle: the true kernel
#
#   experiments/delay/delay_rows.sh SPLIT LIMIT METHOD SOURCE...   e.g.  val 30 hl recovered oracle_delay
#
# Rows: experiments/results/eval/bsds500_delay_<SPLIT>[_<LIMIT>]/<METHOD>_<SOURCE>.json (LIMIT "all":
# every image). One core each (workers=1, one torch thread); HL takes ~6 min for the 200 test images.
set -euo pipefail
split=$1 limit=$2 method=$3
shift 3
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}" MKL_NUM_THREADS="${MKL_NUM_THREADS:-1}"
if [ "$limit" = all ]; then limit_arg=(); suffix=""; else limit_arg=("limit=$limit"); suffix="_$limit"; fi
results="experiments/results/eval/bsds500_delay_${split}${suffix}"
for source in "$@"; do
  imuedge-eval data=bsds500 "split=$split" "method=$method" "data.kernel_source=$source" \
    "name=${method}_${source}" "results_dir=$results" workers=1 "${limit_arg[@]}"
done
