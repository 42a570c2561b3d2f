# @package _global_
# Quick variant of Table II: both backbones on the default sensor, no evaluation (add
# eval='{task: auto, trials: 25}'). The paper's protocol is experiment=table2_backbone.
#   python train.py -m experiment=ablation_backbone
experiment_name: ablation_backbone
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      backbone: smolvla,pi0
