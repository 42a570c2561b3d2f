# @package _global_
# Table II of the paper: `python train.py -m experiment=ablation_backbone`
experiment_name: ablation_backbone
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      backbone: smolvla,pi0
