# loss=none: Nan & Ji's eq. (12), no edge information
defaults:
  - base
  - _self_
mode: none
