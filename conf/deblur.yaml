# imuedge-deblur: deblur real photos with the camera's gyroscope log (rolling shutter, tiles, time offset)
#   imuedge-deblur input=../shared/real/deepgyro-shield calibration=experiments/real/deepgyro_shield.yaml out=outputs/shield
#   imuedge-deblur input=... calibration=... time_offset=0.0078 method=wiener out=...
#   imuedge-deblur input=clip.mp4 calibration=camera.yaml frames=0:300:10 out=outputs/clip_deblurred.mp4
defaults:
  - options: default          # each method's settings (conf/options/default.yaml), shared with imuedge-eval
  - _self_
  - override hydra/job_logging: imuedge

input: ???                 # capture folder (DeepGyro: images/ imu/; MARS logger: video_frames/ gyro_accel.csv), one photo, or a video file (anything FFmpeg reads; its gyro: a .gcsv of its name beside it, else the camera's embedded telemetry)
imu_log: null              # input=<photo>: its IMU log (.gcsv, Android sensor-event .txt, or CSV t,gx,gy,gz[,ax,ay,az]); input=<video>: overrides its telemetry
imu_units: {time: s, gyro: rad/s, accel: m/s^2}   # of a CSV log (time: s|ms|us|ns, gyro: rad/s|deg/s, accel: m/s^2|g)
frame_start_s: null        # input=<photo>: exposure start of its first row, camera clock (s)
exposure_s: null           # input=<photo>: exposure time (s); input=<video>: one exposure for every frame, overriding the per-frame exposure of its metadata (needed where it has none)
calibration: ???           # device YAML (imuedge.real.Calibration): image_size, fx, fy, cx, cy, axes, readout_s, crop
out: ???                   # output folder (PNG frames, report.json) | <name>.mp4 (or .mov) for a video input: the deblurred clip, lossless, each frame at its input timestamp; report.json and the panels in the folder <name> beside it
overwrite: false           # an out folder holding an earlier run's outputs (report.json, <frame>_deblurred.png ...) is refused; true: they are deleted (report.json first) just before this run writes its first frame, so one run's outputs are never mixed with another's
time_offset: auto          # auto: estimated from the frames | seconds, camera_time = imu_time + time_offset
gyro_scale: auto           # auto: the factor on the rates whose kernels explain the frames' blur (the calibration's where the frames do not pin it down) | null: the calibration file's (default 1) | a number
method: hl                 # hl (hyper-Laplacian; the twins: +3.3 / +2.4 dB) | tls (the shipped small model) | wiener | fstep (training-free f⁰) | checkpoint | blurred
checkpoint: null           # an imuedge-train .ckpt, for method=checkpoint
chroma_nsr: 0.1            # the method deblurs the luminance; the colour differences get a Wiener filter with this nsr (0.01 left purple and blue fringes on SHIELD's books; 0.1 costs 0.05 dB on the colour twin)
fast_fft: true             # true: each solve padded to a fast FFT size (~1.25 x faster; frames differ near tile borders, max 0.035) | false: every tile on its exact grid (the per-tile frames)
threads: auto              # torch threads: auto = the cores other processes leave free, counted again before every frame (imuedge.threads) | N
# Null: the calibration file's `deblur:` section, else imuedge.real.DEBLUR_SETTINGS (in brackets).
scale: null                # working scale of the frames, intrinsics follow [0.5]
kernel_size: null          # odd kernel support at the working scale, or auto: the largest blur the log predicts [auto]
grid: null                 # tiles: rows, columns, each with its own kernel [[3, 4]]
frames: null               # frames to use: an index, a range start:stop[:step] (stop excluded, e.g. 0:300:10, ::30, -50:), or a list of both ([0,5,10:20]); null: all; those outside the IMU log are skipped
offset_search: null        # seconds searched first by time_offset=auto; it widens where the optimum sits at an end [[-0.02, 0.07]]
offset_step: null          # coarse step, refined on a 5x finer grid [0.002]
offset_prior: null         # seconds used when the frames do not pin the offset down (0 for a camera and IMU on one clock); null: the search's centre [null]
offset_tile_size: null     # side of the tiles scored by the offset and scale searches (>= kernel_size), or auto [auto]
search_frames: null        # the offset, gyro-scale and refinement searches score at most this many of the frames, spread evenly (every frame is still deblurred); 0: all [24]
rectify: null              # undo the rolling shutter's skew line by line before deblurring (kernels about each line's mid-exposure) [true]
refine: null               # offset, gyro scale, bias and exposure checked against the frames' blur: none | burst (one correction) | frame (then each frame) [none]
refine_criterion: null     # how refine scores a correction: spectra (the tiles' spectra against the kernels) | echoes (edges repeated in the frames deblurred with them: sees ghosts; the gyro scale only, a deblur per candidate) [spectra]
passthrough_px: null       # a frame whose predicted blur (pixels at the photo's own size) is under this is written as stored, and the report says so; 0: never [1.0]
flat_keep: null            # keep the blurred frame where its texture is within this many times its noise's (flat regions: no detail, only amplified noise); 0: off [0]
clipped_reach: null        # pixels (working scale) around clipped ones where the blurred frame is kept, feathered; 0: off [0]
kernel_fit: null           # each tile's gyro kernel refitted to the frame's own blur, seeded and held by the gyro's: image or none [image]
kernel_fit_prior: null     # the fit's pull towards the gyro kernel (relative to the tile's edge evidence) [1.0]
clipped_data: null         # clipped pixels in the data term: bound (a lower bound of their light, HL) or exact [bound]
response: null             # the frames' transfer curve, undone before deblurring and applied again after: linear (deblur the stored values) | srgb | a gamma [linear]
deconvolve_at: null        # where the frames are deconvolved once the motion is known: bands (the working scale's output for the coarse band, the photo's own size for the fine) | native (the photo's own size) | working (the scale's correction added to the photo) | auto: native for training-free methods whose blur there fits native_max_kernel [bands]
native_max_kernel: null    # auto deconvolves at the photo's size only where its kernel support there is at most this (px) [151]
fallback: null             # a frame whose output repeats its edges more than the input (echoes) is flagged; blurred: the input is kept for it [none]
output_size: native        # native: the deblurred photo at the input's size (the working scale's correction added) | working
consistency: true          # burst consistency of consecutive frames in report.json
registration: images       # how consecutive frames are overlaid for it: images (ECC on the blurred frames, the same for every method) | gyro

hydra:
  run:
    dir: outputs/deblur/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/deblur/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
