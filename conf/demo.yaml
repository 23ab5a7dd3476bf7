# imuedge-demo: draw one hand-held camera's IMU trace over one exposure with the data set's own
# simulator (an `imu` preset of conf/imu, default the calibrated `handshake`), render the blur
# kernel it implies at the centre and on a 3 × 3 grid of pixels, blur a procedural scene with the
# exact spatially varying model (eq. 1), and write a PNG panel. Override anything on the command
# line, e.g. `imuedge-demo exposure=0.15 imu=handshake_mild` or `imuedge-demo imu.gyro_std=[1,1,0.2]`.
defaults:
  - imu: handshake
  - _self_
  - override hydra/job_logging: imuedge

seed: 0
image_size: 256          # px, square scene
exposure: 0.1            # s, shutter open → close (the preset's exposure range is ignored)
num_poses: 60            # poses over the exposure (≥ blur length in px keeps kernels continuous)
kernel_size: 129         # px, odd; the calibrated shake needs 129 (as the data configs)
output: ${hydra:runtime.output_dir}/demo_panel.png

hydra:
  run:
    dir: outputs/demo/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
