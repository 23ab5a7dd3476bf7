# DDP simulated with 2 CPU processes (ddp_spawn, gloo): tests the distributed path without GPUs.
_target_: lightning.Trainer
accelerator: cpu
devices: 2
strategy: ddp_spawn
max_epochs: 100
deterministic: true
log_every_n_steps: 10
default_root_dir: ${paths.output_dir}
enable_model_summary: false
