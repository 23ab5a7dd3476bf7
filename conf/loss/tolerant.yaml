# loss=tolerant: the paper's loss=all made trainable at CPU scale (docs/results.md, issue 11): the
# edge BCE on the unsuppressed gradient magnitude, with the boundary benchmark's 2-px tolerance and
# class balance, plus 1000 × eq. (12). The recipe of the README's main job and of the "ours, edge
# loss" rows; `loss=tolerant loss.mode=output` puts it on the output only.
defaults:
  - base
  - _self_
mode: all
balance: true
tolerance: 2
image_weight: 1000.0
edge_head:
  soft: gradient
