# What both data sets share; data/{deadleaves,bsds500}.yaml set the source and change the rest.
# (Not a setting of its own: it has no source.) Arguments of imuedge.data.BlurEdgeDataModule.
_target_: imuedge.data.BlurEdgeDataModule
source: ???              # deadleaves (procedural, embedded) | bsds500 (the paper's)
root: null
imu: ${imu}
error_level: 1
seed: 0
kernel_size: 129         # the calibrated handshake blur needs it (65 fits handshake_mild at level 1)
num_poses: 30
noise_std: 0.01
channels: 1
edge_rule: mean
image_size: ???
lengths: ???             # items per split ({train: N, val: N, test: N}); null: the whole data set
batch_size: 4
eval_batch_size: ???
num_workers: 0           # on 2 cores in-process generation is fastest (experiments/results/data_benchmark.md); use 2+ with spare cores
cache_dir: null
prefill_cache: false
crop_size: null          # training split: a random crop of this size after blurring (e.g. 128)
recenter_kernel: false   # training split: move the estimated kernel's centroid onto the true one's
kernel_source: estimated  # the network's kernel: estimated (erroneous IMU) | recovered (delay found in the image) | oracles: mean_delay, oracle_delay, exact
delay_estimator: {}       # kernel_source=recovered: options of imuedge.delay.estimate_delay, e.g. {criterion: likelihood}
# kernel_source=recovered: each item's recovered delay is searched once and stored here (one small JSON
# a item, in a folder keyed by every data setting), then read back by every later run; null: search every time
delay_cache_dir: ${oc.env:IMUEDGE_CACHE,.cache/imuedge}/delays
