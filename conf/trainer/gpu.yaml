_target_: lightning.Trainer
accelerator: gpu
devices: 1
max_epochs: 100
deterministic: warn      # some CUDA kernels have no deterministic backward: warn, don't fail
log_every_n_steps: 50
default_root_dir: ${paths.output_dir}
precision: 32-true
