# @package _global_
# Table I of the paper: `python train.py -m experiment=ablation_representation`
defaults:
  - override /sensor: all
experiment_name: ablation_representation
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      representation: rgb,raw,masked
