# loss=output: edge BCE on the final output only
defaults:
  - base
  - _self_
mode: output
