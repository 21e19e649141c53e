# Hydra's default job logging (console and <run_dir>/<job>.log), plus the run's own report:
# what recipes.train prints (the start, checkpoints, a stop and how to resume, the results table)
# is logged to "torchhand.report" too, which goes to the log file only (it is printed already).
version: 1
formatters:
  simple:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stdout
  file:
    class: logging.FileHandler
    formatter: simple
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
loggers:
  torchhand.report:
    level: INFO
    handlers: [file]
    propagate: false
root:
  level: INFO
  handlers: [console, file]
disable_existing_loggers: false
