# `python deploy.py checkpoint=<run>/policy`: the checkpoint drives a robot at the control rate
# (omnivla.deploy.ControlLoop). The default drives the MuJoCo SO-101 benchmark; on the real arm:
#   python deploy.py checkpoint=<run>/policy robot=so101 drivers=paper_rig task="pick up the cold can"
defaults:
  - robot: mujoco
  - drivers: sim
  - _self_

checkpoint: ???
task: null             # the instruction (the simulated scene's own when null)
duration_s: 8
rate_hz: 10            # the control rate (the checkpoint's training data rate)
max_age_s: 0.5         # a sensor stream older than this stops the arm
max_missed: 5          # deadline misses in a row that stop the arm
# actions of each predicted chunk run before the next takes over (the next is computed meanwhile);
# null: the checkpoint's, as evaluate.py runs it (the tiny recipe's: the whole chunk)
n_action_steps: null
# flow-matching steps that draw each chunk (fewer: less time per chunk); null: the checkpoint's
denoising_steps: null
max_step: [5.0, 5.0, 5.0, 5.0, 5.0, 20.0]   # the largest change per tick: degrees per joint, gripper percent
limits: null           # {low: [...], high: [...]}; null: the SO-101's joint ranges (omnivla.sim.mujoco.so101)
segment_every: 3       # the segmenter runs every 3rd chunk request, masks held between
prompt_refresh_s: 2.0  # the prompter refreshes in the background, never blocking the loop
device: null           # cuda for bf16 on GPU
rtc:                   # lerobot's real-time chunking: the next chunk is guided to continue the current one
  enabled: false
  execution_horizon: 10
  max_guidance_weight: 10.0

hydra:
  run:
    dir: outputs/deploy/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
