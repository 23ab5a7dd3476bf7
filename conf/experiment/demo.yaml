# @package _global_
# The README's main job: dead-leaves 128 × 128, small model, a few minutes on 2 CPU cores.
# It keeps the mild shake and its 65-px support: the calibrated `handshake` (blur of ~30 px,
# supports of 129) is for the paper's protocol on BSDS500 (experiment=bsds_cpu) and would make
# this smoke job several times slower on 128² scenes.
defaults:
  - override /imu: handshake_mild
data:
  kernel_size: 65
  lengths: {train: 256, val: 16, test: 32}
  batch_size: 4
  eval_batch_size: 4
trainer:
  max_epochs: 3
