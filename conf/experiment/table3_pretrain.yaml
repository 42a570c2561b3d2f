# @package _global_
# Table III of the paper, stage 1 of 2: multi-sensory pretraining on the mixed MuJoCo corpus (200 episodes of
# each sensor task plus 200 of generic pick-and-place, 800 in all), once with sensor-masked images (OmniVLA)
# and once with raw sensor images (VLA-RAW): 2 jobs, no evaluation. Stage 2 is experiment=table3_adapt.
#   python train.py -m experiment=table3_pretrain           # add preset=paper for the paper's scale
# Needs the MuJoCo SO-101 benchmark (data=mujoco, omnivla.sim.mujoco).
defaults:
  - override /data: mujoco
  - override /sensor: all
experiment_name: table3_pretrain
data:
  tasks: [pick_place, thermal, mmwave, acoustic]
  episodes_per_task: 200
  val_fraction: 0.0
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      representation: raw,masked
