# @package _global_
# Table 2's learned competitors at the originals' sizes on the paper's data (for a GPU), as one
# sweep: imuedge-train experiment=competitors trainer=gpu (add hydra/launcher=submitit_slurm on a
# cluster). Ours at paper scale is experiment=paper.
defaults:
  - override /data: bsds500
data:
  batch_size: 4
trainer:
  max_epochs: 100
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model: ircnn,fdn,deblurgan_v2
      model.preset: paper
