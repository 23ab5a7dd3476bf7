# The paper's data set: BSDS500 train patches (48,000 of 256 × 256), whole val (100) and test (200)
# images. root: null reads $IMUEDGE_BSDS500 or ../shared/BSDS500.
defaults:
  - base
  - _self_
source: bsds500
image_size: 256          # unused for BSDS500 (patches are 256 × 256)
lengths: null
eval_batch_size: 1       # whole images in two orientations
