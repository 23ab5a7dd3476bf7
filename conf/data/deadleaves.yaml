# The embedded default: procedural dead-leaves scenes (no download), 128 × 128, blurred by the
# `imu` preset. Lengths are per split; every item is reproducible from (seed, split, index).
defaults:
  - base
  - _self_
source: deadleaves
image_size: 128
lengths: {train: 4096, val: 32, test: 64}
eval_batch_size: 4
