# imuedge-data-stats: blur extent and kernel error of an IMU preset at an error level.
# e.g. `imuedge-data-stats imu=paper error_level=2`, or a sweep: `imuedge-data-stats -m imu=paper,handshake error_level=1,2,3`
defaults:
  - imu: handshake
  - _self_
  - override hydra/job_logging: imuedge

error_level: 1.0
num_traces: 2000
image_size: [256, 256]     # (H, W): the kernel is the image centre's (training patches are 256 × 256)
num_poses: 30
kernel_size: 129           # the data set's support: draws beyond it are redrawn there; reported here
measure_kernel_size: 257   # support used to measure, so that no draw is cut
seed: 0
output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/data_stats/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/data_stats/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
