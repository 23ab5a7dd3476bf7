# The paper's §3.4 values, literally (σ of m/s² where it prints m²/s), with the generator it
# follows (every 200 Hz sample drawn independently, rotation centre shifted by N(0, W/4), N(0, H/4)).
# Focal length and depth are not given there; these match the handshake preset.
rate_hz: 200.0
exposure: [0.02, 0.2]            # s, uniform
gyro_std: [1.0e-6, 1.0e-6, 0.1]  # rad/s about x, y, z: roll only
accel_std: [1.0e-3, 1.0e-3, 1.0e-5]  # m/s²
process: white
correlation_time: 0.1            # s (unused by "white")
delay_mean: 0.03                 # s, camera–IMU clock delay t_d ~ N(0.03, 0.01²)
delay_std: 0.01
noise_ratio: 0.1                 # sensor noise std = 0.1 × each axis' std
focal: 500.0                     # px
depth: 2.0                       # m
principal_offset: 0.25           # rotation-centre shift std, fraction of W and H
