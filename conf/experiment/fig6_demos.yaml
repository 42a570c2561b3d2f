# @package _global_
# Fig. 6 of the paper: thermal-task success rate against the number of demonstrations, OmniVLA
# (representation=masked) against VLA-RAW (raw), 25 closed-loop trials per point: 8 jobs.
#   python train.py -m experiment=fig6_demos
#   python train.py -m experiment=fig6_demos data.episodes_per_task=5,10,20,40,80   # other points
#   python -m omnivla.eval.report multirun/<date>/<time>    # fig6_demos_success_vs_episodes_per_task.png
defaults:
  - override /sensor: thermal
experiment_name: fig6_demos
run_name: ${hydra:runtime.choices.backbone}-thermal-${hydra:runtime.choices.representation}-${data.episodes_per_task}ep
data:
  tasks: [thermal]
  val_fraction: 0.0  # the x axis is the number of training episodes
eval:
  task: thermal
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
      representation: raw,masked
      data.episodes_per_task: 10,25,50,100
