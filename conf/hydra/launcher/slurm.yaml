# SLURM through Hydra's submitit launcher (hydra/launcher=slurm): one array job per sweep point.
# Keep tasks_per_node equal to trainer.devices so Lightning's SLURM environment matches.
defaults:
  - submitit_slurm
timeout_min: 1440
nodes: 1
gpus_per_node: 1
tasks_per_node: 1
cpus_per_task: 8
mem_gb: 32
array_parallelism: 8
