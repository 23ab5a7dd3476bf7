# A TLSDeblur that trains on 2 CPU cores (docs/performance.md has its size and speed).
family: tls              # imuedge.lit.MODULE_FAMILIES: tls (ours) | ircnn | fdn | deblurgan_v2
preset: small
overrides: {}            # TLSDeblur arguments replacing the preset's, e.g. {num_iters: 2}
lr: 1.0e-4
lambda_lr: null         # learning rate of learned λ (overrides.learn_lambdas=true); null = lr
weight_decay: 0.0
