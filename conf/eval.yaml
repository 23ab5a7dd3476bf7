# imuedge-eval: score one method on a synthetic test set with the BSDS boundary benchmark and add
# its row to a results folder (table, PR curves of every row, an example panel).
#   imuedge-eval method=blurred                       # embedded dead-leaves test split
#   imuedge-eval data=bsds500 method=hl               # the paper's test set (200 images)
#   imuedge-eval data=bsds500 data.error_level=2 data.kernel_size=129 method=wiener
#   imuedge-eval method=checkpoint checkpoint=logs/train/runs/<date>/checkpoints/last.ckpt name=ours
#   imuedge-eval -m method=sharp,blurred,wiener,hl    # several rows in one go
#   imuedge-eval data=bsds500 method=checkpoint checkpoint=small data.kernel_source=recovered   # the shipped model
#   imuedge-eval data=bsds500 method=fstep data.kernel_source=recovered edge_sigma=2   # training-free f⁰, Canny at σ = 2
defaults:
  - data: deadleaves
  - imu: handshake
  - options: default          # each method's settings (conf/options/default.yaml), shared with imuedge-deblur
  - _self_
  - override hydra/job_logging: imuedge

method: blurred               # sharp | blurred | wiener | hl | fstep (training-free f⁰) | tls (the shipped model) | checkpoint (ours, ircnn, fdn, deblurgan_v2)
checkpoint: null              # any imuedge-train .ckpt (ours or a competitor), or small (the shipped model), for method=checkpoint
checkpoint_overrides: {}      # stored hyperparameters to replace, e.g. {final_sigma: 10} (IRCNN)
name: ${method}               # the row's name in the results table
split: test
limit: null                   # score only the first N images (null: all)
nthresh: 99
workers: 2                    # benchmark worker processes
threads: auto                 # torch threads of the deblurring: auto = the cores others leave free, re-counted every 5 images; N fixes it
edge_scale: null              # edge map = NMS magnitude / edge_scale; null: a unit step's magnitude (2.59 at the protocol's σ = 1)
edge_sigma: 1.0               # Canny's Gaussian σ (the protocol: 1; the BSDS benchmark's own Canny scale: 2)
edge_kernel_size: null        # its odd support; null: 5 at σ = 1 (Kornia's default, the protocol), else 2⌈3σ⌉ + 1
align:
  max_shift: 10
  subpixel: true
  border: 15
results_dir: results/${data.source}_level${data.error_level}

hydra:
  run:
    dir: outputs/eval/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/eval/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
