# Phone video frames recorded with the MARS logger app (../shared/real/mars-logger; facts from its README).
# Checkerboard intrinsics (calib.npz) at the full still resolution, portrait 3024 x 4032 (W x H);
# the stored 1080 x 1920 video frames are the 9:16 window of it that keeps the full height:
# crop [top, left, height, width] = [0, 378, 4032, 2268], then scaled by 1920 / 4032.
# Lens distortion from the same calibration (calib.npz 'dist', OpenCV order; the coefficients act
# on normalised coordinates, so they hold at every scale): at scale 0.5 (540 x 960) it moves pixels
# by 3.2 px (median) and up to 6.9 px (corners); frames are undistorted before their blur is modelled.
image_size: [4032, 3024]   # H, W
fx: 3064.88728
fy: 3070.11590
cx: 1527.35538
cy: 1976.95025
crop: [0, 378, 4032, 2268]
axes: Xyz                  # see docs/real-photos.md, "The two shared captures", for how the mapping was chosen
readout_s: null            # per frame from movie_metadata.csv (5.6 ms)
# The stored frames are portrait: the sensor's rows (read first to last) are the frame's columns.
# An Android rear camera has SENSOR_ORIENTATION 90 (turn its image 90 deg clockwise to stand it
# up), which puts the sensor's first row at the frame's right edge. Assumed, not measured: with
# 5.6 ms of readout against 240 ms of exposure the photos cannot tell the directions apart.
readout_direction: right_to_left
distortion: [0.14370434, -0.4948425, -0.00087726, 0.00189781, 0.48900564]
# imuedge-deblur settings for this capture (the command line overrides them). Camera and IMU share
# one clock here, so the offset is searched near 0 and is 0 unless the frames pin it elsewhere
# (offset_prior); kernel_size: auto.
deblur:
  scale: 0.5
  grid: [4, 2]
  offset_search: [-0.03, 0.03]
  offset_step: 0.003
  offset_prior: 0.0
