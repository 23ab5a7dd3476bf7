# A TLSDeblur that trains on 2 CPU cores (docs/performance.md has its size and speed).
# Every conf/model/*.yaml names its LightningModule in _target_ and holds its arguments: the first
# six are the same for every method (imuedge.lit.DeblurModule), the rest are the method's own.
_target_: imuedge.lit.DeblurEdgeModule   # ours (family tls); competitors: model=ircnn | fdn | deblurgan_v2
preset: small
overrides: {}            # TLSDeblur arguments replacing the preset's, e.g. {num_iters: 2}
lr: 1.0e-4
weight_decay: 0.0
edge_head: ${loss.edge_head}
panel_every: 1           # an example panel every this many validation epochs (0: never)
# Ours trains with the loss group's settings (loss=none | output | all | tolerant).
loss: ${loss.mode}
mu: ${loss.mu}
balance: ${loss.balance}
image_weight: ${loss.image_weight}
tolerance: ${loss.tolerance}
lambda_lr: null          # learning rate of learned λ (overrides.learn_lambdas=true); null = lr
init_weights: null       # start from these network weights (a checkpoint of ours or a TLSDeblur state dict), e.g. a pretrained prior
