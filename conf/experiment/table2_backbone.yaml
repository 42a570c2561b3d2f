# @package _global_
# Table II of the paper: OmniVLA (sensor-masked images) on two base models, SmolVLA and Pi0, for the thermal,
# mmWave and acoustic tasks; one policy per task as in Table I, 25 closed-loop trials each: 6 jobs.
#   python train.py -m experiment=table2_backbone
#   python -m omnivla.eval.report multirun/<date>/<time>
# Paper scale: add preset=paper (lerobot/smolvla_base and lerobot/pi0_base).
defaults:
  - override /representation: masked
experiment_name: table2_backbone
data:
  tasks: ${oc.dict.keys:sensor}
  episodes_per_task: 100
  val_fraction: 0.0
eval:
  task: auto
  trials: 25
  seed: 1000
  max_steps: null  # the simulator's default (40 tabletop, 80 MuJoCo)
  videos: 1
  sim: tabletop
  shift: null
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      backbone: smolvla,pi0
      sensor: thermal,mmwave,acoustic
