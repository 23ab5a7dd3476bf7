# What every loss setting shares; loss/{none,output,all,tolerant}.yaml set `mode` and change the rest.
# (Not a setting of its own: it has no mode.)
mode: ???                # none (eq. 12) | output (edge BCE on the output) | all (eq. 14, every stage)
mu: 0.8                  # weight of the intermediate stages' edge loss (loss=all)
balance: false           # HED class balancing of the edge BCE
image_weight: 0.0        # weight of eq. (12) added to an edge loss
tolerance: 0             # edge loss: a true edge counts as found within this many px, pixels near it are ignored (the target is not widened)
edge_head:               # CannyEdgeHead, thresholds in Kornia 0.9 units (unit step ≈ 2.59)
  low_threshold: 0.2
  high_threshold: 0.5
  temperature: 0.1
  soft: nms              # nms (paper: suppressed magnitude) | gradient (before suppression: can create edges)
