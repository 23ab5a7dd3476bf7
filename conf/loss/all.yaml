# loss=all: eq. (14), edge BCE on every stage, mu = 0.8 on intermediate ones (the paper's method)
defaults:
  - base
  - _self_
mode: all
