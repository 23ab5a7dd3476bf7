# FDN (Kruse et al. 2017), non-blind (estimated kernel): Fourier-deconvolution stages with learned
# 5x5 DCT filters, a CNN and an MLP weight per stage. `model.preset=paper` is the original's size
# (10 stages, CNN width 32); `small` (3 stages, width 16) trains on 2 CPU cores.
_target_: imuedge.competitors.training.FDNModule   # family fdn
preset: small
overrides: {}            # imuedge.competitors.FDN arguments, e.g. {num_stages: 2}
lr: 1.0e-3               # Adam (Keras' default; the original's value is unverified)
weight_decay: 0.0
edge_head: ${loss.edge_head}   # the edge head of the metrics and panels (this method trains with its own loss)
panel_every: 1
# Its own arguments:
greedy_steps: 32       # optimiser steps per stage in the greedy phase, then joint fine-tuning
                       # (the main job's 192 steps: 3 × 32 greedy + 96 joint; paper scale: ~1 epoch each)
noise_std: 0.01        # the data's noise level (data.noise_std), input of each stage's weight MLP
