# The embedded default: procedural dead-leaves scenes (no download), 128 × 128, blurred by the
# `imu` preset. Lengths are per split; every item is reproducible from (seed, split, index).
_target_: imuedge.data.BlurEdgeDataModule
source: deadleaves
root: null
imu: ${imu}
error_level: 1
seed: 0
kernel_size: 129         # the calibrated handshake blur needs it (65 fits handshake_mild at level 1)
num_poses: 30
noise_std: 0.01
channels: 1
edge_rule: mean
image_size: 128
lengths: {train: 4096, val: 32, test: 64}
batch_size: 4
eval_batch_size: 4
num_workers: 0
cache_dir: null
prefill_cache: false
crop_size: null          # training split: a random crop of this size after blurring (e.g. 128)
recenter_kernel: false   # training split: move the estimated kernel's centroid onto the true one's
kernel_source: estimated  # the network's kernel: estimated (erroneous IMU) | recovered (delay found in the image) | oracles: mean_delay, oracle_delay, exact
delay_estimator: {}       # kernel_source=recovered: options of imuedge.delay.estimate_delay, e.g. {criterion: likelihood}
