# The first hand-shake preset (until issue 11): a fifth of today's `handshake` gyro σ. Its BSDS500
# blur costs only 0.018 ODS (val, aligned) against the paper's 0.069; kept so that the results
# measured with it (tables in docs/ dated before 2026-12-16) can be reproduced by name.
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
