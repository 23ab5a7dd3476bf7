#!/usr/bin/env bash
# Issue 36: learned stages that start at f⁰ (λ⁽⁰⁾ = 0.5; stages at λ = 8 so that an untrained stage
# nearly keeps f⁰, or `keep`: u starts as the residual, so it keeps it at λ = 0.5) trained 30 minutes
# on recovered kernels, one variant per name. Every variant shares the recipe of the committed
# `ours_all_rec_l8` row (experiments/results/delay/README.md) and changes one thing; the delays of
# the run's patches come from the delay cache (experiments/delay/precompute_delays.py).
#
#   experiments/delay/issue36_variants.sh VARIANT [MINUTES]
#
# Then score every stage on 30 validation images at σ = 1 and 2:
#   python experiments/diagnostics/diagnose_stages.py --checkpoint logs/table2_bsds_cpu/i36_VARIANT/checkpoints/last.ckpt \
#     --name i36_VARIANT --sigmas 1 2 --out experiments/results/diagnostics/bsds500_val30_sigma
set -euo pipefail
variant=$1 minutes=${2:-30}
lr=3e-4
base=('~callbacks.progress' threads=1 +model.overrides.learn_lambdas=true
      +model.overrides.padding=64 data.recenter_kernel=true)
# σ = 2 edge head: Kornia's thresholds are absolute, so they follow the unit step (2.59 → 1.50).
sigma2=(loss.edge_head.sigma=2.0 loss.edge_head.kernel_size=13 loss.edge_head.low_threshold=0.116
        loss.edge_head.high_threshold=0.29 loss.edge_head.temperature=0.058)
loss=loss=tolerant lambdas='+model.overrides.lambdas=[0.5,8.0]' extra=()
# VARIANT is one or more changes joined by "+", e.g. keep+ew10.
IFS=+ read -ra changes <<< "$variant"
for change in "${changes[@]}"; do
  case "$change" in
    all_l8) ;;                                                        # the committed recipe, 3 × its steps
    1stage) extra+=(+model.overrides.num_iters=1) ;;                  # greedy: stage 1 alone
    s2) extra+=("${sigma2[@]}") ;;                                    # the edge loss at σ = 2
    ew10) extra+=(loss.image_weight=10.0) ;;                          # the edge term dominant
    ew0) extra+=(loss.image_weight=0.0) ;;                            # the edge loss alone (no eq. 12)
    unbal) extra+=(loss.balance=false) ;;                             # texture edges (negatives) weigh as much as boundaries
    none) loss=loss=none ;;                                           # eq. (12) alone
    lr*) lr=${change#lr} ;;                                            # another learning rate, e.g. lr1e-3 (item 4e)
    c256) extra+=(data.crop_size=256) ;;                              # the paper's 256² training crops (item 4d)
    prior) extra+=("model.init_weights=${PRIOR:-logs/priors/prior_keep1.pt}") ;;  # from a pretrained z-prior (item 4b: experiments/delay/pretrain_prior.py)
    keep) extra+=(+model.overrides.keep_estimate=true) lambdas='+model.overrides.lambdas=[0.5,0.5]' ;;  # u starts as the residual: every untrained stage returns f⁰, at the stages' own λ
    *) echo "unknown change $change in $variant" >&2; exit 2 ;;
  esac
done
# EVERY=N also keeps a checkpoint every N steps, to score a stage along training
# (checkpoints/stepNNNNNN.ckpt: Lightning's default name holds '=', which a Hydra override cannot take).
if [ -n "${EVERY:-}" ]; then
  extra+=(+callbacks.periodic._target_=lightning.pytorch.callbacks.ModelCheckpoint
          '+callbacks.periodic.dirpath=${paths.output_dir}/checkpoints' "+callbacks.periodic.filename='step{step:06d}'"
          +callbacks.periodic.auto_insert_metric_name=false
          "+callbacks.periodic.every_n_train_steps=$EVERY"
          +callbacks.periodic.save_top_k=-1)
fi
EVAL=none experiments/delay/train_recovered.sh "i36_${variant//+/_}" "$minutes" "${base[@]}" "model.lr=$lr" "$lambdas" "$loss" "${extra[@]}"
