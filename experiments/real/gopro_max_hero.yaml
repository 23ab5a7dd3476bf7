# GoPro MAX in HERO mode, the shared clip ../shared/real/gopro-max/max-heromode.mp4 (848 x 480, 29.97 fps).
# Its gyro, exposures (SHUT, ~1 ms) and readout (SROT, 20.6 ms) come from the clip's own GPMF telemetry
# (imuedge.imu.telemetry.read_clip_telemetry); this file gives the lens, which the clip does not.
#
# Which lens: the clip's GPMF says VFOV 'W' (the Wide field of view), EISE 'Y' / EISA 'HS HLevel'
# (HyperSmooth stabilisation on) and ZFOV 137.39 (the diagonal field of view in degrees, corner to
# corner: GoPro's GPMF documentation, gopro/gpmf-parser README). Gyroflow's lens profiles
# (gyroflow/lens_profiles, commit 886fc616, GoPro/"GoPro_Max_Wide_HS EIS_1080p_16by9_1920x1080-50.00fps.json",
# calibrated by Stefano, 2022-02, 9 images, RMS 0.59 px) hold this mode: Wide, HyperSmooth, 16:9,
# measured at 1920 x 1080 with OpenCV's fisheye model. Its numbers are copied below as facts.
#
# How the focal length was chosen: the profile's, fx = 834.714 px and fy = 834.243 px at 1920 x 1080
# (368.7 and 370.8 px at the clip's 848 x 480, each axis scaled by its own factor: 848 / 1920 and
# 480 / 1080, 0.6 % apart, since 848 x 480 is the 16:9 frame stored at a multiple of 16 wide).
# Cross-check with the clip's own ZFOV: through the profile's lens curve its diagonal (1101.5 px
# from the centre at 1920 x 1080) spans 136.0 deg, against ZFOV's 137.39 deg; the focal length
# that would give exactly 137.39 deg is 824.3 px (1.2 % shorter). The profile is not asymmetrical, so
# Gyroflow puts the principal point at the image centre, written here with pixel centres on integers.
#
# With the clip's ~1 ms exposures and rates of 11 deg/s (median) to 96 deg/s, the blur is
# 0.07 px (median) to 0.6 px at 848 x 480: every frame is under a pixel and is passed through.
image_size: [1080, 1920]   # H, W of the profile's calib_dimension
fx: 834.7142002058372
fy: 834.242691007013
cx: 959.5
cy: 539.5
distortion_model: fisheye  # the profile's use_opencv_fisheye: true
distortion: [0.0646075465207674, 0.039139647556618896, -0.041373671856156674, 0.014898789517094136]
# IMU -> camera: null takes the telemetry's (Gyroflow's normalised frame -> camera, "yxz"; see
# imuedge/imu/telemetry.py for how that mapping was derived and checked on this clip).
axes: null
readout_s: null            # the clip's SROT (20.6 ms)
# imuedge-deblur settings for this clip (the command line overrides them). The clip is small: work at
# its own size. Gyro and video share the file's timeline, so the offset is searched near 0 and is
# 0 unless the frames pin it elsewhere.
deblur:
  scale: 1.0
  grid: [2, 3]
  offset_search: [-0.03, 0.03]
  offset_step: 0.003
  offset_prior: 0.0
