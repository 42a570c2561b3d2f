# @package _global_
# Table III of the paper (and its unseen-task success figure), stage 2 of 2: 25-shot adaptation to the unseen,
# shifted tasks (drink: another drink for thermal, foam: foam instead of cardboard boxes for mmWave, towel:
# towels instead of T-shirts for acoustic), each evaluated on 25 closed-loop trials of its shifted task.
# adapt.init=base starts from the backbone's own weights (OmniVLA-Base), adapt.init=pretrained from the
# table3_pretrain policy of the same representation (Pretrained OmniVLA, Pretrained VLA-RAW); the grid also
# holds VLA-RAW without pretraining as a control: 3 shifts x 2 representations x 2 inits = 12 jobs.
#   python train.py -m experiment=table3_adapt \
#     adapt.pretrained.masked=multirun/<pretrain>/1_smolvla-all-masked/policy \
#     adapt.pretrained.raw=multirun/<pretrain>/0_smolvla-all-raw/policy
#   python -m omnivla.eval.report multirun/<date>/<time>
# Only the paper's three rows (9 jobs): the same with representation=masked, then again with
# representation=raw adapt.init=pretrained.
# Needs the MuJoCo SO-101 benchmark (data=mujoco, eval.sim=mujoco).
defaults:
  - override /data: mujoco
  - override /sensor: all  # the pretrained policies see all three sensor images
experiment_name: table3_adapt
run_name: ${adapt.init}-${hydra:runtime.choices.representation}-${data.shift}
adapt:
  init: base
  base: {masked: null, raw: null}
  pretrained:  # <run>/policy of table3_pretrain's masked and raw jobs
    masked: ???
    raw: ???
  task: {drink: thermal, foam: mmwave, towel: acoustic}  # the sensor task each shift changes
init_from: ${adapt.${adapt.init}.${hydra:runtime.choices.representation}}
data:
  shift: drink
  tasks: ['${adapt.task.${data.shift}}']
  episodes_per_task: 25
  val_fraction: 0.0  # 25 demonstrations, all of them for training
eval:
  task: ${adapt.task.${data.shift}}
  trials: 25
  seed: 1000
  max_steps: null  # the simulator's default (40 tabletop, 80 MuJoCo)
  videos: 1
  sim: mujoco
  shift: ${data.shift}
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      data.shift: drink,foam,towel
      representation: masked,raw
      adapt.init: base,pretrained
