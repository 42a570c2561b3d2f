# @package _global_
# Table I of the paper: VLA-RGB, VLA-RAW and OmniVLA (representation=rgb,raw,masked) on the thermal, mmWave and
# acoustic tasks. As in the paper each policy is trained on one task's demonstrations (the job's sensor) and
# evaluated in closed loop on 25 randomised trials of that task: 9 jobs, each one trains and then evaluates.
#   python train.py -m experiment=table1_representation
#   python -m omnivla.eval.report multirun/<date>/<time>
# The paper used 100 demonstrations for thermal and acoustic and 200 for mmWave (box opening is harder):
#   python train.py -m experiment=table1_representation sensor=mmwave data.episodes_per_task=200
# Paper scale (pretrained SmolVLA, 50K steps, GPU): add preset=paper.
# On the MuJoCo SO-101 benchmark: add data=mujoco eval.sim=mujoco train.max_steps=3000. Joint space needs the
# longer training (thermal, 25 trials, seeds 0-2, the previous recipe: 44-64% with 1500 steps, 60-80% with
# 3000, 68-88% with data.episodes_per_task=200 too; docs/RESULTS.md, "MuJoCo SO-101, thermal"). The current
# recipe at 3000 steps: 64/40/80%; with 8 noisy copies per step
# (+backbone.tiny_policy.noise_samples_per_observation=8) 80/72/72%.
experiment_name: table1_representation
data:
  tasks: ${oc.dict.keys:sensor}  # the job's sensor names its task
  episodes_per_task: 100
  val_fraction: 0.0              # N demonstrations = N training episodes; closed-loop success is the measure
eval:
  task: auto                     # the job's sensor(s); the RGB-only policy is evaluated on the same task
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
      sensor: thermal,mmwave,acoustic
      representation: rgb,raw,masked
