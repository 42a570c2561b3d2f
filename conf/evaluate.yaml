# `python evaluate.py checkpoint=outputs/.../policy task=thermal trials=25`
checkpoint: ???        # a policy folder written by training (<run>/policy)
task: thermal          # thermal | mmwave | acoustic | all | [thermal, mmwave]
trials: 25             # the paper's 25 randomised trials per task
seed: 1000             # trial i uses placement seed seed + i (training data uses seeds below 1000)
max_steps: null        # null: 40 on the tabletop, 80 on mujoco
fps: 10
videos: 3              # mp4 of the first N trials per task
device: null           # cuda for bf16 on GPU
missing_sensor: error  # or blank
sim: tabletop          # tabletop (lightweight, fast) | mujoco (the SO-101 benchmark)
shift: null            # mujoco only: drink | foam | towel (the paper's generalisation study)
candidates: null       # tabletop only: null = the benchmark's 2-3 per scene; 1-3 fixes it (a diagnostic)
prompt_refresh_s: null # e.g. 2.0: the checkpoint's prompter runs in a background thread, as on the robot
segment_every: null    # e.g. 3: the checkpoint's segmenter runs every 3rd control step, masks held between
n_action_steps: null   # actions of each predicted chunk run before the next is predicted; null: the checkpoint's
denoising_steps: null  # flow-matching steps that draw each chunk; null: the checkpoint's (the tiny recipe's 4)

hydra:
  run:
    dir: outputs/eval/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
