# `python record.py`: demonstrations from a robot, a teleoperator and the sensors into a LeRobotDataset.
# The default records the MuJoCo SO-101 benchmark with its scripted expert (no hardware); on the real arm:
#   python record.py robot=so101 teleop=so101_leader drivers=paper_rig sensor=thermal \
#     sensor.thermal.camera=lepton35 dataset.repo_id=you/thermal_demos dataset.single_task="pick up the cold can"
defaults:
  - robot: mujoco
  - teleop: expert
  - sensor: thermal     # the plugins that read the streams (as in train.py): their storage format is recorded
  - drivers: sim
  - _self_

dataset:
  repo_id: omnivla/recorded
  root: data/recorded   # written as <root>.partial, renamed when the session ends
  fps: 10               # the control rate
  num_episodes: 2
  episode_time_s: 6
  reset_time_s: 5       # a real robot: teleoperated, not recorded, while you reset the scene
  single_task: null     # the instruction of every episode (the simulated scene's own when null)
  tasks: []             # or one instruction per episode
  video: false
resume: false           # add episodes to the dataset at dataset.root
max_age_s: 0.5          # a stream whose latest frame is older at a tick is flagged stale (or {thermal: 0.3, ...})
keyboard: true          # right arrow / n: next episode, left arrow / r: re-record, Esc / q: stop

hydra:
  run:
    dir: outputs/record/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
