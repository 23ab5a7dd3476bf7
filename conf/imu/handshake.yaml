# A hand-held camera: smooth pitch/yaw-dominated shake (see the README, "Synthetic data", for the
# values and the blur they produce). Same error model as the paper.
rate_hz: 200.0
exposure: [0.02, 0.2]
gyro_std: [0.15, 0.15, 0.03]     # rad/s: pitch and yaw 5× roll
accel_std: [0.1, 0.1, 0.05]      # m/s²
process: smooth
correlation_time: 0.1            # s: shake is smooth over an exposure
delay_mean: 0.03
delay_std: 0.01
noise_ratio: 0.1
focal: 500.0
depth: 2.0
principal_offset: 0.0
