# @package _global_
# Table 1 of the paper: the three losses at paper scale, as one sweep
# (imuedge-train experiment=ablation, add hydra/launcher=submitit_slurm on a cluster).
defaults:
  - override /data: bsds500
  - override /model: paper
data:
  batch_size: 4
trainer:
  max_epochs: 100
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      loss: none,output,all
