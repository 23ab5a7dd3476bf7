# @package _global_
# Table 2 at CPU scale: ours (small TLS, loss=all) and the three retrained competitors, each on the
# same embedded dead-leaves data (256 training patches of 128², 20 epochs), as one sweep:
#   imuedge-train experiment=table2_cpu            (then imuedge-eval method=checkpoint per job)
# With data=bsds500 the same sweep trains on the paper's synthetic BSDS500 patches. It keeps the
# mild shake its README results were measured with (the paper's protocol is experiment=bsds_cpu).
defaults:
  - override /imu: handshake_mild
data:
  kernel_size: 65
  lengths: {train: 256, val: 16, test: 32}
  batch_size: 4
  eval_batch_size: 4
trainer:
  max_epochs: 20
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model: small,ircnn,fdn,deblurgan_v2
