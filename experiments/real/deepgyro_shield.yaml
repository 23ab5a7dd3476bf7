# NVIDIA SHIELD tablet, the DeepGyro sample capture (../shared/real/deepgyro-shield; facts from its README).
# Intrinsics at the full 1920x1080 resolution; no distortion given.
image_size: [1080, 1920]   # H, W
fx: 1558.6899
fy: 1558.6899
cx: 939.6533
cy: 518.4131
# IMU -> camera: the source swaps x and y (a reflection as written, so a sign differs). Of the four
# proper rotations that swap x and y, "yxz" (camera = -sensor_y, -sensor_x, -sensor_z) explains the
# photos' blur best (offset-search consistency 0.357 vs 0.314 / 0.239 / 0.233 for YXz / YxZ / yXZ,
# experiments/results/real/README.md); z is negated in both of the best two, as a rear camera's is.
axes: yxz
readout_s: 0.0244944       # rolling shutter, first to last row
