# IRCNN (Zhang et al. 2017), non-blind (estimated kernel): a bank of 7-layer dilated CNN denoisers,
# trained on noisy sharp patches, plugged into 30 half-quadratic-splitting iterations with the
# original's noise-level and rho schedule. `model.preset=paper` is the original's 25 denoisers of
# 64 channels; `small` (5 denoisers, bands of 10/255, 24 channels) trains on 2 CPU cores.
# Under DDP use trainer.strategy=ddp_find_unused_parameters_true (one denoiser trains per step).
_target_: imuedge.competitors.training.IRCNNModule   # family ircnn
preset: small
overrides: {}            # imuedge.competitors.IRCNNDeblur arguments, e.g. {num_iters: 8}
lr: 1.0e-3               # Adam, DnCNN-style
weight_decay: 0.0
edge_head: ${loss.edge_head}   # the edge head of the metrics and panels (this method trains with its own loss)
panel_every: 1
# Its own arguments:
noise_std: 0.01        # noise of the blurred images (data.noise_std): sets the HQS schedule
final_sigma: null      # last denoiser level in 8-bit units; null: clamp(255 · noise_std, 1, 15)
