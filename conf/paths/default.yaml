log_dir: logs                               # relative to where imuedge-train is started
output_dir: ${hydra:runtime.output_dir}     # this run's (or this sweep job's) folder
