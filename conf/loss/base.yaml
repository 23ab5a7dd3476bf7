# What every loss setting shares; loss/{none,output,all,tolerant}.yaml set `mode` and change the rest.
# (Not a setting of its own: it has no mode.)
mode: ???                # none (eq. 12) | output (edge BCE on the output) | all (eq. 14, every stage)
mu: 0.8                  # weight of the intermediate stages' edge loss (loss=all)
balance: false           # HED class balancing of the edge BCE
image_weight: 0.0        # weight of eq. (12) added to an edge loss
tolerance: 0             # edge loss: a true edge counts as found within this many px, pixels near it are ignored (the target is not widened)
edge_head:               # CannyEdgeHead, thresholds in Kornia 0.9 units (unit step ≈ 2.59 at σ = 1, 1.50 at σ = 2)
  low_threshold: 0.2
  high_threshold: 0.5
  temperature: 0.1
  sigma: 1.0             # the detector's Gaussian: train the edge loss at the σ the evaluation scores (edge_sigma)
  kernel_size: 5         # its odd support (5 at σ = 1, 2⌈3σ⌉ + 1 = 13 at σ = 2, as imuedge-eval's)
  soft: nms              # nms (paper: suppressed magnitude) | gradient (before suppression: can create edges)
