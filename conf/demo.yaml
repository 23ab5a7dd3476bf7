# imuedge-demo: simulate a hand-held camera's IMU trace over one exposure, render the blur kernel
# it implies at the centre and on a 3 × 3 grid of pixels, blur a procedural scene with the exact
# spatially varying model (eq. 1), and write a PNG panel. Override anything on the command line,
# e.g. `imuedge-demo exposure=0.15 shake.rate_std=[0.8,0.8,0.2]`.
seed: 0
image_size: 256          # px, square scene
focal: 500.0             # px
depth: 2.0               # m, fronto-parallel scene plane
exposure: 0.1            # s, shutter open → close
imu_rate: 200.0          # Hz
num_poses: 60            # poses over the exposure (≥ blur length in px keeps kernels continuous)
kernel_size: 65          # px, odd
shake:
  rate_std: [0.5, 0.5, 0.3]     # rad/s about x (pitch), y (yaw), z (roll)
  accel_std: [0.3, 0.3, 0.1]    # m/s², gravity removed
  frequency: 6.0                # Hz, typical hand tremor band centre
output: ${hydra:runtime.output_dir}/demo_panel.png

hydra:
  run:
    dir: outputs/demo/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
