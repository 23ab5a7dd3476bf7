# The paper's sizes: DnCNN 17 layers × 64 channels, DP-UNet 64-128-256-256, N = 4 (for a GPU).
defaults:
  - small
  - _self_
preset: paper
