csv: true
wandb:
  enabled: true
  mode: offline          # `wandb sync` the run folder later, or logger.wandb.mode=online
  project: omnivla
  group: ${oc.select:experiment_name,${hydra:runtime.choices.backbone}-${omnivla.sensors:${hydra:runtime.choices.sensor},${oc.dict.keys:sensor}}}
  tags:
    - backbone:${hydra:runtime.choices.backbone}
    - sensor:${omnivla.sensors:${hydra:runtime.choices.sensor},${oc.dict.keys:sensor}}
    - representation:${hydra:runtime.choices.representation}
    - segmenter:${hydra:runtime.choices.segmenter}
