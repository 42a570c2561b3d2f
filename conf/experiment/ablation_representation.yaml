# @package _global_
# Quick variant of Table I: one policy for all three sensors (sensor=all) per representation, no evaluation
# (add eval='{task: auto, trials: 25}'). The paper's protocol, one policy per task and evaluated, is
# experiment=table1_representation.   python train.py -m experiment=ablation_representation
defaults:
  - override /sensor: all
experiment_name: ablation_representation
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      representation: rgb,raw,masked
