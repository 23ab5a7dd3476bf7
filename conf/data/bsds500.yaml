# The paper's data set: BSDS500 train patches (48,000 of 256 × 256), whole val (100) and test (200)
# images. root: null reads $IMUEDGE_BSDS500 or ../shared/BSDS500.
_target_: imuedge.data.BlurEdgeDataModule
source: bsds500
root: null
imu: ${imu}
error_level: 1
seed: 0
kernel_size: 65          # use 129 for error_level 2 and 3 (longer exposures)
num_poses: 30
noise_std: 0.01
channels: 1
edge_rule: mean
image_size: 256          # unused for BSDS500 (patches are 256 × 256)
lengths: null
batch_size: 4
eval_batch_size: 1       # whole images in two orientations
num_workers: 0           # on 2 cores in-process generation is fastest (experiments/results/data_benchmark.md); use 2+ with spare cores
cache_dir: null
prefill_cache: false
