# @package _global_
# The README's main job: dead-leaves 128 × 128, small model, a few minutes on 2 CPU cores.
# It keeps the mild shake and its 65-px support: the calibrated `handshake` (blur of ~30 px,
# supports of 129) is for the paper's protocol on BSDS500 (experiment=bsds_cpu) and would make
# this smoke job several times slower on 128² scenes.
# The recipe is the one that beats the blurred input (docs/results.md, issue 11): the paper's
# loss=all made trainable (the edge loss on the unsuppressed gradient magnitude with the
# benchmark's 2-px tolerance and class balance, plus 1000 × eq. 12), model=ours_cpu (lr 3e-4,
# learned λ starting from (2, 0.5), f-steps padded by 64 px), training kernels re-centred on the
# true centroid. model=fdn|ircnn|deblurgan_v2 replace ours_cpu as usual.
# With model=small and loss=all as they are (the paper's fixed λ = (0.005, 0.5), lr 1e-4, the
# suppressed-edge BCE alone; zero-initialised last layers) the
# same 192 steps end below the blurred input (test PSNR 20.40 vs 21.81 dB, edge F 0.30 vs 0.63).
defaults:
  - override /imu: handshake_mild
  - override /model: ours_cpu
# The network's kernel is the measured log at the delay recovered from each blurred scene
# (issue 36: +5.6 dB test PSNR over the paper's estimated kernel, whose clock delay is not
# corrected); each delay is searched once and kept in data.delay_cache_dir, so only the first run
# on a machine pays for it. `data.kernel_source=estimated` is the paper's kernel.
data:
  kernel_size: 65
  lengths: {train: 256, val: 16, test: 32}
  batch_size: 4
  eval_batch_size: 4
  recenter_kernel: true
  kernel_source: recovered
loss:                    # loss=tolerant's settings, as fields so that `-m loss=none,output,all` sweeps keep them
  balance: true
  tolerance: 2
  image_weight: 1000.0
  edge_head:
    soft: gradient
trainer:
  max_epochs: 3
