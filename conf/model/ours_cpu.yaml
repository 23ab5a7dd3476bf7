# The small TLSDeblur with the changes that make it beat its blurred input on a CPU budget
# (issue 11, docs/results.md §2): learned λ starting from (2, 0.5) instead of the paper's fixed
# (0.005, 0.5), f-steps padded by 64 px (≥ k // 2 for supports up to 129), lr 3e-4 (chosen on the
# BSDS500 validation split). The README's main job uses it; model=small is the preset as it is.
defaults:
  - small
  - _self_
lr: 3.0e-4
overrides: {learn_lambdas: true, padding: 64, lambdas: [2.0, 0.5]}
