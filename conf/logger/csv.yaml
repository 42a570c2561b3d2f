# CSV only (<run>/csv/metrics.csv): no wandb run.
csv:
  _target_: lightning.pytorch.loggers.CSVLogger
  save_dir: ${hydra:runtime.output_dir}
  name: csv
  version: ""
wandb: null
