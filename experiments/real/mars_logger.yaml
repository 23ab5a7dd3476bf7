# Phone video frames recorded with the MARS logger app (../shared/real/mars-logger; facts from its README).
# Checkerboard intrinsics (calib.npz) at the full still resolution, portrait 3024 x 4032 (W x H);
# the stored 1080 x 1920 video frames are the 9:16 window of it that keeps the full height:
# crop [top, left, height, width] = [0, 378, 4032, 2268], then scaled by 1920 / 4032.
# Lens distortion (k1 0.144, k2 -0.495, ...) is ignored: at the working scale it moves the corners
# by a few pixels, far less than it changes the blur.
image_size: [4032, 3024]   # H, W
fx: 3064.88728
fy: 3070.11590
cx: 1527.35538
cy: 1976.95025
crop: [0, 378, 4032, 2268]
axes: Xyz                  # see docs/real-photos.md, "The two shared captures", for how the mapping was chosen
readout_s: null            # per frame from movie_metadata.csv (5.6 ms). The stored frames are portrait,
                           # so the sensor's readout runs along the frame's columns, not its rows; at
                           # 5.6 ms readout against a 240 ms exposure the difference is ignored.
