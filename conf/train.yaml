# imuedge-train: train + validate + test DeblurEdgeModule. With no arguments this is the README's
# main job (embedded dead-leaves data, small model, a few minutes on 2 CPU cores).
# Sweeps: `imuedge-train -m loss=none,output,all`; paper scale: `imuedge-train experiment=ablation`.
defaults:
  - _self_
  - data: deadleaves
  - imu: handshake
  - model: small
  - loss: all
  - trainer: cpu
  - logger: csv
  - callbacks: default
  - paths: default
  - experiment: demo
  - override hydra/job_logging: imuedge

task_name: train
seed: 0
train: true
test: true
ckpt_path: null          # a checkpoint to resume from (Lightning restores weights, optimizer, loop)
threads: auto            # torch threads: auto = the cores other processes leave free, re-counted every 25 steps (imuedge.threads); N fixes it

hydra:
  run:
    dir: ${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${paths.log_dir}/${task_name}/multiruns/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}     # each job's overrides are in <job>/.hydra/overrides.yaml
  job:
    chdir: false
