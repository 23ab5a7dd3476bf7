# DeblurGAN-v2 (Kupyn et al. 2019), blind (no kernel, no IMU): FPN generator on a MobileNetV2
# backbone built untrained, output clamp(tanh(.) + input), double-scale (patch + full image)
# relativistic least-squares discriminator. `model.preset=paper` is FPN-MobileNet's size
# (width 1.0, 64/128 filters, ndf 64); `small` (width 0.5, 32/64, ndf 16) trains on 2 CPU cores.
# Manual optimisation: one D and one G step per batch, so trainer.max_steps counts 2 per batch.
# Under DDP use trainer.strategy=ddp_find_unused_parameters_true.
_target_: imuedge.competitors.training.DeblurGANv2Module   # family deblurgan_v2
preset: small
overrides: {}            # DeblurGANv2Generator arguments, e.g. {num_filters: 16, num_filters_fpn: 32}
lr: 1.0e-4               # Adam for G and D (the original's)
weight_decay: 0.0
edge_head: ${loss.edge_head}   # the edge head of the metrics and panels (this method trains with its own loss)
panel_every: 1
# Its own arguments:
discriminator_overrides: {}   # DoubleScaleDiscriminator arguments, e.g. {ndf: 8}
adv_lambda: 0.001      # the released config (the paper says 0.01)
pixel_weight: 0.5      # content loss: 0.5 MSE, as the original
gradient_weight: 0.25  # replaces the 0.006 VGG19-conv3_3 term (needs ImageNet weights): L1 of Sobel gradients
pool_size: 50          # past discriminator predictions in the relativistic means
