# @package _global_
# The paper's Fig. 4 at paper scale (issue 13): ODS against the number of stages N = 1 … 6, the
# paper's loss and network otherwise, as one SLURM array of 6 one-GPU jobs:
#   imuedge-train experiment=paper_stages
# Score each job with imuedge-eval method=checkpoint on the test split. Not run on the CPU machines.
defaults:
  - override /data: bsds500
  - override /model: paper
  - override /loss: all
  - override /trainer: gpu
  - override /hydra/launcher: slurm
data:
  batch_size: 4
  num_workers: 8
trainer:
  max_epochs: 100
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      ++model.overrides.num_iters: 1,2,3,4,5,6
