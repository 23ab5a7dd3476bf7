# Two checkpoints: the best by val/loss, and last.ckpt after every validation (to resume from).
# Lightning 2.6's save_last only refreshes last.ckpt when a top-k checkpoint is written, so a
# separate monitor-free callback keeps it current.
best:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: epoch{epoch:03d}-step{step:06d}
  auto_insert_metric_name: false   # metric names hold "/", which would make folders
  monitor: val/loss
  mode: min
  save_top_k: 1
last:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  enable_version_counter: false
# A live bar on a terminal, plain lines every 50 steps when the output goes to a file.
progress:
  _target_: imuedge.progress.progress_bar
  every_n_steps: 50
# threads=auto: re-count the cores other processes leave free every 25 steps (imuedge.threads).
threads:
  _target_: imuedge.progress.ThreadPolicy
  setting: ${threads}
  every_n_steps: 25
