# ours_cpu without batch norm in its DnCNNs and DP-UNets (issue 24): a smaller network whose training
# step is 0.84 x ours_cpu's at batch 4 (experiments/results/train_step_benchmark.md), so 11-26 % more
# steps fit in a CPU budget; on the BSDS500 validation split it scored as well as ours_cpu after 10
# minutes (ODS 0.5017 vs 0.4967 the same day; experiments/results/lr_grid/bsds500_val_batch_norm),
# lr 1e-4 chosen there from 1e-4 / 3e-4 / 1e-3. Not the default: after 30 minutes its test row is a
# little below ours_cpu's (ODS 0.5181 vs 0.5200, AP 0.431 vs 0.450; eval/bsds500_batch_norm_test).
defaults:
  - ours_cpu
  - _self_
lr: 1.0e-4
overrides: {learn_lambdas: true, padding: 64, lambdas: [2.0, 0.5], batch_norm: false}
