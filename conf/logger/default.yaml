# Loggers of a training run, each instantiated from its `_target_` (lightning-hydra-template style): CSV
# (<run>/csv/metrics.csv, drawn into loss.png) and wandb, offline by default. logger=csv keeps CSV only;
# '~logger.wandb' removes one; every key of an entry is an argument of its class (wandb.init's for wandb).
csv:
  _target_: lightning.pytorch.loggers.CSVLogger
  save_dir: ${hydra:runtime.output_dir}
  name: csv
  version: ""
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  project: omnivla
  name: ${run_name}
  save_dir: ${hydra:runtime.output_dir}
  mode: offline          # `wandb sync` the run folder later, or logger.wandb.mode=online
  group: ${oc.select:experiment_name,${hydra:runtime.choices.backbone}-${omnivla.sensors:${hydra:runtime.choices.sensor},${oc.dict.keys:sensor}}}
  tags:
    - backbone:${hydra:runtime.choices.backbone}
    - sensor:${omnivla.sensors:${hydra:runtime.choices.sensor},${oc.dict.keys:sensor}}
    - representation:${hydra:runtime.choices.representation}
    - segmenter:${hydra:runtime.choices.segmenter}
