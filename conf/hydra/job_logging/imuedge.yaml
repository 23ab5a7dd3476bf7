# Logging of the imuedge commands: short lines on the console ("INFO: Seed set to 0"), the full
# record (time, logger) in the run folder's <job>.log. Lightning's own console handlers are
# removed by imuedge.cli.console.quiet_third_party, so each message appears once.
version: 1
formatters:
  console:
    format: '%(levelname)s: %(message)s'
  record:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: console
    stream: ext://sys.stdout
  file:
    class: logging.FileHandler
    formatter: record
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
root:
  level: INFO
  handlers: [console, file]
disable_existing_loggers: false
