# @package _global_
# The README's main job: dead-leaves 128 × 128, small model, a few minutes on 2 CPU cores.
data:
  lengths: {train: 256, val: 16, test: 32}
  batch_size: 4
  eval_batch_size: 4
trainer:
  max_epochs: 3
