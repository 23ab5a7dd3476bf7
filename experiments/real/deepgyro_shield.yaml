# NVIDIA SHIELD tablet, the DeepGyro sample capture (../shared/real/deepgyro-shield; facts from its README).
# Intrinsics at the full 1920x1080 resolution; no distortion given.
image_size: [1080, 1920]   # H, W
fx: 1558.6899
fy: 1558.6899
cx: 939.6533
cy: 518.4131
# IMU -> camera: the source swaps x and y (a reflection as written, so a sign differs). Of the four
# proper rotations that swap x and y, "yxz" (camera = -sensor_y, -sensor_x, -sensor_z) explains the
# photos' blur best (offset-search consistency 0.365 vs 0.319 / 0.242 / 0.232 for YXz / YxZ / yXZ at
# gyro_scale 1.3,
# docs/real-photos.md, "The two shared captures"); z is negated in both of the best two, as a rear camera's is.
axes: yxz
readout_s: 0.0244944       # rolling shutter, first to last row
# Measured, not from the source (imuedge-deblur gyro_scale=auto, scale 0.25, 2026-12-17; issue 23):
# the kernels explain the blur best with the rates x 1.16 (interval 1.125-1.225, observable), while
# consecutive frames register best with them x 1.27 +- 0.03. A gain or focal-length error would move
# both alike; they differ, so part of the frame-to-frame motion is not a rotation the gyro saw
# (parallax, or frame times that are off). The kernels use the blur's factor; the burst consistency
# registers frames from the images themselves (registration=images), so it needs neither.
gyro_scale: 1.16
# imuedge-deblur settings for this capture (the command line overrides them). Scale 0.25: the
# ~100 px blur of the full-size frames is ~25-45 px there, within the blurs the shipped model was
# trained on (BSDS500 patches, median 29 px, p90 56 px); kernel_size: auto (the largest blur the
# log predicts). Outputs are written at the photos' own 1920 x 1080.
deblur:
  scale: 0.25
  grid: [3, 4]
