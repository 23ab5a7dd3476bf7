_target_: lightning.Trainer
accelerator: cpu
devices: 1
max_epochs: 100
deterministic: true
log_every_n_steps: 10
default_root_dir: ${paths.output_dir}
enable_model_summary: false
