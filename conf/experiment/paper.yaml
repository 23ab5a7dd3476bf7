# @package _global_
# The paper's setting (§4.1): BSDS500 synthetic data, paper-size network, Adam 1e-4, batch 4,
# 100 epochs, N = 4, loss = all. For a GPU: imuedge-train experiment=paper trainer=gpu
defaults:
  - override /data: bsds500
  - override /model: paper
  - override /loss: all
data:
  batch_size: 4
trainer:
  max_epochs: 100
