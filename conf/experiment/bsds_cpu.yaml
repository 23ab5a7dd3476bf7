# @package _global_
# The CPU-scale protocol of issue 11 (Table 2 on the paper's data): BSDS500 training patches,
# blurred whole (256²) with the calibrated `handshake` shake and then cropped to 128² at random,
# so every step sees fresh patches (48,000 in an epoch; a 30-minute budget uses ~6,000); the
# same wall-clock budget for every method (trainer.max_time); a quick validation on 8 val images
# every 200 steps, with last.ckpt written each time (resumable). No test here: each run is scored
# afterwards with `imuedge-eval method=checkpoint data=bsds500 split=val|test`.
#   imuedge-train experiment=bsds_cpu model.lr=1e-3 loss=none
defaults:
  - override /data: bsds500
data:
  crop_size: 128
  batch_size: 4
  eval_batch_size: 1
trainer:
  max_time: "00:00:30:00"
  max_epochs: -1
  val_check_interval: 200
  check_val_every_n_epoch: null
  limit_val_batches: 8
  log_every_n_steps: 20
test: false
