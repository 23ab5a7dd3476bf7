# @package _global_
# The paper's Table 1 at paper scale, with seeds (issue 13): the three losses × 3 seeds on the
# paper's data and network, 100 epochs each, as one SLURM array of 9 one-GPU jobs:
#   imuedge-train experiment=paper_table1
# Each job is an ordinary run (its own folder under multirun/…/<job>/ with metrics.json and
# checkpoints); then one command scores every job on the test split and builds the table (mean ±
# std per loss, paired tests): python experiments/paper/score_table1_multirun.py logs/train/multiruns/<date>
# On a workstation: hydra/launcher=joblib (or basic) instead.
# Not run on this project's CPU machines (a GPU-scale schedule).
defaults:
  - override /data: bsds500
  - override /model: paper
  - override /trainer: gpu
  - override /hydra/launcher: slurm
data:
  batch_size: 4
  num_workers: 8
  seed: ${seed}          # each seed draws its own training patches too (the test set is imuedge-eval's own)
trainer:
  max_epochs: 100
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      loss: none,output,all
      seed: 0,1,2
