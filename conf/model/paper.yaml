# The paper's sizes: DnCNN 17 layers × 64 channels, DP-UNet 64-128-256-256, N = 4 (for a GPU).
family: tls              # imuedge.lit.MODULE_FAMILIES: tls (ours) | ircnn | fdn | deblurgan_v2
preset: paper
overrides: {}
lr: 1.0e-4
lambda_lr: null         # learning rate of learned λ (overrides.learn_lambdas=true); null = lr
weight_decay: 0.0
