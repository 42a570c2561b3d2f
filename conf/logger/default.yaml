csv: true
wandb:
  enabled: true
  mode: offline          # `wandb sync` the run folder later, or logger.wandb.mode=online
  project: omnivla
  group: ${oc.select:experiment_name,${hydra:runtime.choices.backbone}-${hydra:runtime.choices.sensor}}
  tags:
    - backbone:${hydra:runtime.choices.backbone}
    - sensor:${hydra:runtime.choices.sensor}
    - representation:${hydra:runtime.choices.representation}
    - segmenter:${hydra:runtime.choices.segmenter}
