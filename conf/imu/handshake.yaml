# A hand-held camera: smooth pitch/yaw-dominated shake, calibrated so that the blur costs what the
# paper's blur costs: on the BSDS500 validation split, scored with the imuedge-eval protocol
# (every row aligned), blurred images lose 0.064 ODS to sharp ones (paper: 0.069; gyro σ ×3 of
# this preset's first version gave 0.045, ×4 0.060, ×5 0.064: experiments/results/calibration/).
# Same error model as the paper. Needs kernel_size 129 (the data configs' default).
rate_hz: 200.0
exposure: [0.02, 0.2]
gyro_std: [0.75, 0.75, 0.15]     # rad/s: pitch and yaw 5× roll (×5 of handshake_mild)
accel_std: [0.1, 0.1, 0.05]      # m/s²
process: smooth
correlation_time: 0.1            # s: shake is smooth over an exposure
delay_mean: 0.03
delay_std: 0.01
noise_ratio: 0.1
focal: 500.0
depth: 2.0
principal_offset: 0.0
