# Multi-GPU / multi-node DDP. Inside a Hydra multirun on one machine imuedge-train switches
# strategy to ddp_spawn (plain ddp re-launches sys.argv and breaks sweeps); on SLURM use the
# submitit_slurm launcher with tasks_per_node = devices.
_target_: lightning.Trainer
accelerator: gpu
devices: -1
num_nodes: 1
strategy: ddp
max_epochs: 100
deterministic: warn
log_every_n_steps: 50
default_root_dir: ${paths.output_dir}
sync_batchnorm: true
